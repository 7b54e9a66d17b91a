/* SHA-256 and HMAC-SHA256; see pl_sha256.h. */
#include "pl_sha256.h"

#include <string.h>

#ifdef __AVR__
#include <avr/pgmspace.h>
#define K_AT(i) pgm_read_dword(&K[i])
#define H0_AT(i) pgm_read_dword(&H0[i])
#define K_ATTR PROGMEM
#else
#define K_AT(i) K[i]
#define H0_AT(i) H0[i]
#define K_ATTR
#endif

/* The round constants: first 32 bits of the fractional parts of the cube roots of the
 * first 64 primes (FIPS 180-4 section 4.2.2). In flash on the AVR (like H0): the AVR
 * would otherwise copy every constant into its 8 KB of RAM. */
static const uint32_t K[64] K_ATTR = {
    0x428a2f98UL, 0x71374491UL, 0xb5c0fbcfUL, 0xe9b5dba5UL, 0x3956c25bUL, 0x59f111f1UL,
    0x923f82a4UL, 0xab1c5ed5UL, 0xd807aa98UL, 0x12835b01UL, 0x243185beUL, 0x550c7dc3UL,
    0x72be5d74UL, 0x80deb1feUL, 0x9bdc06a7UL, 0xc19bf174UL, 0xe49b69c1UL, 0xefbe4786UL,
    0x0fc19dc6UL, 0x240ca1ccUL, 0x2de92c6fUL, 0x4a7484aaUL, 0x5cb0a9dcUL, 0x76f988daUL,
    0x983e5152UL, 0xa831c66dUL, 0xb00327c8UL, 0xbf597fc7UL, 0xc6e00bf3UL, 0xd5a79147UL,
    0x06ca6351UL, 0x14292967UL, 0x27b70a85UL, 0x2e1b2138UL, 0x4d2c6dfcUL, 0x53380d13UL,
    0x650a7354UL, 0x766a0abbUL, 0x81c2c92eUL, 0x92722c85UL, 0xa2bfe8a1UL, 0xa81a664bUL,
    0xc24b8b70UL, 0xc76c51a3UL, 0xd192e819UL, 0xd6990624UL, 0xf40e3585UL, 0x106aa070UL,
    0x19a4c116UL, 0x1e376c08UL, 0x2748774cUL, 0x34b0bcb5UL, 0x391c0cb3UL, 0x4ed8aa4aUL,
    0x5b9cca4fUL, 0x682e6ff3UL, 0x748f82eeUL, 0x78a5636fUL, 0x84c87814UL, 0x8cc70208UL,
    0x90befffaUL, 0xa4506cebUL, 0xbef9a3f7UL, 0xc67178f2UL};

static const uint32_t H0[8] K_ATTR = {0x6a09e667UL, 0xbb67ae85UL, 0x3c6ef372UL, 0xa54ff53aUL,
                               0x510e527fUL, 0x9b05688cUL, 0x1f83d9abUL, 0x5be0cd19UL};

static void load_h0(uint32_t h[8])
{
    uint8_t i;
    for (i = 0; i < 8u; i++) h[i] = H0_AT(i);
}

/* Rotations. avr-gcc turns a 32-bit shift by a constant that is not a multiple of 8 into
 * a loop of 1-bit shifts (~6 cycles a bit), so a rotation by 13 would cost ~200 cycles.
 * Here every rotation is one by whole bytes (register moves) and at most 3 single-bit
 * steps: a SHA-256 block is several times faster on the AVR, and no slower elsewhere. */
#if defined(__GNUC__)
#define PL_INLINE static inline __attribute__((always_inline))
#else
#define PL_INLINE static inline
#endif

PL_INLINE uint32_t ror1(uint32_t x)
{
    uint8_t low = (uint8_t)(x & 1u);
    x >>= 1;
    if (low) x |= 0x80000000UL;
    return x;
}

PL_INLINE uint32_t rol1(uint32_t x)
{
    uint8_t high = (uint8_t)(x >> 24) & 0x80u;
    x <<= 1;
    if (high) x |= 1u;
    return x;
}

#define ROR8(x) (((x) >> 8) | ((x) << 24))
#define ROR16(x) (((x) >> 16) | ((x) << 16))
#define ROR24(x) (((x) >> 24) | ((x) << 8))

PL_INLINE uint32_t big_sigma0(uint32_t x) /* ror 2 ^ ror 13 ^ ror 22 */
{
    uint32_t a = ror1(ror1(x)), b = ROR16(x), c = ROR24(x);
    return a ^ rol1(rol1(rol1(b))) ^ rol1(rol1(c));
}

PL_INLINE uint32_t big_sigma1(uint32_t x) /* ror 6 ^ ror 11 ^ ror 25 */
{
    uint32_t b = ROR8(x);
    return rol1(rol1(b)) ^ ror1(ror1(ror1(b))) ^ ror1(ROR24(x));
}

PL_INLINE uint32_t small_sigma0(uint32_t x) /* ror 7 ^ ror 18 ^ shr 3 */
{
    uint32_t b = ROR16(x);
    return rol1(ROR8(x)) ^ ror1(ror1(b)) ^ (x >> 3);
}

PL_INLINE uint32_t small_sigma1(uint32_t x) /* ror 17 ^ ror 19 ^ shr 10 */
{
    uint32_t a = ror1(ROR16(x));
    return a ^ ror1(ror1(a)) ^ ((x >> 8) >> 2);
}

static uint32_t be32(const uint8_t *p)
{
    return ((uint32_t)p[0] << 24) | ((uint32_t)p[1] << 16) | ((uint32_t)p[2] << 8) | p[3];
}

