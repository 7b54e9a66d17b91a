/*
 * libFuzzer target: frame sequences into the firmware core's command state machine.
 *
 * A pl_core (Create 1 or 2 by input byte 0 bit 0; with a signing key when bit 1 is set)
 * boots against a minimal fake Create that
 * answers every 149 query with plausible sensor bytes, so commands reach every state
 * (IDLE, DRIVE, MOVE, TURN, DOCKING, DOCKED, UNDOCKING, FAULT). The rest of the input is a
 * program of 3-byte-headed operations:
 *   op % 8 == 0  HELLO with a nonce from the input (opens or repeats a session)
 *   op % 8 == 1  a well-formed command of the current session: id and payload from input
 *   op % 8 == 2  the same, but in another session (must change nothing)
 *   op % 8 == 3  raw bytes to the radio (garbage, partial frames)
 *   op % 8 == 4  time passes (4..256 ms in 4 ms steps, the fake Create keeps answering)
 *   op % 8 == 5  the bumper or a wheel drop changes (sensor bits)
 *   op % 8 == 6  keyed robot: a command of the current session that is unsigned, signed
 *                with another key, or a replay of the last signed frame (must change nothing)
 *   other        one millisecond
 * On a keyed robot the host's frames of op 0 and 1 are signed with the robot's key.
 * Invariants checked after every operation: the state is a fw_state; the wheels commanded
 * to the Create stay within the speed cap; a frame of another session (or of no session)
 * leaves the state, the wheels, the watchdog clock and the session untouched, and so does
 * every frame of op 6; the session is never 0 after a HELLO. Built and run by mk/fuzz.mk under ASan + UBSan.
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

/* The fake Create: answers 149 [n] [ids] with n plausible packets, in Safe mode. */
typedef struct {
    uint8_t cmd[PL_OI_MAX_QUERY + 2];
    uint8_t n;
    uint8_t bumps;
    uint16_t enc;
    uint8_t reply[64];
    uint8_t reply_n;
} fake_create;

static uint8_t packet(fake_create *f, uint8_t id, uint8_t *out)
{
    uint8_t size = pl_oi_packet_size(id);
    uint16_t v = 0;
    switch (id) {
    case PL_OI_PKT_BUMPS: v = f->bumps; break;
    case PL_OI_PKT_VOLTAGE: v = 15200; break;
    case PL_OI_PKT_CHARGE: v = 3000; break;
    case PL_OI_PKT_CAPACITY: v = 3500; break;
    case PL_OI_PKT_MODE: v = PL_OI_MODE_SAFE; break;
    case PL_OI_PKT_CLIFF_LEFT: case PL_OI_PKT_CLIFF_RIGHT: v = 2000; break;
    case PL_OI_PKT_CLIFF_FRONT_LEFT: case PL_OI_PKT_CLIFF_FRONT_RIGHT: v = 300; break;
    case PL_OI_PKT_ENC_LEFT: case PL_OI_PKT_ENC_RIGHT: v = f->enc; break;
    case PL_OI_PKT_DISTANCE: v = 3; break;
    default: v = 0; break;
    }
    if (size == 1) {
        out[0] = (uint8_t)v;
    } else if (size == 2) {
        out[0] = (uint8_t)(v >> 8);
        out[1] = (uint8_t)v;
    }
    return size;
}

/* Take the core's OI output; queue a reply to a complete 149 query. */
static void fake_rx(fake_create *f, pl_core *c)
{
    int b;
    while ((b = pl_core_oi_tx_pop(c)) >= 0) {
        if (f->n == 0 && b != PL_OI_OP_QUERY_LIST) continue; /* drive/mode commands */
        if (f->n < sizeof f->cmd) f->cmd[f->n++] = (uint8_t)b;
        if (f->n >= 2 && f->n == (size_t)f->cmd[1] + 2u) {
            uint8_t i;
            f->reply_n = 0;
            for (i = 0; i < f->cmd[1] && f->reply_n + 2u <= sizeof f->reply; i++)
                f->reply_n = (uint8_t)(f->reply_n + packet(f, f->cmd[2 + i], f->reply + f->reply_n));
            f->n = 0;
            f->enc = (uint16_t)(f->enc + 7u);
        }
    }
}

static void tick_by(pl_core *c, fake_create *f, uint32_t *now, uint32_t ms)
{
    uint8_t i;
    *now += ms;
    fake_rx(f, c);
    for (i = 0; i < f->reply_n; i++) pl_core_oi_rx(c, f->reply[i], *now);
    f->reply_n = 0;
    pl_core_step(c, *now);
    while (pl_core_radio_tx_pop(c) >= 0) {
    }
}

