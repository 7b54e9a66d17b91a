# pipeless — the one entry point.
#
#   make demo     set up, then run a recipe on the simulated plant (firmware in the loop)
#   make test     set up, then run every test suite (native C/C++, fuzz, host, end-to-end)
#   make firmware build the ATmega2560 image with Debian's AVR toolchain
#   make flash PORT=/dev/ttyACM0   upload it with avrdude
#
# Setup installs what a fresh Debian 12 machine lacks: apt packages (as root) and a Python
# virtual environment in .venv with the host package installed editable.

SHELL    := /bin/bash
ROOT     := $(abspath .)
BUILD    := $(ROOT)/build
VENV     := $(ROOT)/.venv
PY       := $(VENV)/bin/python
PIPELESS := $(VENV)/bin/pipeless
SYS_PYTHON ?= /usr/bin/python3

# Debian packages the build and the tests need. Each fragment in mk/ may add to this list.
APT_PACKAGES := python3 python3-venv python3-dev build-essential cmake pkg-config \
                libgtest-dev clang libclang-rt-14-dev

.DEFAULT_GOAL := help
.PHONY: help setup apt venv test demo clean

help:
	@echo "make demo      run examples/recipes/demo.yaml on the simulated plant"
	@echo "make test      run every test suite"
	@echo "make firmware  build the Mega image;  make flash PORT=/dev/ttyACM0"
	@echo "make setup     install apt packages and the Python venv only"

include $(sort $(wildcard mk/*.mk))

setup: apt venv

# Install only what is missing, so repeated runs are fast and need no network.
apt:
	@missing=$$(for p in $(APT_PACKAGES); do dpkg-query -W -f='$${Status}\n' $$p 2>/dev/null | grep -q 'install ok installed' || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" != 0 ]; then echo "missing Debian packages: $$missing — run 'sudo make setup'"; exit 1; fi; \
	  echo "installing: $$missing"; \
	  apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $$missing; \
	fi

venv: $(VENV)/.installed

$(VENV)/.installed: host/pyproject.toml | apt
	test -x $(VENV)/bin/python || $(SYS_PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -q --upgrade pip
	$(VENV)/bin/pip install -q -e 'host[test]'
	touch $@

clean:
	rm -rf $(BUILD)
