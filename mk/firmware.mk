# The AGV firmware: the Mega image (Debian's avr-gcc + Arduino core via arduino-mk) and the
# simulator library of the same core.
#
#   make firmware                 build build/firmware/pipeless.{elf,hex}; print flash and
#                                 static RAM use; fail above 32 KB flash / 3 KB RAM (our
#                                 budget; the Mega has 256 KB / 8 KB)
#   make firmware ROBOT_ID=2 OI_MODEL=2   build-time defaults (EEPROM [0xA5][id][model]
#                                 overrides them at boot)
#   make flash PORT=/dev/ttyACM0  upload with avrdude (Mega 2560 bootloader, 115200)
#   make flash PORT=... KEY_FILE=keys/agv1.key ROBOT_ID=1 OI_MODEL=1
#                                 also the signing key and robot id into the EEPROM
#   make sil                      host/pipeless/native/libpipeless_sil.so (firmware/sil,
#                                 pipeless_fw_abi.h), where the editable package loads it
.PHONY: firmware firmware-hangtest flash sil test-firmware-build

APT_PACKAGES += gcc-avr avr-libc binutils-avr arduino-core-avr arduino-mk avrdude

FW_SRC_DIR   := firmware/src
FW_SRCS      := $(wildcard $(FW_SRC_DIR)/*.c)
FW_HDRS      := $(wildcard $(FW_SRC_DIR)/*.h)
FW_SKETCH    := firmware/arduino/pipeless/pipeless.ino
FW_STAGE     := $(BUILD)/firmware/stage/pipeless
FW_OUT       := $(BUILD)/firmware
FW_ELF       := $(FW_OUT)/pipeless.elf
FW_HEX       := $(FW_OUT)/pipeless.hex
FW_FLASH_MAX := 32768
FW_RAM_MAX   := 3072
ROBOT_ID     ?= 1
OI_MODEL     ?= 1
PORT         ?= /dev/ttyACM0

NATIVE_DIR   := $(ROOT)/host/pipeless/native
SIL_LIB      := $(NATIVE_DIR)/libpipeless_sil.so
SIL_SRCS     := $(wildcard firmware/sil/*.c)

# ---------------------------------------------------------------- simulator library
sil: $(SIL_LIB)

$(SIL_LIB): $(SIL_SRCS) $(FW_SRCS) $(FW_HDRS) firmware/sil/pipeless_fw_abi.h | apt
	@mkdir -p $(@D)
	cc -std=c99 -O2 -g -Wall -Wextra -fPIC -shared -I$(FW_SRC_DIR) -Ifirmware/sil \
	  -o $@ $(SIL_SRCS) $(FW_SRCS) -lm

# ---------------------------------------------------------------- Mega image
# arduino-mk builds a sketch folder; the core sources are linked into a staging copy of
# the sketch so the flashed code is exactly firmware/src. DECIMAL_DIG works around
# Debian's avr-gcc failing on the Arduino core's WString.cpp.
firmware: $(FW_ELF)
	@text=$$(avr-size -A $(FW_ELF) | awk '$$1==".text"{print $$2}'); \
	data=$$(avr-size -A $(FW_ELF) | awk '$$1==".data"{print $$2}'); \
	bss=$$(avr-size -A $(FW_ELF) | awk '$$1==".bss"{print $$2}'); \
	flash=$$((text + data)); ram=$$((data + bss)); \
	echo "firmware: $(FW_ELF)"; \
	echo "firmware: flash $$flash bytes (limit $(FW_FLASH_MAX)), static RAM $$ram bytes (limit $(FW_RAM_MAX))"; \
	if [ $$flash -gt $(FW_FLASH_MAX) ]; then echo "firmware: FLASH over budget" >&2; exit 1; fi; \
	if [ $$ram -gt $(FW_RAM_MAX) ]; then echo "firmware: static RAM over budget" >&2; exit 1; fi

# $(call fw_image,STAGE,EXTRA_CPPFLAGS,OUT_DIR): build the sketch with the core in STAGE.
define fw_image
	@rm -rf $(1) && mkdir -p $(1) $(3)
	cp $(FW_SKETCH) $(FW_SRCS) $(FW_HDRS) $(1)/
	printf '%s\n' \
	  'BOARD_TAG = mega' 'BOARD_SUB = atmega2560' \
	  'ARDUINO_DIR = /usr/share/arduino' 'ARDMK_DIR = /usr/share/arduino' 'AVR_TOOLS_DIR = /usr' \
	  'TARGET = pipeless' 'ARDUINO_LIBS =' \
	  'CPPFLAGS += -DDECIMAL_DIG=__DECIMAL_DIG__ -DPL_ROBOT_ID=$(ROBOT_ID) -DPL_OI_MODEL=$(OI_MODEL) $(2)' \
	  'CFLAGS_STD = -std=gnu99 -flto -fno-fat-lto-objects' 'CFLAGS += -mcall-prologues -mrelax' 'CXXFLAGS += -mcall-prologues -mrelax' 'LDFLAGS += -mcall-prologues -mrelax' \
	  'include /usr/share/arduino/Arduino.mk' > $(1)/Makefile
	$(MAKE) -C $(1) --no-print-directory -s all > $(1)/build.log 2>&1 || \
	  { tail -40 $(1)/build.log; exit 1; }
	cp $(1)/build-mega-atmega2560/pipeless.elf $(1)/build-mega-atmega2560/pipeless.hex $(3)/
endef

$(FW_ELF): $(FW_SRCS) $(FW_HDRS) $(FW_SKETCH) mk/firmware.mk | apt
	$(call fw_image,$(FW_STAGE),,$(FW_OUT))
	@mkdir -p $(NATIVE_DIR) && cp $(FW_ELF) $(NATIVE_DIR)/pipeless.elf

# A test image whose loop() hangs once the wheels have been driven 500 ms (the sketch's
# PL_TEST_HANG_AFTER_DRIVING_MS): tests/host/avrsim/test_avr_watchdog.py proves the hardware
# watchdog resets it with the wheels stopped. Never flashed.
FW_HANGTEST_ELF := $(BUILD)/firmware-hangtest/pipeless.elf
firmware-hangtest: $(FW_HANGTEST_ELF)
$(FW_HANGTEST_ELF): $(FW_SRCS) $(FW_HDRS) $(FW_SKETCH) mk/firmware.mk | apt
	$(call fw_image,$(BUILD)/firmware-hangtest/stage/pipeless,-DPL_TEST_HANG_AFTER_DRIVING_MS=500,$(@D))

# With KEY_FILE=PATH the robot's signing key and ROBOT_ID/OI_MODEL go into its EEPROM too
# (pipeless agv key writes the image; firmware/src/pl_eeprom.h).
FW_EEP       := $(FW_OUT)/eeprom-$(ROBOT_ID).hex
flash: firmware
	$(if $(KEY_FILE),$(ROOT)/.venv/bin/pipeless agv key --key-file $(KEY_FILE) --robot-id $(ROBOT_ID) \
	  --model create$(OI_MODEL) --out $(FW_EEP))
	avrdude -p atmega2560 -c wiring -P $(PORT) -b 115200 -D -U flash:w:$(FW_HEX):i \
	  $(if $(KEY_FILE),-U eeprom:w:$(FW_EEP):i)

# `make test` also proves the image builds and fits.
test: test-firmware-build
test-firmware-build: firmware