static void tick(pl_core *c, fake_create *f, uint32_t *now)
{
    tick_by(c, f, now, 1);
}

static const uint8_t KEY[PL_KEY_LEN] = {7, 1, 8, 2, 8, 1, 8, 2, 8, 4, 5, 9, 0, 4, 5, 2,
                                         3, 5, 3, 6, 0, 2, 8, 7, 4, 7, 1, 3, 5, 2, 6, 6};
static pl_hmac_key signer;          /* the host's key state, when it signs */
static uint8_t host_ts[PL_TS_LEN];  /* the host's clock */
static uint8_t last_signed[PL_MAX_ENCODED];
static size_t last_signed_n;

/* A frame of this session; signed with k when k is not NULL. */
static void send_as(pl_core *c, uint8_t id, uint8_t seq, const uint8_t *p, uint8_t len,
                    uint16_t session, uint32_t now, const pl_hmac_key *k)
{
    uint8_t enc[PL_MAX_ENCODED];
    pl_frame f;
    size_t n, i;
    memset(&f.trailer, 0, sizeof f.trailer);
    f.trailer.session = session;
    if (k != NULL) {
        f.major = PL_PROTO_MAJOR;
        f.minor = PL_PROTO_MINOR;
        f.msg_id = id;
        f.seq = seq;
        f.len = len;
        memcpy(f.payload, p, len);
        f.trailer.flags = PL_FLAG_SIGNED;
        f.trailer.link_id = PL_LINK_HOST;
        if (pl_ts_cmp(c->ts, host_ts) > 0) memcpy(host_ts, c->ts, PL_TS_LEN); /* follow it */
        pl_ts_inc(host_ts);
        memcpy(f.trailer.timestamp, host_ts, PL_TS_LEN);
        pl_sign_mac(k, &f, f.trailer.mac);
    }
    n = pl_frame_encode(id, seq, p, len, &f.trailer, enc, sizeof enc);
    if (k == &signer) {
        memcpy(last_signed, enc, n);
        last_signed_n = n;
    }
    pl_core_radio_rx(c, 0, now); /* a delimiter first ends whatever raw bytes came before */
    for (i = 0; i < n; i++) pl_core_radio_rx(c, enc[i], now);
}

static int keyed; /* this input's robot has the key */

static void send(pl_core *c, uint8_t id, uint8_t seq, const uint8_t *p, uint8_t len,
                 uint16_t session, uint32_t now)
{
    send_as(c, id, seq, p, len, session, now, keyed ? &signer : NULL);
}

static const uint8_t COMMANDS[] = {PL_MSG_PING, PL_MSG_DRIVE, PL_MSG_STOP, PL_MSG_MOVE,
                                   PL_MSG_TURN, PL_MSG_DOCK, PL_MSG_UNDOCK, PL_MSG_SET_PARAM,
                                   PL_MSG_GET_PARAM, PL_MSG_SET_POSE, PL_MSG_TELEMETRY, 0x7E};

static void check_invariants(const pl_core *c)
{
    int32_t cap = pl_core_param(c, PL_PARAM_SPEED_CAP_MM_S);
    CHECK(c->state <= PL_FW_STATE_FAULT);
    CHECK(c->cmd_left <= cap && c->cmd_left >= -cap);
    CHECK(c->cmd_right <= cap && c->cmd_right >= -cap);
}

/* The core booted against the fake Create, once per model: every input starts from a copy
 * (booting takes 400 simulated ms, far longer than most programs). */
static pl_core booted[4];
static fake_create booted_oi[4];
static uint32_t booted_at[4];
static int have_booted[4];

