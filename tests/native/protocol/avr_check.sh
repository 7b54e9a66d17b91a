#!/usr/bin/env bash
# The protocol C files (framing, generated codec, SHA-256) build for the ATmega2560 with avr-gcc (C99, -Wall -Wextra -Werror
# -pedantic) and use no static RAM (the firmware's budget is 2.5 KB; the decoder state
# lives in structs the firmware owns). Usage: avr_check.sh FW_SRC_DIR OUT_DIR
set -euo pipefail
src=$1
out=$2
mkdir -p "$out"
for f in pl_frame protocol_gen pl_sha256; do
  avr-gcc -mmcu=atmega2560 -std=c99 -Os -Wall -Wextra -Werror -pedantic \
    -ffunction-sections -fdata-sections -c "$src/$f.c" -o "$out/$f.o"
done
# Berkeley format: text data bss dec hex filename; for objects .rodata counts as text,
# so check the RAM-resident sections explicitly.
ram=0
while read -r _ name size _; do
  case $name in .data* | .bss* | .rodata*) ram=$((ram + 16#$size)) ;; esac
done < <(avr-objdump -h "$out/pl_frame.o" "$out/protocol_gen.o" "$out/pl_sha256.o" | grep -E '^ +[0-9]+ ')
avr-size "$out/pl_frame.o" "$out/protocol_gen.o" "$out/pl_sha256.o"
echo "static RAM used by the protocol code: $ram bytes"
test "$ram" -eq 0
