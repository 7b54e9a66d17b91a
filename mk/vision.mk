# Vision: calibration, floor mapping, synthetic camera, LED localizer.
# Its pytest suite (tests/host/vision, ~30 s of CPU) already runs under `make test` through
# test-host (which runs all of tests/host), so it is not hooked into `test` a second time.
.PHONY: test-vision bench-vision calibrate-gopro

# The full 24-view set is not shipped (9 of its views are, for the tests): point GOPRO_SET at it.
GOPRO_SET ?= $(ROOT)/tests/host/vision/data/gopro-hero3

test-vision: venv
	$(PY) -m pytest -c $(ROOT)/host/pyproject.toml --rootdir=$(ROOT) -q tests/host/vision

# The localizer figures: 2000 frames, one core.
bench-vision: venv
	$(PIPELESS) bench vision --frames 2000

# Calibration figures on the real GoPro set (not in the repository; see tests/host/vision/data).
calibrate-gopro: venv
	mkdir -p $(BUILD)
	$(PIPELESS) calibrate $(GOPRO_SET)/*.JPG --board 15x9 --square 26 --out $(BUILD)/gopro-hero3.yaml