/* m: bit 0 Create 2, bit 1 keyed. */
static void boot(int m, uint8_t entropy)
{
    pl_core_config cfg;
    pl_core *c = &booted[m];
    int model_bit = m & 1;
    uint32_t now = 0;
    memset(&booted_oi[m], 0, sizeof booted_oi[m]);
    memset(&cfg, 0, sizeof cfg);
    cfg.robot_id = 5;
    cfg.oi_model = model_bit ? PL_OI_MODEL_CREATE2 : PL_OI_MODEL_CREATE1;
    cfg.reset_cause = 0;
    cfg.entropy = entropy;
    cfg.key = (m & 2) ? KEY : NULL;
    pl_core_init(c, &cfg, now);
    while (now < 400) tick(c, &booted_oi[m], &now); /* the OI answers: IDLE */
    CHECK(c->state == PL_FW_STATE_IDLE);
    booted_at[m] = now;
    have_booted[m] = 1;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static pl_core c;
    fake_create f;
    uint32_t now;
    uint8_t seq = 1;
    size_t i = 1;
    int m;
    if (size < 1) return 0;
    m = data[0] & 3;
    keyed = (m & 2) != 0;
    pl_hmac_key_init(&signer, KEY, PL_KEY_LEN);
    memset(host_ts, 0, sizeof host_ts);
    last_signed_n = 0;
    if (!have_booted[m]) boot(m, 0x5A);
    c = booted[m];
    f = booted_oi[m];
    now = booted_at[m];
    pl_core_add_entropy(&c, data[0]);

    while (i + 2 < size) {
        uint8_t op = data[i], a = data[i + 1], len = data[i + 2];
        const uint8_t *arg = data + i + 3;
        size_t avail = size - i - 3;
        if (len > PL_MAX_PAYLOAD) len = PL_MAX_PAYLOAD;
        if (len > avail) len = (uint8_t)avail;
        i += 3u;
        switch (op % 8u) {
        case 0: {
            pl_hello_t h;
            uint8_t p[PL_HELLO_MAX_LEN];
            h.host_major = PL_PROTO_MAJOR;
            h.host_minor = PL_PROTO_MINOR;
            h.host_nonce = (uint32_t)a * 2654435761UL + len;
            send(&c, PL_MSG_HELLO, seq++, p, pl_pack_hello(&h, p), 0, now);
            CHECK(c.session != 0);
            len = 0;
            break;
        }
        case 1:
            send(&c, COMMANDS[a % sizeof COMMANDS], seq++, arg, len, c.session, now);
            i += len;
            break;
        case 2: {
            pl_core before = c;
            uint16_t other = (uint16_t)(c.session ^ (1u + a));
            send(&c, COMMANDS[a % sizeof COMMANDS], seq++, arg, len, other, now);
            CHECK(c.state == before.state && c.session == before.session);
            CHECK(c.cmd_left == before.cmd_left && c.cmd_right == before.cmd_right);
            CHECK(c.want_left == before.want_left && c.want_right == before.want_right);
            CHECK(c.last_host_ms == before.last_host_ms);
            CHECK(c.dedup_n == before.dedup_n);
            i += len;
            break;
        }
        case 3: {
            size_t k;
            for (k = 0; k < len; k++) pl_core_radio_rx(&c, arg[k], now);
            i += len;
            break;
        }
        case 4: { /* in 4 ms steps: the replies are late by up to 4 ms, well in time */
            uint16_t k;
            for (k = 0; k <= a; k += 4u) tick_by(&c, &f, &now, 4);
            len = 0;
            break;
        }
        case 5:
            f.bumps = (uint8_t)(a & (PL_OI_BUMPS | PL_OI_DROPS));
            len = 0;
            break;
        case 6: {
            pl_core before = c;
            uint8_t id = COMMANDS[a % sizeof COMMANDS];
            if (!keyed) break;
            if (id == PL_MSG_STOP) id = PL_MSG_MOVE; /* an unsigned STOP may stop: by design */
            if (a & 0x40u) {
                pl_hmac_key other;
                uint8_t wrong[PL_KEY_LEN];
                memcpy(wrong, KEY, sizeof wrong);
                wrong[a % PL_KEY_LEN] ^= (uint8_t)(1u + (a >> 3));
                pl_hmac_key_init(&other, wrong, PL_KEY_LEN);
                send_as(&c, id, seq++, arg, len, c.session, now, &other);
            } else if ((a & 0x80u) && last_signed_n > 0) {
                size_t k;
                pl_core_radio_rx(&c, 0, now);
                for (k = 0; k < last_signed_n; k++) pl_core_radio_rx(&c, last_signed[k], now);
            } else {
                send_as(&c, id, seq++, arg, len, c.session, now, NULL);
            }
            CHECK(c.state == before.state && c.session == before.session);
            CHECK(c.cmd_left == before.cmd_left && c.cmd_right == before.cmd_right);
            CHECK(c.want_left == before.want_left && c.want_right == before.want_right);
            CHECK(c.last_host_ms == before.last_host_ms);
            CHECK(c.dedup_n == before.dedup_n);
            CHECK(memcmp(c.params, before.params, sizeof c.params) == 0);
            i += len;
            break;
        }
        default:
            tick(&c, &f, &now);
            len = 0;
            break;
        }
        tick(&c, &f, &now);
        check_invariants(&c);
    }
    return 0;
}
