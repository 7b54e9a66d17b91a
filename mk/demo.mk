# make demo: one recipe on the default simulated plant, every AGV's firmware and the camera
# (rendered and localized) in the loop; writes the HTML report and says where it is.
# make test-e2e: end-to-end runs (short run, kill-and-resume, faults, link death, battery
# exchange, the hardware path over a loopback), a few minutes. The run on the emulated AVR
# image (tests/e2e/test_avr_run.py) belongs to test-avrsim-e2e, which builds what it needs;
# the multi-process VDA 5050 runs (tests/e2e/test_vda5050_run.py) to test-vda5050-run.
.PHONY: demo test-e2e

demo: setup sil
	mkdir -p $(BUILD)
	$(PIPELESS) run examples/recipes/demo.yaml --report $(BUILD)/demo-report --force
	@echo "report: $(BUILD)/demo-report/index.html"

test: test-e2e

test-e2e: venv sil
	$(PY) -m pytest -c $(ROOT)/host/pyproject.toml --rootdir=$(ROOT) -q tests/e2e --ignore=tests/e2e/test_avr_run.py \
	  --ignore=tests/e2e/test_vda5050_run.py
