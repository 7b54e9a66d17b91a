/*
 * libFuzzer target: the OI reply side of the firmware on arbitrary bytes.
 *
 * Input byte 0 picks the path:
 *   even  pl_oi_decode and the reply parser on a query list taken from the input
 *         (byte 1 = count, then ids), the rest as the robot's reply; checks that a decode
 *         either fails leaving the sensors unchanged, or yields values in their ranges;
 *   odd   a whole pl_core (Create 1 or 2 by bit 1) booted on a fake clock, the rest of the
 *         input as bytes on the OI line interleaved with time steps: whatever the robot
 *         says (garbage, boot banners, short/long replies), the core must not crash, must
 *         stay in a valid state and keep its error counter monotonic.
 * Built and run by mk/fuzz.mk under ASan + UBSan.
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "pl_core.h"
#include "pl_oi.h"

#define CHECK(cond) \
    do { \
        if (!(cond)) abort(); \
    } while (0)

static void fuzz_decode(const uint8_t *data, size_t size)
{
    uint8_t ids[PL_OI_MAX_QUERY];
    uint8_t n, i, len;
    pl_oi_sensors s, before;
    pl_oi_parser p;
    uint32_t t = 1000;
    if (size < 2) return;
    n = (uint8_t)(data[1] % (PL_OI_MAX_QUERY + 1));
    data += 2;
    size -= 2;
    if (size < n) return;
    for (i = 0; i < n; i++) ids[i] = (uint8_t)(7 + data[i] % 38); /* 7..44 */
    data += n;
    size -= n;
    len = (uint8_t)(size > PL_OI_MAX_REPLY ? PL_OI_MAX_REPLY : size);

    memset(&s, 0x5A, sizeof s);
    before = s;
    if (pl_oi_decode(ids, n, data, len, &s)) {
        if (s.have & (1ul << PL_OI_F_MODE)) CHECK(s.oi_mode <= 3);
        if (s.have & (1ul << PL_OI_F_CHARGING_STATE)) CHECK(s.charging_state <= 5);
        if (s.have & (1ul << PL_OI_F_BUMPS)) CHECK((s.bumps_drops & 0xE0u) == 0);
        for (i = 0; i < 4; i++)
            if (s.have & (1ul << (PL_OI_F_CLIFF_LEFT + i))) CHECK(s.cliff[i] <= 4095);
    } else {
        CHECK(memcmp(&s, &before, sizeof s) == 0);
    }

    /* The same bytes through the parser, one per ms. */
    pl_oi_parser_init(&p);
    if (n > 0 && pl_oi_parser_begin(&p, ids, n, t, 30)) {
        size_t k;
        for (k = 0; k < size; k++) {
            pl_oi_status st = pl_oi_parser_push(&p, data[k], ++t);
            CHECK(st == PL_OI_PENDING || st == PL_OI_COMPLETE || st == PL_OI_ERR_LONG ||
                  st == PL_OI_ERR_STRAY);
            st = pl_oi_parser_poll(&p, t, 2);
            if (st == PL_OI_COMPLETE) {
                pl_oi_sensors s2 = before;
                st = pl_oi_parser_take(&p, &s2);
                CHECK(st == PL_OI_COMPLETE || st == PL_OI_ERR_IMPLAUSIBLE);
            }
            CHECK(p.got <= p.expected && p.expected <= PL_OI_MAX_REPLY);
        }
    }
}

static void fuzz_core(const uint8_t *data, size_t size)
{
    static pl_core c; /* large: keep it off the stack */
    pl_core_config cfg;
    uint32_t now = 0;
    uint16_t errors;
    size_t k;
    memset(&cfg, 0, sizeof cfg); /* no signing key */
    cfg.robot_id = 3;
    cfg.oi_model = (data[0] & 2u) ? PL_OI_MODEL_CREATE2 : PL_OI_MODEL_CREATE1;
    cfg.reset_cause = 0;
    cfg.entropy = 0;
    pl_core_init(&c, &cfg, 0);
    for (now = 1; now <= 45; now++) pl_core_step(&c, now); /* start sequence done */
    errors = c.oi_errors;
    for (k = 1; k < size; k++) {
        uint8_t b = data[k];
        if (b == 0xF5 && k + 1 < size) { /* escape: next byte = time step of 1..16 ms */
            uint32_t dt = (uint32_t)(data[++k] & 15u) + 1u;
            while (dt--) pl_core_step(&c, ++now);
        } else {
            pl_core_oi_rx(&c, b, now);
        }
        if ((k & 3u) == 0u) pl_core_step(&c, ++now);
        CHECK(c.oi_errors >= errors); /* counters never go back */
        errors = c.oi_errors;
        CHECK(pl_core_state(&c) <= PL_FW_STATE_FAULT);
        CHECK(c.parser.got <= c.parser.expected);
        while (pl_core_oi_tx_pop(&c) >= 0) {
        }
        while (pl_core_radio_tx_pop(&c) >= 0) {
        }
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 1) return 0;
    if (data[0] & 1u) fuzz_core(data, size);
    else fuzz_decode(data, size);
    return 0;
}
