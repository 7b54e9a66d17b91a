/*
 * The firmware-in-the-loop C ABI.
 *
 * Two libraries implement exactly this interface, so the Python simulator
 * (host/pipeless/sim/firmware.py) loads either without knowing which it has:
 *   firmware/sil    -> build/libpipeless_sil.so     the portable core compiled for the host
 *   firmware/avrsim -> build/libpipeless_avrsim.so  the real .elf running under simavr
 *
 * The simulator owns time. It calls pl_fw_advance(until_us) with a monotonically
 * increasing simulated time; the firmware runs up to that instant and no further.
 * Bytes handed in with *_rx before an advance arrive at the firmware's UART during that
 * advance (the SIL build sees them at the start of the advance; the AVR build clocks them
 * in at the line's baud rate). Bytes the firmware sent are collected with *_tx.
 *
 * "radio" is UART0 (XBee, host protocol), "oi" is UART1 (the Create's Open Interface).
 */
#ifndef PIPELESS_FW_ABI_H
#define PIPELESS_FW_ABI_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define PL_FW_ABI_VERSION 2

typedef struct pl_fw_config {
    uint8_t robot_id;      /* 1..255, reported in INFO */
    uint8_t oi_model;      /* 1 = Create 1, 2 = Create 2 (protocol enum oi_model) */
    uint32_t radio_baud;   /* 57600 */
    uint32_t oi_baud;      /* 57600 for Create 1, 115200 for Create 2 */
    const char *elf_path;  /* AVR build only: the Mega image to load; ignored by SIL */
    const uint8_t *eeprom; /* initial EEPROM contents (firmware/src/pl_eeprom.h: key, */
    uint32_t eeprom_len;   /* timestamp mark); NULL = erased. A reboot passes pl_fw_eeprom's */
} pl_fw_config;

typedef struct pl_fw pl_fw; /* opaque */

/* ABI version this library implements (PL_FW_ABI_VERSION). */
int pl_fw_abi_version(void);

/* Create one firmware instance at simulated time 0. NULL on failure
 * (pl_fw_last_error() says why). */
pl_fw *pl_fw_create(const pl_fw_config *cfg);
void pl_fw_destroy(pl_fw *fw);
const char *pl_fw_last_error(void);

/* Bytes travelling to the firmware. */
void pl_fw_radio_rx(pl_fw *fw, const uint8_t *data, size_t len);
void pl_fw_oi_rx(pl_fw *fw, const uint8_t *data, size_t len);

/* Run the firmware until simulated time until_us (microseconds since create). */
void pl_fw_advance(pl_fw *fw, uint64_t until_us);

/* Bytes the firmware sent; returns the count copied (at most cap), oldest first. */
size_t pl_fw_radio_tx(pl_fw *fw, uint8_t *buf, size_t cap);
size_t pl_fw_oi_tx(pl_fw *fw, uint8_t *buf, size_t cap);

/* The emulated EEPROM as the firmware left it (up to cap bytes from address 0). */
size_t pl_fw_eeprom(pl_fw *fw, uint8_t *buf, size_t cap);

#ifdef __cplusplus
}
#endif
#endif