static void put_be32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)(v >> 24);
    p[1] = (uint8_t)(v >> 16);
    p[2] = (uint8_t)(v >> 8);
    p[3] = (uint8_t)v;
}

/* One block into state h; the schedule rolls in 16 words (64 bytes of stack). */
static void compress(uint32_t h[8], const uint8_t *block)
{
    uint32_t w[16], v[8], t1, t2;
    uint8_t i, j;
    for (i = 0; i < 16u; i++) w[i] = be32(block + 4u * i);
    for (j = 0; j < 8u; j++) v[j] = h[j];
    for (i = 0; i < 64u; i++) {
        uint32_t x;
        if (i >= 16u) {
            uint32_t w15 = w[(i + 1u) & 15u], w2 = w[(i + 14u) & 15u];
            x = w[i & 15u] + small_sigma0(w15) + w[(i + 9u) & 15u] + small_sigma1(w2);
            w[i & 15u] = x;
        } else {
            x = w[i];
        }
        t1 = v[7] + big_sigma1(v[4]) + ((v[4] & v[5]) ^ (~v[4] & v[6])) + K_AT(i) + x;
        t2 = big_sigma0(v[0]) + ((v[0] & v[1]) ^ (v[0] & v[2]) ^ (v[1] & v[2]));
        for (j = 7u; j > 0u; j--) v[j] = v[j - 1u];
        v[4] += t1;
        v[0] = t1 + t2;
    }
    for (j = 0; j < 8u; j++) h[j] += v[j];
}

void pl_sha256_init(pl_sha256 *s)
{
    load_h0(s->h);
    s->count_lo = 0;
    s->count_hi = 0;
    s->n = 0;
}

void pl_sha256_update(pl_sha256 *s, const uint8_t *data, size_t len)
{
    while (len > 0u) {
        size_t take = PL_SHA256_BLOCK - s->n;
        if (take > len) take = len;
        memcpy(s->buf + s->n, data, take);
        s->n = (uint8_t)(s->n + take);
        data += take;
        len -= take;
        s->count_lo += (uint32_t)take;
        if (s->count_lo < (uint32_t)take) s->count_hi++;
        if (s->n == PL_SHA256_BLOCK) {
            compress(s->h, s->buf);
            s->n = 0;
        }
    }
}

void pl_sha256_final(pl_sha256 *s, uint8_t out[PL_SHA256_LEN])
{
    uint32_t bits_hi = (s->count_hi << 3) | (s->count_lo >> 29), bits_lo = s->count_lo << 3;
    uint8_t i;
    s->buf[s->n++] = 0x80u;
    if (s->n > PL_SHA256_BLOCK - 8u) {
        memset(s->buf + s->n, 0, PL_SHA256_BLOCK - s->n);
        compress(s->h, s->buf);
        s->n = 0;
    }
    memset(s->buf + s->n, 0, PL_SHA256_BLOCK - 8u - s->n);
    put_be32(s->buf + 56, bits_hi);
    put_be32(s->buf + 60, bits_lo);
    compress(s->h, s->buf);
    for (i = 0; i < 8u; i++) put_be32(out + 4u * i, s->h[i]);
}

/* State after one block of key ^ pad (the key zero-padded to 64 bytes). */
static void pad_state(uint32_t h[8], const uint8_t *key, size_t key_len, uint8_t pad)
{
    uint8_t block[PL_SHA256_BLOCK];
    uint8_t i;
    for (i = 0; i < PL_SHA256_BLOCK; i++) block[i] = (uint8_t)((i < key_len ? key[i] : 0u) ^ pad);
    load_h0(h);
    compress(h, block);
}

void pl_hmac_key_init(pl_hmac_key *k, const uint8_t *key, size_t key_len)
{
    uint8_t digest[PL_SHA256_LEN];
    if (key_len > PL_SHA256_BLOCK) {
        pl_sha256 s;
        pl_sha256_init(&s);
        pl_sha256_update(&s, key, key_len);
        pl_sha256_final(&s, digest);
        key = digest;
        key_len = PL_SHA256_LEN;
    }
    pad_state(k->inner, key, key_len, 0x36u);
    pad_state(k->outer, key, key_len, 0x5Cu);
}

void pl_hmac_begin(const pl_hmac_key *k, pl_sha256 *s)
{
    memcpy(s->h, k->inner, sizeof s->h);
    s->count_lo = PL_SHA256_BLOCK; /* the key block is already in */
    s->count_hi = 0;
    s->n = 0;
}

void pl_hmac_end(const pl_hmac_key *k, pl_sha256 *s, uint8_t *out, uint8_t out_len)
{
    uint8_t inner[PL_SHA256_LEN], full[PL_SHA256_LEN];
    pl_sha256_final(s, inner);
    memcpy(s->h, k->outer, sizeof s->h);
    s->count_lo = PL_SHA256_BLOCK;
    s->count_hi = 0;
    s->n = 0;
    pl_sha256_update(s, inner, sizeof inner);
    pl_sha256_final(s, full);
    if (out_len > PL_SHA256_LEN) out_len = PL_SHA256_LEN;
    memcpy(out, full, out_len);
}

void pl_hmac_sha256(const uint8_t *key, size_t key_len, const uint8_t *data, size_t len,
                    uint8_t *out, uint8_t out_len)
{
    pl_hmac_key k;
    pl_sha256 s;
    pl_hmac_key_init(&k, key, key_len);
    pl_hmac_begin(&k, &s);
    pl_sha256_update(&s, data, len);
    pl_hmac_end(&k, &s, out, out_len);
}
