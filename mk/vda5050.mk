# VDA 5050 over MQTT (host/pipeless/vda5050): the tests start their own mosquitto from
# Debian's package on 127.0.0.1 with a private config (never the system service). Its pytest
# suite (tests/host/vda5050) runs under `make test` through test-host.
APT_PACKAGES += mosquitto

# make test-vda5050-run: small.yaml with `pipeless run` as a VDA 5050 master over vehicle
# bridges, a vision process and the simulated world, each its own process (all on the wall
# clock, so each run takes the recipe's real time: ~25 minutes for both, all AGVs bridged and
# a mixed fleet), and the all-bridged case on a time-scaled world (`sim serve --time-scale 5
# --clock FILE`, every process on its clock: ~5-6 minutes on a loaded machine). Not in
# `make test`.
.PHONY: test-vda5050-run

test-vda5050-run: venv sil
	$(PY) -m pytest -c $(ROOT)/host/pyproject.toml --rootdir=$(ROOT) -q -s tests/e2e/test_vda5050_run.py
