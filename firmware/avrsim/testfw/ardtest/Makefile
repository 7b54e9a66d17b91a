# Arduino-Makefile build of the harness's Arduino-core test image (see mk/avrsim.mk).
BOARD_TAG     = mega
BOARD_SUB     = atmega2560
ARDUINO_DIR   = /usr/share/arduino
ARDMK_DIR     = /usr/share/arduino
AVR_TOOLS_DIR = /usr
CPPFLAGS     += -DDECIMAL_DIG=__DECIMAL_DIG__
include /usr/share/arduino/Arduino.mk
