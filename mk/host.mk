# Host package: pytest suites in tests/host and tests/e2e.
.PHONY: test-host test-e2e

test: test-host

test-host: venv sil
	cd $(ROOT) && $(PY) -m pytest -q tests/host
