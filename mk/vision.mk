# Vision: calibration, floor mapping, synthetic camera, LED localizer.
# Its pytest suite (tests/host/vision, ~30 s of CPU) already runs under `make test` through
# test-host (which runs all of tests/host), so it is not hooked into `test` a second time.
.PHONY: test-vision bench-vision calibrate-gopro

GOPRO_SET ?= $(ROOT)/../shared/data/calibration/gopro-hero3

test-vision: venv
	$(PY) -m pytest -c $(ROOT)/host/pyproject.toml --rootdir=$(ROOT) -q tests/host/vision

# The issue-4 figures: 2000 frames, one core.
bench-vision: venv
	$(PIPELESS) bench vision --frames 2000

# Calibration figures on the real GoPro set (not in the repository; see tests/host/vision/data).
calibrate-gopro: venv
	$(PIPELESS) calibrate $(GOPRO_SET)/*.JPG --board 15x9 --square 26 --out $(BUILD)/gopro-hero3.yaml
