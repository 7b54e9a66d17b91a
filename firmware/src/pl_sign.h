/*
 * pl_sign — frame signatures (protocol/SPEC.md, section 3 "Signed frames").
 *
 * A signed frame carries link_id, a 48-bit timestamp and a 6-byte MAC in its trailer:
 *   mac = HMAC-SHA256(key, header | payload | link_id | timestamp | session | flags)[0..6)
 * i.e. every byte of the frame before the CRC except the MAC itself. link_id says which
 * way the frame travels (PL_LINK_HOST host -> AGV, PL_LINK_AGV AGV -> host), so a frame
 * of one direction can never be reflected back as the other. Each receiver accepts a
 * signed frame only if its timestamp is newer than the last it accepted (replay).
 *
 * Timestamps are 48-bit little-endian byte arrays here: the AVR then needs no 64-bit
 * arithmetic, only a compare, an increment and a block step.
 */
#ifndef PL_SIGN_H
#define PL_SIGN_H

#include <stdbool.h>
#include <stdint.h>

#include "pl_frame.h"
#include "pl_sha256.h"

#ifdef __cplusplus
extern "C" {
#endif

#define PL_KEY_LEN 32u
#define PL_TS_LEN 6u
#define PL_LINK_HOST 0u /* frames from the host to an AGV */
#define PL_LINK_AGV 1u  /* frames from an AGV to its host */

/* The MAC of frame (major, minor, msg_id, seq, payload, trailer) under k; the trailer's
 * own mac field is not read. */
void pl_sign_mac(const pl_hmac_key *k, const pl_frame *f, uint8_t mac[PL_MAC_LEN]);
/* True when f is SIGNED, its link id is `link` and its MAC verifies under k. */
bool pl_sign_check(const pl_hmac_key *k, const pl_frame *f, uint8_t link);

/* Timestamps: compare (<0, 0, >0), copy, increment by one, advance by one block of
 * 2^28 (the step of the persisted high-water mark: ~45 minutes of a host's 10 us clock). */
int pl_ts_cmp(const uint8_t a[PL_TS_LEN], const uint8_t b[PL_TS_LEN]);
void pl_ts_inc(uint8_t a[PL_TS_LEN]);
void pl_ts_add_block(uint8_t a[PL_TS_LEN]);

#ifdef __cplusplus
}
#endif
#endif
