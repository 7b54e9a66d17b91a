# The flashed Mega image in the loop: a C harness on libsimavr (firmware/avrsim) built
# as host/pipeless/native/libpipeless_avrsim.so, the ABI of firmware/sil/pipeless_fw_abi.h.
#
#   make avrsim        the harness library, its two test images (build/avrsim-test/) and the
#                      Mega image that hangs on purpose (build/firmware-hangtest/)
#   make test-avrsim   build everything, run the avrsim suites: harness, Arduino-core
#                      image, SIL/AVR differential (tests/host/avrsim) and the e2e run
#   pipeless bench firmware [--json]   the timing/stack/UART figures (not a test)
.PHONY: avrsim test-avrsim test-avrsim-e2e

APT_PACKAGES += simavr libsimavr-dev libelf-dev gcc-avr avr-libc binutils-avr \
                arduino-core-avr arduino-mk

AVRSIM_LIB     := $(ROOT)/host/pipeless/native/libpipeless_avrsim.so
AVRSIM_TESTFW  := $(BUILD)/avrsim-test/testfw.elf
AVRSIM_ARDTEST := $(BUILD)/avrsim-test/ard/ardtest.elf
AVRSIM_SRC     := $(wildcard firmware/avrsim/*.c)
AVRSIM_HDR     := $(wildcard firmware/avrsim/*.h) firmware/sil/pipeless_fw_abi.h

avrsim: $(AVRSIM_LIB) $(AVRSIM_TESTFW) $(AVRSIM_ARDTEST) firmware-hangtest

$(AVRSIM_LIB): $(AVRSIM_SRC) $(AVRSIM_HDR) | apt
	@mkdir -p $(@D)
	cc -std=gnu11 -O2 -g -Wall -Wextra -fPIC -shared -Ifirmware/sil -Ifirmware/avrsim \
	  -o $@ $(AVRSIM_SRC) -lsimavr -lelf

# Bare avr-libc test image (UART echo, periodic "poll", stack/loop/XOFF commands).
$(AVRSIM_TESTFW): firmware/avrsim/testfw/testfw.c | apt
	@mkdir -p $(@D)
	avr-gcc -mmcu=atmega2560 -Os -DF_CPU=16000000UL -Wall -o $@ $<

# The Arduino-core test image (HardwareSerial ring, millis, LTO-inlined loop).
$(AVRSIM_ARDTEST): firmware/avrsim/testfw/ardtest/ardtest.ino firmware/avrsim/testfw/ardtest/Makefile | apt
	@mkdir -p $(@D)
	$(MAKE) -s -C firmware/avrsim/testfw/ardtest OBJDIR=$(BUILD)/avrsim-test/ard TARGET=ardtest \
	  >$(BUILD)/avrsim-test/ard.log 2>&1 || { cat $(BUILD)/avrsim-test/ard.log; exit 1; }

# The avrsim suites live in tests/host/avrsim, which `make test-host` runs; they need the
# harness, its test images and the Mega image (host.mk brings venv and sil).
test-host: avrsim firmware

# `make test` also runs the end-to-end `pipeless run` on the emulated image (tests/e2e is
# not part of test-host).
AVRSIM_E2E := $(wildcard tests/e2e/test_avr_run.py)

test: test-avrsim-e2e

test-avrsim-e2e: avrsim firmware sil venv
ifneq ($(AVRSIM_E2E),)
	$(PY) -m pytest -c $(ROOT)/host/pyproject.toml --rootdir=$(ROOT) -q $(AVRSIM_E2E)
endif

test-avrsim: avrsim firmware sil venv test-avrsim-e2e
	$(PY) -m pytest -c $(ROOT)/host/pyproject.toml --rootdir=$(ROOT) -q tests/host/avrsim
