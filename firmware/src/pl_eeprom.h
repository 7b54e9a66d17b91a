/*
 * pl_eeprom — what the firmware keeps in EEPROM, and how a boot reads it.
 *
 *   offset  size  content
 *   0       1     0xA5 when bytes 1..2 are set
 *   1       1     robot id (1..254)
 *   2       1     OI model (1 Create 1, 2 Create 2)
 *   3       1     0x5A when a signing key is set (anything else: no key, unsigned link)
 *   4       32    the robot's secret signing key
 *   36      2     CRC-16/CCITT-FALSE of bytes 3..35, little-endian (a half-written key
 *                 reads as "no key", never as a wrong key; the host then refuses the
 *                 robot, whose plant file names a key)
 *   38      8     timestamp high-water mark, slot A: u48 little-endian + CRC-16 of it
 *   46      8     slot B, the same. Marks are written to the slot not holding the newer
 *                 valid mark, so a write torn by a reset leaves the previous mark
 *
 * `pipeless agv key` writes this image (make flash KEY_FILE=... loads it with avrdude);
 * the simulators keep it in an emulated EEPROM. The firmware itself only ever rewrites
 * the mark (pl_core_take_ts_mark), once per block of 2^28 timestamp steps.
 */
#ifndef PL_EEPROM_H
#define PL_EEPROM_H

#include <stdint.h>

#include "pl_core.h"

#ifdef __cplusplus
extern "C" {
#endif

#define PL_EE_ID_MAGIC 0xA5u
#define PL_EE_KEY_MAGIC 0x5Au
#define PL_EE_KEY_AT 4u
#define PL_EE_CRC_AT 36u
#define PL_EE_MARK_AT 38u /* slot A; slot B follows */
#define PL_EE_SLOT_LEN 8u
#define PL_EE_LEN 54u

/* Fill cfg's robot id / model (when set), key and timestamp mark from an image of the
 * first PL_EE_LEN bytes of EEPROM. key_buf (PL_KEY_LEN bytes) holds the key cfg->key
 * then points to. */
void pl_eeprom_read_config(const uint8_t img[PL_EE_LEN], pl_core_config *cfg,
                           uint8_t key_buf[PL_KEY_LEN]);
/* Write a new mark into the image's older slot; returns that slot's offset (the
 * PL_EE_SLOT_LEN bytes there are what the board stores). */
uint8_t pl_eeprom_put_mark(uint8_t img[PL_EE_LEN], const uint8_t mark[PL_TS_LEN]);

#ifdef __cplusplus
}
#endif
#endif
