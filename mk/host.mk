# Host package: pytest suites in tests/host (one folder per stage) and tests/e2e.
.PHONY: test-host

PYTEST := $(PY) -m pytest -c $(ROOT)/host/pyproject.toml --rootdir=$(ROOT)

test: test-host

test-host: venv sil
	$(PYTEST) -q tests/host
