/*
 * pl_core — the AGV firmware: host protocol handling, OI polling, odometry, closed-loop
 * moves and turns, docking, battery, watchdog. The same code runs on the ATmega2560
 * (firmware/arduino) and in the simulator (firmware/sil).
 *
 * Rules: C99, no heap, no Arduino headers, all state in one pl_core passed explicitly,
 * time passed in as now_ms (milliseconds, wrapping uint32). Input: bytes from the radio
 * and from the OI, fed one at a time. Output: two byte rings (radio, OI) that the board
 * glue drains into its UARTs.
 *
 * Usage (board glue or simulator):
 *     pl_core_init(&core, &cfg, now);
 *     loop:  for each byte b from the radio UART: pl_core_radio_rx(&core, b, now);
 *            for each byte b from the OI UART:    pl_core_oi_rx(&core, b, now);
 *            pl_core_step(&core, now);            // at least every millisecond
 *            drain pl_core_radio_tx_pop / pl_core_oi_tx_pop into the UARTs
 *
 * What it sends to the host: INFO (answer to HELLO and to frames of another major),
 * ACK/NACK for every command, PARAM, TELEMETRY after every full sensor poll (default
 * every 200 ms; fast odometry/dock polls in between send no telemetry), EVENT for every
 * completion and every stop the firmware makes (ref_seq = seq of the command it ends).
 *
 * OI polling: a full 149 query (bumps, odometry, battery, cliffs, mode) every
 * POLL_PERIOD_MS; queries are always >= 15 ms apart (the OI refresh). Extra reads:
 *   Create 2 MOVE/TURN/UNDOCK  bumps + counts 43/44 every 20 ms (counts lose nothing)
 *   Create 1 MOVE/TURN/UNDOCK  19/20 only every 100 mm of predicted progress, once more
 *                              30 mm (+ coast) before the target, at the stop and after
 *                              the wheels stand; the 200 ms polls leave 19/20 out. Every
 *                              read truncates, so fewer reads lose less; the wheel-servo
 *                              model predicts in between, its scale learnt from the reads
 *   DOCKING                    bumps, odometry, four cliffs every DOCK_POLL_MS (30)
 *
 * Sessions: a HELLO opens a session: the firmware picks a fresh random session id (never
 * 0, never the previous one) from its entropy pool and the host's nonce, forgets the
 * retry memory and answers INFO with the id; a HELLO repeated with the same nonce gets the
 * same session again. Every later host frame must carry that id in its trailer: without a
 * session it is NACKed NO_SESSION, with another id OLD_SESSION (in that frame's session,
 * so its sender hears it), never executed. A new session stops any motion.
 * Commands: HELLO -> INFO; a frame of another major -> INFO. Others -> ACK or NACK
 * (error enum). A retry (same seq and msg_id as one of the last 4 executed commands of
 * this session, PING/GET_PARAM not counted) is ACKed again and not re-run. MOVE/TURN/DOCK need IDLE
 * (BUSY while moving, BAD_STATE when DOCKED or FAULT, OI_NOT_READY before the Create
 * answers, WHEEL_DROP with a wheel down); UNDOCK needs DOCKED; STOP ends any motion
 * (EVENT STOPPED, or DOCK_FAILED/STOPPED for a dock) and clears FAULT.
 * Link watchdog: in DRIVE/MOVE/TURN/DOCKING/UNDOCKING a gap of WATCHDOG_MS without a
 * valid command of the current session (unknown ids, bad payloads and other sessions do
 * not count) stops the wheels (EVENT WATCHDOG_STOP): hosts PING during long moves.
 * Signatures: with a key (pl_core_config.key), every host frame but STOP must be
 * SIGNED (link id PL_LINK_HOST, MAC under the key, timestamp newer than the last accepted)
 * or it is NACKed UNSIGNED / BAD_SIGNATURE / REPLAYED, never executed, feeds no watchdog;
 * a stop is always obeyed. Every frame the firmware sends is signed (PL_LINK_AGV). The
 * timestamps the firmware accepts and sends never pass a persisted high-water mark, so a
 * frame recorded before a reset is still refused after it.
 * A DRIVE holds only until its expiry (expiry_ms, 0 = WATCHDOG_MS): without a new DRIVE
 * by then the wheels stop (EVENT DRIVE_EXPIRED); PINGs do not renew it.
 */
