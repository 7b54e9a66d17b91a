/* pl_oi — OI command encoding and 142/149 reply parsing (see pl_oi.h). */
#include "pl_oi.h"

#include <string.h>

/* Sizes of the single packets 7..44 (index = id - 7); 0 for packets the firmware never
 * asks for. Sizes from the Create OI v2 and Create 2 OI manuals. */
static const uint8_t k_sizes[44 - 7 + 1] = {
    /*  7 */ 1, 1, 1, 1, 1, 1, 1, 1, 1, 1,
    /* 17 */ 1, 1, 2, 2, 1, 2, 2, 1, 2, 2,
    /* 27 */ 2, 2, 2, 2, 2, 1, 2, 1, 1, 1,
    /* 37 */ 1, 1, 2, 2, 2, 2, 2, 2,
};

uint8_t pl_oi_packet_size(uint8_t id)
{
    if (id < 7u || id > 44u) return 0;
    return k_sizes[id - 7u];
}

size_t pl_oi_cmd_start(uint8_t *out)
{
    out[0] = PL_OI_OP_START;
    return 1;
}

size_t pl_oi_cmd_mode(uint8_t *out, bool full)
{
    out[0] = full ? PL_OI_OP_FULL : PL_OI_OP_SAFE;
    return 1;
}

int16_t pl_oi_clamp_speed(int32_t v, int16_t limit)
{
    if (limit > PL_OI_MAX_SPEED) limit = PL_OI_MAX_SPEED;
    if (limit < 0) limit = 0;
    if (v > limit) return limit;
    if (v < -limit) return (int16_t)-limit;
    return (int16_t)v;
}

static void put_be16(uint8_t *p, int16_t v)
{
    uint16_t u = (uint16_t)v;
    p[0] = (uint8_t)(u >> 8);
    p[1] = (uint8_t)(u & 0xFFu);
}

size_t pl_oi_cmd_drive_direct(uint8_t *out, int16_t right_mm_s, int16_t left_mm_s,
                              int16_t limit)
{
    out[0] = PL_OI_OP_DRIVE_DIRECT;
    put_be16(out + 1, pl_oi_clamp_speed(right_mm_s, limit));
    put_be16(out + 3, pl_oi_clamp_speed(left_mm_s, limit));
    return 5;
}

size_t pl_oi_cmd_query(uint8_t *out, const uint8_t *ids, uint8_t n)
{
    uint8_t i;
    if (n == 0u || n > PL_OI_MAX_QUERY) return 0;
    for (i = 0; i < n; i++)
        if (pl_oi_packet_size(ids[i]) == 0u) return 0;
    if (n == 1u) {
        out[0] = PL_OI_OP_SENSORS;
        out[1] = ids[0];
        return 2;
    }
    out[0] = PL_OI_OP_QUERY_LIST;
    out[1] = n;
    memcpy(out + 2, ids, n);
    return (size_t)n + 2u;
}

static uint16_t be16(const uint8_t *p)
{
    return (uint16_t)(((uint16_t)p[0] << 8) | p[1]);
}

/* Decode one packet into t; false if its value is physically impossible (which is what a
 * misaligned reply usually looks like: a high byte where a low byte should be). */
static bool decode_one(uint8_t id, const uint8_t *p, uint8_t size, pl_oi_sensors *t)
{
    uint16_t u = size == 2u ? be16(p) : p[0]; /* never read past a 1-byte packet */
    int16_t s = (int16_t)u;
    switch (id) {
    case PL_OI_PKT_BUMPS:
        if (p[0] & 0xE0u) return false; /* bits 5..7 are always 0 */
        t->bumps_drops = p[0];
        t->have |= 1ul << PL_OI_F_BUMPS;
        return true;
    case PL_OI_PKT_DISTANCE:
        t->distance_mm = s;
        t->have |= 1ul << PL_OI_F_DISTANCE;
        return true;
    case PL_OI_PKT_ANGLE:
        t->angle_deg = s;
        t->have |= 1ul << PL_OI_F_ANGLE;
        return true;
    case PL_OI_PKT_CHARGING_STATE:
        if (p[0] > 5u) return false;
        t->charging_state = p[0];
        t->have |= 1ul << PL_OI_F_CHARGING_STATE;
        return true;
    case PL_OI_PKT_VOLTAGE:
        if (u > 25000u) return false; /* 14.4 V pack; nothing above 25 V is real */
        t->voltage_mv = u;
        t->have |= 1ul << PL_OI_F_VOLTAGE;
        return true;
    case PL_OI_PKT_CURRENT:
        t->current_ma = s;
        t->have |= 1ul << PL_OI_F_CURRENT;
        return true;
    case PL_OI_PKT_TEMPERATURE:
        if ((int8_t)p[0] < -40 || (int8_t)p[0] > 100) return false;
        t->temperature_c = (int8_t)p[0];
        t->have |= 1ul << PL_OI_F_TEMPERATURE;
        return true;
    case PL_OI_PKT_CHARGE:
        t->charge_mah = u;
        t->have |= 1ul << PL_OI_F_CHARGE;
        return true;
    case PL_OI_PKT_CAPACITY:
        t->capacity_mah = u;
        t->have |= 1ul << PL_OI_F_CAPACITY;
        return true;
    case PL_OI_PKT_CLIFF_LEFT:
    case PL_OI_PKT_CLIFF_FRONT_LEFT:
    case PL_OI_PKT_CLIFF_FRONT_RIGHT:
    case PL_OI_PKT_CLIFF_RIGHT:
        if (u > 4095u) return false;
        t->cliff[id - PL_OI_PKT_CLIFF_LEFT] = u;
        t->have |= 1ul << (PL_OI_F_CLIFF_LEFT + (id - PL_OI_PKT_CLIFF_LEFT));
        return true;
    case PL_OI_PKT_MODE:
        if (p[0] > 3u) return false;
        t->oi_mode = p[0];
        t->have |= 1ul << PL_OI_F_MODE;
        return true;
    case PL_OI_PKT_REQ_RIGHT:
    case PL_OI_PKT_REQ_LEFT:
        if (s > PL_OI_MAX_SPEED || s < -PL_OI_MAX_SPEED) return false;
        if (id == PL_OI_PKT_REQ_RIGHT) {
            t->req_right_mm_s = s;
            t->have |= 1ul << PL_OI_F_REQ_RIGHT;
        } else {
            t->req_left_mm_s = s;
            t->have |= 1ul << PL_OI_F_REQ_LEFT;
        }
        return true;
    case PL_OI_PKT_ENC_LEFT:
        t->enc_left = u;
        t->have |= 1ul << PL_OI_F_ENC_LEFT;
        return true;
    case PL_OI_PKT_ENC_RIGHT:
        t->enc_right = u;
        t->have |= 1ul << PL_OI_F_ENC_RIGHT;
        return true;
    default:
        return true; /* known size, not decoded: skipped */
    }
}

