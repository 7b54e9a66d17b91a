/*
 * pl_sha256 — SHA-256 (FIPS 180-4) and HMAC-SHA256 (RFC 2104) for the frame signatures.
 *
 * Small rather than fast: one 64-byte block buffer and a rolling 16-word message schedule,
 * no tables beyond the 64 round constants (kept in flash on the AVR). C99, no heap, no
 * HAL. Debian ships no AVR crypto library, so the firmware carries its own; the native
 * tests check it against the FIPS 180-4 examples, RFC 4231 and Python's hashlib.
 *
 * HMAC keys of up to 64 bytes (the link keys are 32) are used as they are; a longer key
 * is hashed first, as RFC 2104 says. pl_hmac_key keeps the inner and outer states after
 * the key block, so each MAC costs only the message blocks plus one outer block.
 */
#ifndef PL_SHA256_H
#define PL_SHA256_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define PL_SHA256_LEN 32u
#define PL_SHA256_BLOCK 64u

typedef struct {
    uint32_t h[8];
    uint32_t count_lo, count_hi; /* message bytes so far (64-bit count) */
    uint8_t buf[PL_SHA256_BLOCK];
    uint8_t n;                   /* bytes in buf */
} pl_sha256;

void pl_sha256_init(pl_sha256 *s);
void pl_sha256_update(pl_sha256 *s, const uint8_t *data, size_t len);
void pl_sha256_final(pl_sha256 *s, uint8_t out[PL_SHA256_LEN]);

/* HMAC-SHA256 with the key's inner and outer states precomputed. */
typedef struct {
    uint32_t inner[8], outer[8]; /* states after (key ^ ipad) and (key ^ opad) */
} pl_hmac_key;

void pl_hmac_key_init(pl_hmac_key *k, const uint8_t *key, size_t key_len);
/* Start a MAC: s continues from the inner state. Feed the message with pl_sha256_update. */
void pl_hmac_begin(const pl_hmac_key *k, pl_sha256 *s);
/* Finish: out gets the first out_len (1..32) bytes of the MAC. */
void pl_hmac_end(const pl_hmac_key *k, pl_sha256 *s, uint8_t *out, uint8_t out_len);
/* One-shot HMAC-SHA256 (tests): out_len bytes of the MAC of data under key. */
void pl_hmac_sha256(const uint8_t *key, size_t key_len, const uint8_t *data, size_t len,
                    uint8_t *out, uint8_t out_len);

#ifdef __cplusplus
}
#endif
#endif
