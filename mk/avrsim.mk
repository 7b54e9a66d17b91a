# The flashed Mega image in the loop: a C harness on libsimavr (firmware/avrsim) built
# as build/libpipeless_avrsim.so, the ABI of firmware/sil/pipeless_fw_abi.h.
#
#   make avrsim        the harness library and its own test image
#   make test-avrsim   build them, then run the avrsim suites (harness + differential)
#
# The avrsim pytest suites live in tests/host/avrsim, so `make test-host` runs them too;
# `# The Arduino-core test image (HardwareSerial ring, millis, LTO-inlined loop).
$(AVRSIM_ARDTEST): firmware/avrsim/testfw/ardtest/ardtest.ino firmware/avrsim/testfw/ardtest/Makefile | apt
	@mkdir -p $(@D)
	$(MAKE) -s -C firmware/avrsim/testfw/ardtest OBJDIR=$(BUILD)/avrsim-test/ard TARGET=ardtest \
	  >$(BUILD)/avrsim-test/ard.log 2>&1 || { cat $(BUILD)/avrsim-test/ard.log; exit 1; }

test-host: avrsim` makes sure the library and the test image exist before it does.
.PHONY: avrsim test-avrsim

APT_PACKAGES += simavr libsimavr-dev libelf-dev gcc-avr avr-libc binutils-avr \
                arduino-core-avr arduino-mk

AVRSIM_LIB     := $(BUILD)/libpipeless_avrsim.so
AVRSIM_TESTFW  := $(BUILD)/avrsim-test/testfw.elf
AVRSIM_ARDTEST := $(BUILD)/avrsim-test/ard/ardtest.elf
AVRSIM_SRC     := $(wildcard firmware/avrsim/*.c)
AVRSIM_HDR     := $(wildcard firmware/avrsim/*.h) firmware/sil/pipeless_fw_abi.h

avrsim: $(AVRSIM_LIB) $(AVRSIM_TESTFW) $(AVRSIM_ARDTEST)

$(AVRSIM_LIB): $(AVRSIM_SRC) $(AVRSIM_HDR) | apt
	@mkdir -p $(@D)
	cc -std=gnu11 -O2 -g -Wall -Wextra -fPIC -shared -Ifirmware/sil -Ifirmware/avrsim \
	  -o $@ $(AVRSIM_SRC) -lsimavr -lelf

$(AVRSIM_TESTFW): firmware/avrsim/testfw/testfw.c | apt
	@mkdir -p $(@D)
	avr-gcc -mmcu=atmega2560 -Os -DF_CPU=16000000UL -Wall -o $@ $<

# The Arduino-core test image (HardwareSerial ring, millis, LTO-inlined loop).
$(AVRSIM_ARDTEST): firmware/avrsim/testfw/ardtest/ardtest.ino firmware/avrsim/testfw/ardtest/Makefile | apt
	@mkdir -p $(@D)
	$(MAKE) -s -C firmware/avrsim/testfw/ardtest OBJDIR=$(BUILD)/avrsim-test/ard TARGET=ardtest \
	  >$(BUILD)/avrsim-test/ard.log 2>&1 || { cat $(BUILD)/avrsim-test/ard.log; exit 1; }

test-host: avrsim

test: test-avrsim

test-avrsim: avrsim
	$(PY) -m pytest -c $(ROOT)/host/pyproject.toml --rootdir=$(ROOT) -q tests/host/avrsim