bool pl_oi_decode(const uint8_t *ids, uint8_t n, const uint8_t *data, uint8_t len,
                  pl_oi_sensors *s)
{
    pl_oi_sensors t = *s;
    uint8_t i, off = 0;
    t.have = 0;
    for (i = 0; i < n; i++) {
        uint8_t sz = pl_oi_packet_size(ids[i]);
        if (sz == 0u || (unsigned)off + sz > len) return false;
        if (!decode_one(ids[i], data + off, sz, &t)) return false;
        off = (uint8_t)(off + sz);
    }
    if (off != len) return false;
    *s = t;
    return true;
}

void pl_oi_parser_init(pl_oi_parser *p)
{
    memset(p, 0, sizeof *p);
}

bool pl_oi_parser_begin(pl_oi_parser *p, const uint8_t *ids, uint8_t n, uint32_t now_ms,
                        uint32_t timeout_ms)
{
    uint8_t i;
    unsigned total = 0;
    if (n == 0u || n > PL_OI_MAX_QUERY) return false;
    for (i = 0; i < n; i++) {
        uint8_t sz = pl_oi_packet_size(ids[i]);
        if (sz == 0u) return false;
        total += sz;
    }
    if (total > PL_OI_MAX_REPLY) return false;
    memcpy(p->ids, ids, n);
    p->n_ids = n;
    p->expected = (uint8_t)total;
    p->got = 0;
    p->active = true;
    p->long_reply = false;
    p->sent_ms = now_ms;
    p->deadline_ms = now_ms + timeout_ms;
    return true;
}

pl_oi_status pl_oi_parser_push(pl_oi_parser *p, uint8_t byte, uint32_t now_ms)
{
    p->last_rx_ms = now_ms;
    if (!p->active) return PL_OI_ERR_STRAY;
    if (p->got >= p->expected) {
        p->long_reply = true;
        return PL_OI_ERR_LONG;
    }
    p->buf[p->got++] = byte;
    return p->got == p->expected ? PL_OI_COMPLETE : PL_OI_PENDING;
}

static bool reached(uint32_t now, uint32_t t)
{
    return (int32_t)(now - t) >= 0;
}

pl_oi_status pl_oi_parser_poll(pl_oi_parser *p, uint32_t now_ms, uint32_t settle_ms)
{
    if (!p->active) return PL_OI_IDLE;
    if (p->long_reply) {
        p->active = false;
        return PL_OI_ERR_LONG;
    }
    if (p->got < p->expected) {
        if (reached(now_ms, p->deadline_ms)) {
            p->active = false;
            return PL_OI_ERR_TIMEOUT;
        }
        return PL_OI_PENDING;
    }
    /* Complete: wait until the line has been quiet for settle_ms so a long reply shows. */
    if (!reached(now_ms, p->last_rx_ms + settle_ms)) return PL_OI_PENDING;
    return PL_OI_COMPLETE;
}

pl_oi_status pl_oi_parser_take(pl_oi_parser *p, pl_oi_sensors *s)
{
    bool ok;
    if (!p->active || p->got != p->expected || p->long_reply) {
        p->active = false;
        return PL_OI_ERR_LONG;
    }
    p->active = false;
    ok = pl_oi_decode(p->ids, p->n_ids, p->buf, p->got, s);
    return ok ? PL_OI_COMPLETE : PL_OI_ERR_IMPLAUSIBLE;
}

bool pl_oi_parser_line_quiet(const pl_oi_parser *p, uint32_t now_ms, uint32_t quiet_ms)
{
    if (p->active) return false;
    return reached(now_ms, p->last_rx_ms + quiet_ms);
}