#ifndef PL_CORE_H
#define PL_CORE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "pl_dock.h"
#include "pl_frame.h"
#include "pl_motion.h"
#include "pl_odom.h"
#include "pl_oi.h"
#include "pl_sha256.h"
#include "pl_sign.h"
#include "pl_wheel.h"
#include "protocol_gen.h"

#ifdef __cplusplus
extern "C" {
#endif

#define PL_FW_MAJOR 1
#define PL_FW_MINOR 0
#define PL_FW_PATCH 0

#define PL_CORE_RADIO_TX_CAP 320u /* ~6 telemetry frames */
#define PL_CORE_OI_TX_CAP 64u
#define PL_CORE_DEDUP 4u          /* recent executed commands remembered for retries */

/* Fast odometry poll period during MOVE/TURN/UNDOCK on Create 2 (encoder counts lose
 * nothing however often they are read). The OI refreshes every 15 ms. */
#define PL_CORE_MOVE_POLL_MS 20u
/* Quiet line time required after a bad reply before the next query (flush / resync). */
#define PL_CORE_FLUSH_QUIET_MS 20u
/* Consecutive bad replies after which the OI counts as failed. */
#define PL_CORE_OI_FAIL_COUNT 5u

typedef struct {
    uint8_t robot_id;    /* reported in INFO */
    uint8_t oi_model;    /* PL_OI_MODEL_CREATE1 / PL_OI_MODEL_CREATE2 */
    uint8_t reset_cause; /* detail of the BOOT event (MCUSR on the AVR) */
    uint32_t entropy;    /* seed of the session-id pool (board noise; the simulator's seed) */
    const uint8_t *key;  /* PL_KEY_LEN-byte signing key (pl_eeprom.h), NULL = unsigned link */
    uint8_t ts_mark[PL_TS_LEN]; /* timestamp high-water mark persisted before this boot */
} pl_core_config;

typedef struct {
    uint16_t head, tail; /* head = next write, tail = next read */
    uint16_t cap;
    uint16_t dropped;    /* bytes refused because the ring was full */
} pl_ring_idx;

typedef struct pl_core {
    /* configuration */
    uint8_t robot_id, oi_model;
    int32_t params[PL_PARAM_COUNT + 1]; /* by param id; [0] unused */

    uint32_t now_ms;
    uint8_t state;       /* PL_FW_STATE_* */

    /* host link */
    pl_rx rx;
    pl_frame frame;
    pl_frame out_frame;  /* the frame being signed and sent (static: keeps the stack small) */
    uint8_t tx_seq;
    uint16_t bad_frames;
    uint32_t last_host_ms;
    uint8_t dedup_seq[PL_CORE_DEDUP], dedup_id[PL_CORE_DEDUP];
    uint8_t dedup_n, dedup_next;
    uint8_t motion_seq;  /* seq of the command the current motion state belongs to */
    uint32_t drive_until_ms; /* DRIVE expiry */
    uint32_t drive_ms;       /* when the DRIVE in force arrived */

    /* session */
    uint16_t session;        /* current session id; 0 = none since boot */
    uint32_t hello_nonce;    /* host nonce of the HELLO that opened it */
    uint32_t entropy;        /* pool the session ids come from */

    /* signatures (pl_sign.h): with a key, host frames other than STOP must be
     * signed with a timestamp newer than the last accepted; every frame sent is signed */
    bool keyed;
    pl_hmac_key key;
    uint8_t ts[PL_TS_LEN];      /* link clock: the newest timestamp accepted or sent */
    uint8_t rx_ts[PL_TS_LEN];   /* the newest host timestamp accepted */
    uint8_t ts_mark[PL_TS_LEN]; /* persisted high-water mark: ts never passes it unsaved */
    bool ts_mark_dirty;         /* a new mark for the board to store */

    /* output rings */
    pl_ring_idx radio_idx, oi_idx;
    uint8_t radio_buf[PL_CORE_RADIO_TX_CAP];
    uint8_t oi_buf[PL_CORE_OI_TX_CAP];

    /* OI */
    pl_oi_parser parser;
    pl_oi_sensors sens;
    uint8_t query_kind;     /* what the outstanding query is (core-internal) */
    bool query_odometry;    /* it carries odometry packets (19/20 or 43/44) */
    bool final_read_done;   /* Create 1: the read shortly before the stop was taken */
    uint16_t oi_errors;
    uint8_t oi_consecutive_errors;
    bool oi_ready;          /* a full poll succeeded since the last failure */
    bool oi_fault_reported;
    bool have_sensors;
    uint8_t init_step;      /* OI start sequence progress */
    uint32_t init_ms;
    uint32_t next_full_ms, next_fast_ms;
    uint32_t last_query_ms; /* queries are >= 15 ms apart: the OI refresh period */
    uint32_t reply_timeout_ms;
    bool want_full_mode;    /* docking runs in Full mode, everything else in Safe */
    uint32_t mode_sent_ms;
    uint8_t reported_mode;  /* last OI mode seen, for MODE_CHANGE */

    /* wheels as commanded to the Create (what the robot runs at now) */
    int16_t cmd_left, cmd_right;
    int16_t want_left, want_right; /* desired, sent when the rate limit allows */
    uint32_t last_drive_ms;
    uint32_t model_ms;
    float wl, wr;        /* modelled real wheel speeds (pl_wheel.h) */
    /* Commanded-motion model since the last odometry query (Create 1 window fusion). */
    float model_d_mm, model_a_deg;
    float q_model_d_mm, q_model_a_deg; /* the interval of the outstanding query */

    /* odometry and motion */
    pl_odom odom;
    pl_motion motion;
    bool stop_read_pending;     /* read odometry right at a motion's stop (see pl_odom) */

    /* docking */
    pl_dock_track dock;
    uint32_t dock_start_ms, dock_timeout_ms;
    float dock_start_mm;
    uint16_t dock_speed, dock_max_mm;
    uint32_t dock_accel_start_ms;

    /* battery */
    bool battery_low_armed;

    /* counters for tests and telemetry */
    uint16_t events_sent;
} pl_core;

void pl_core_init(pl_core *c, const pl_core_config *cfg, uint32_t now_ms);
void pl_core_radio_rx(pl_core *c, uint8_t byte, uint32_t now_ms);
void pl_core_oi_rx(pl_core *c, uint8_t byte, uint32_t now_ms);
/* Mix board noise (e.g. a free-running timer read at each radio byte) into the pool the
 * session ids are drawn from. */
void pl_core_add_entropy(pl_core *c, uint32_t noise);
/* Run timers, polls, motion; call at least once per millisecond. */
void pl_core_step(pl_core *c, uint32_t now_ms);

/* Drain output: next byte (0..255) or -1 when empty. */
int pl_core_radio_tx_pop(pl_core *c);
int pl_core_oi_tx_pop(pl_core *c);
/* Bulk drain; returns the count copied. */
size_t pl_core_radio_tx(pl_core *c, uint8_t *buf, size_t cap);
size_t pl_core_oi_tx(pl_core *c, uint8_t *buf, size_t cap);

/* Introspection (tests, simulator diagnostics). */
uint8_t pl_core_state(const pl_core *c);
int32_t pl_core_param(const pl_core *c, uint8_t id);
/* A new timestamp high-water mark to persist (EEPROM, pl_eeprom_put_mark): true once per
 * block step, with the mark in out. Boards call it every loop; it is rare (once per boot
 * and then once per 2^28 timestamp steps). */
bool pl_core_take_ts_mark(pl_core *c, uint8_t out[PL_TS_LEN]);
/* Set a parameter as SET_PARAM would; returns 0 or a PL_ERROR_* code. */
uint8_t pl_core_set_param(pl_core *c, uint8_t id, int32_t value);

#ifdef __cplusplus
}
#endif
#endif
