/* Frame signatures; see pl_sign.h. */
#include "pl_sign.h"

/* Never inlined: one copy in flash for its callers, and a symbol `pipeless bench firmware`
 * times on the AVR image. */
#if defined(__GNUC__)
__attribute__((noinline))
#endif
void pl_sign_mac(const pl_hmac_key *k, const pl_frame *f, uint8_t mac[PL_MAC_LEN])
{
    pl_sha256 s;
    uint8_t b[PL_HEADER_LEN + 1u + PL_TS_LEN + PL_TRAILER_LEN];
    uint8_t i;
    pl_hmac_begin(k, &s);
    b[0] = (uint8_t)((uint8_t)(f->major << 4) | (f->minor & 0x0Fu));
    b[1] = f->msg_id;
    b[2] = f->seq;
    pl_sha256_update(&s, b, PL_HEADER_LEN);
    pl_sha256_update(&s, f->payload, f->len);
    b[0] = f->trailer.link_id;
    for (i = 0; i < PL_TS_LEN; i++) b[1u + i] = f->trailer.timestamp[i];
    pl_put_u16(b + 1u + PL_TS_LEN, f->trailer.session);
    b[3u + PL_TS_LEN] = f->trailer.flags;
    pl_sha256_update(&s, b, 1u + PL_TS_LEN + PL_TRAILER_LEN);
    pl_hmac_end(k, &s, mac, PL_MAC_LEN);
}

bool pl_sign_check(const pl_hmac_key *k, const pl_frame *f, uint8_t link)
{
    uint8_t mac[PL_MAC_LEN], diff = 0;
    uint8_t i;
    if (!(f->trailer.flags & PL_FLAG_SIGNED) || f->trailer.link_id != link) return false;
    pl_sign_mac(k, f, mac);
    /* Compare every byte: the time taken tells nothing about where a forgery is wrong. */
    for (i = 0; i < PL_MAC_LEN; i++) diff |= (uint8_t)(mac[i] ^ f->trailer.mac[i]);
    return diff == 0u;
}

int pl_ts_cmp(const uint8_t a[PL_TS_LEN], const uint8_t b[PL_TS_LEN])
{
    uint8_t i = PL_TS_LEN;
    while (i-- > 0u) {
        if (a[i] != b[i]) return a[i] < b[i] ? -1 : 1;
    }
    return 0;
}

static void add_at(uint8_t a[PL_TS_LEN], uint8_t i, uint8_t v)
{
    uint16_t sum;
    for (; i < PL_TS_LEN && v != 0u; i++) {
        sum = (uint16_t)(a[i] + v);
        a[i] = (uint8_t)sum;
        v = (uint8_t)(sum >> 8);
    }
}

void pl_ts_inc(uint8_t a[PL_TS_LEN])
{
    add_at(a, 0, 1);
}

void pl_ts_add_block(uint8_t a[PL_TS_LEN])
{
    add_at(a, 3, 0x10u); /* 2^28 = 0x10 << 24 */
}
