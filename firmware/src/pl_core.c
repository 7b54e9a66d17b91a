/* pl_core — the AGV firmware state machine (see pl_core.h). */
#include "pl_core.h"

#include <math.h>
#include <string.h>

#define PL_RAD2DEG 57.2957795f
#define PL_DEG2RAD 0.0174532925f

/* What the outstanding OI query is. */
enum { Q_NONE = 0, Q_FULL, Q_FAST, Q_DOCK };

/* The OI refreshes its sensors every 15 ms: never query faster. */
#define PL_OI_REFRESH_MS 15u
/* Min time between two drive commands while ramping (a stop is never delayed). */
#define DRIVE_MIN_INTERVAL_MS 10u
/* OI start sequence: [128], then the mode, then polling, this far apart. */
#define INIT_STEP_MS 20u
/* A reply has this long beyond its transfer time (the simulator delivers in ticks). */
#define REPLY_MARGIN_MS 30u
/* After a complete reply, the line must stay quiet this long (a long reply shows). */
#define REPLY_SETTLE_MS 2u
/* The mode the firmware set is checked only this long after setting it. */
#define MODE_GRACE_MS 200u

static bool c1_sparse_odometry(const pl_core *c);
static float model_angle_rad(const pl_core *c, float a_deg);

static bool reached(uint32_t now, uint32_t t)
{
    return (int32_t)(now - t) >= 0;
}

/* ---------------------------------------------------------------- output rings */

static uint16_t ring_free(const pl_ring_idx *r)
{
    uint16_t used = r->head >= r->tail ? (uint16_t)(r->head - r->tail)
                                       : (uint16_t)(r->head + r->cap - r->tail);
    return (uint16_t)(r->cap - 1u - used);
}

static bool ring_put(pl_ring_idx *r, uint8_t *buf, const uint8_t *data, size_t n)
{
    size_t i;
    if (n > ring_free(r)) {
        r->dropped = (uint16_t)(r->dropped + n);
        return false;
    }
    for (i = 0; i < n; i++) {
        buf[r->head] = data[i];
        if (++r->head == r->cap) r->head = 0;
    }
    return true;
}

static int ring_pop(pl_ring_idx *r, const uint8_t *buf)
{
    uint8_t b;
    if (r->head == r->tail) return -1;
    b = buf[r->tail];
    if (++r->tail == r->cap) r->tail = 0;
    return b;
}

int pl_core_radio_tx_pop(pl_core *c)
{
    return ring_pop(&c->radio_idx, c->radio_buf);
}

int pl_core_oi_tx_pop(pl_core *c)
{
    return ring_pop(&c->oi_idx, c->oi_buf);
}

size_t pl_core_radio_tx(pl_core *c, uint8_t *buf, size_t cap)
{
    size_t n = 0;
    int b;
    while (n < cap && (b = pl_core_radio_tx_pop(c)) >= 0) buf[n++] = (uint8_t)b;
    return n;
}

size_t pl_core_oi_tx(pl_core *c, uint8_t *buf, size_t cap)
{
    size_t n = 0;
    int b;
    while (n < cap && (b = pl_core_oi_tx_pop(c)) >= 0) buf[n++] = (uint8_t)b;
    return n;
}

static bool oi_send(pl_core *c, const uint8_t *data, size_t n)
{
    return ring_put(&c->oi_idx, c->oi_buf, data, n);
}

/* ---------------------------------------------------------------- host frames */

/* The link clock moved to c->ts: step the high-water mark past it before it is used. */
static void ts_advanced(pl_core *c)
{
    if (pl_ts_cmp(c->ts, c->ts_mark) < 0) return;
    memcpy(c->ts_mark, c->ts, PL_TS_LEN);
    pl_ts_add_block(c->ts_mark);
    c->ts_mark_dirty = true;
}

bool pl_core_take_ts_mark(pl_core *c, uint8_t out[PL_TS_LEN])
{
    if (!c->ts_mark_dirty) return false;
    memcpy(out, c->ts_mark, PL_TS_LEN);
    c->ts_mark_dirty = false;
    return true;
}

/* Sign frame f in place (link PL_LINK_AGV, the next timestamp). */
static void sign_out(pl_core *c, pl_frame *f)
{
    pl_ts_inc(c->ts);
    ts_advanced(c);
    f->trailer.flags = PL_FLAG_SIGNED;
    f->trailer.link_id = PL_LINK_AGV;
    memcpy(f->trailer.timestamp, c->ts, PL_TS_LEN);
    pl_sign_mac(&c->key, f, f->trailer.mac);
}

static void send_frame_in(pl_core *c, uint16_t session, uint8_t msg_id,
                          const uint8_t *payload, uint8_t len)
{
    uint8_t out[PL_MAX_ENCODED];
    pl_frame *f = &c->out_frame;
    size_t n;
    memset(&f->trailer, 0, sizeof f->trailer);
    f->trailer.session = session;
    if (c->keyed) {
        f->major = PL_PROTO_MAJOR;
        f->minor = PL_PROTO_MINOR;
        f->msg_id = msg_id;
        f->seq = c->tx_seq;
        f->len = len;
        memcpy(f->payload, payload, len);
        sign_out(c, f);
    }
    n = pl_frame_encode(msg_id, c->tx_seq, payload, len, &f->trailer, out, sizeof out);
    if (n == 0u) return;
    if (ring_put(&c->radio_idx, c->radio_buf, out, n)) c->tx_seq++;
}

static void send_frame(pl_core *c, uint8_t msg_id, const uint8_t *payload, uint8_t len)
{
    send_frame_in(c, c->session, msg_id, payload, len);
}

static void send_event(pl_core *c, uint8_t code, uint8_t ref_seq, int32_t detail)
{
    pl_event_t e;
    uint8_t p[PL_EVENT_MAX_LEN];
    e.code = code;
    e.ref_seq = ref_seq;
    e.detail = detail;
    send_frame(c, PL_MSG_EVENT, p, pl_pack_event(&e, p));
    c->events_sent++;
}

static void send_ack(pl_core *c, const pl_frame *f)
{
    pl_ack_t a;
    uint8_t p[PL_ACK_MAX_LEN];
    a.ack_seq = f->seq;
    a.ack_id = f->msg_id;
    send_frame(c, PL_MSG_ACK, p, pl_pack_ack(&a, p));
}

/* A NACK in session `session` (the refused frame's own, for a session refusal). */
static void send_nack_in(pl_core *c, uint16_t session, const pl_frame *f, uint8_t error)
{
    pl_nack_t a;
    uint8_t p[PL_NACK_MAX_LEN];
    a.ack_seq = f->seq;
    a.ack_id = f->msg_id;
    a.error = error;
    send_frame_in(c, session, PL_MSG_NACK, p, pl_pack_nack(&a, p));
}

static void send_nack(pl_core *c, const pl_frame *f, uint8_t error)
{
    send_nack_in(c, c->session, f, error);
}

static void send_info(pl_core *c)
{
    pl_info_t i;
    uint8_t p[PL_INFO_MAX_LEN];
    i.proto_major = PL_PROTO_MAJOR;
    i.proto_minor = PL_PROTO_MINOR;
    i.fw_major = PL_FW_MAJOR;
    i.fw_minor = PL_FW_MINOR;
    i.fw_patch = PL_FW_PATCH;
    i.robot_id = c->robot_id;
    i.oi_model = c->oi_model;
    i.capabilities = (uint16_t)((1u << PL_CAPABILITY_CLOSED_LOOP_MOVE) |
                                (1u << PL_CAPABILITY_LINE_DOCKING) |
                                (1u << PL_CAPABILITY_POSE_INTEGRATION) |
                                (1u << PL_CAPABILITY_BATTERY));
    if (c->oi_model == PL_OI_MODEL_CREATE2)
        i.capabilities |= (uint16_t)(1u << PL_CAPABILITY_ENCODER_COUNTS);
    i.session_id = c->session;
    i.keyed = c->keyed ? 1u : 0u;
    send_frame(c, PL_MSG_INFO, p, pl_pack_info(&i, p));
}

static void send_param(pl_core *c, uint8_t id)
{
    pl_param_t m;
    uint8_t p[PL_PARAM_MAX_LEN];
    m.param = id;
    m.value = c->params[id];
    send_frame(c, PL_MSG_PARAM, p, pl_pack_param(&m, p));
}

static int16_t clamp_i16(float v)
{
    if (v > 32767.0f) return 32767;
    if (v < -32768.0f) return -32768;
    return (int16_t)lroundf(v);
}

static void send_telemetry(pl_core *c)
{
    pl_telemetry_t t;
    uint8_t p[PL_TELEMETRY_MAX_LEN];
    const pl_oi_sensors *s = &c->sens;
    t.t_ms = c->now_ms;
    t.distance_mm = pl_accum_round(&c->odom.distance_mm);
    t.angle_mrad = pl_accum_round(&c->odom.angle_mrad);
    if (c1_sparse_odometry(c)) { /* add the prediction since the last 19/20 read */
        float g = pl_odom_ground_factor(&c->odom, c->wl, c->wr); /* wheel -> ground mm */
        t.distance_mm += (int32_t)lroundf(c->model_d_mm * g);
        t.angle_mrad += (int32_t)lroundf(model_angle_rad(c, c->model_a_deg) * 1000.0f * g);
    }
    t.x_mm = clamp_i16(c->odom.x_mm);
    t.y_mm = clamp_i16(c->odom.y_mm);
    t.heading_mrad = clamp_i16(c->odom.heading_rad * 1000.0f);
    if (t.heading_mrad >= 3142) t.heading_mrad = -3142; /* keep [-pi, pi) after rounding */
    t.battery_mv = s->voltage_mv;
    t.current_ma = s->current_ma;
    t.charge_mah = s->charge_mah;
    t.capacity_mah = s->capacity_mah;
    t.temperature_c = s->temperature_c;
    t.charging_state = s->charging_state;
    t.bumps_drops = s->bumps_drops;
    t.cliff_left = s->cliff[0];
    t.cliff_front_left = s->cliff[1];
    t.cliff_front_right = s->cliff[2];
    t.cliff_right = s->cliff[3];
    t.oi_mode = s->oi_mode;
    t.fw_state = c->state;
    t.bad_frames = c->bad_frames;
    t.oi_errors = c->oi_errors;
    send_frame(c, PL_MSG_TELEMETRY, p, pl_pack_telemetry(&t, p));
}

/* ---------------------------------------------------------------- parameters */

int32_t pl_core_param(const pl_core *c, uint8_t id)
{
    pl_param_info info;
    if (!pl_param_info_get(id, &info) || id > PL_PARAM_COUNT) return 0;
    return c->params[id];
}

static float wheelbase_mm(const pl_core *c)
{
    return (float)c->params[PL_PARAM_WHEELBASE_UM] * 0.001f;
}

static void set_ground(pl_core *c)
{
    pl_odom_set_ground(&c->odom, c->params[PL_PARAM_ODOM_SCALE_PPM],
                       c->params[PL_PARAM_ODOM_REVERSE_PPM], c->params[PL_PARAM_ODOM_SLIP_PPM]);
}

uint8_t pl_core_set_param(pl_core *c, uint8_t id, int32_t value)
{
    pl_param_info info;
    if (id > PL_PARAM_COUNT || !pl_param_info_get(id, &info)) return PL_ERROR_BAD_PARAM;
    if (value < info.min || value > info.max) return PL_ERROR_OUT_OF_RANGE;
    c->params[id] = value;
    if (id == PL_PARAM_WHEELBASE_UM) c->odom.wheelbase_mm = wheelbase_mm(c);
    set_ground(c);
    return 0;
}

/* ---------------------------------------------------------------- wheels */

/* Integrate the commanded wheel speeds up to now (Create 1 window fusion model). */
static void advance_model(pl_core *c, uint32_t now_ms)
{
    int32_t dt_ms = (int32_t)(now_ms - c->model_ms);
    float tl, tr, wb;
    if (dt_ms <= 0) return;
    c->model_ms = now_ms;
    tl = pl_wheel_effective_cmd((float)c->cmd_left, c->oi_model);
    tr = pl_wheel_effective_cmd((float)c->cmd_right, c->oi_model);
    if (tl == 0 && tr == 0 && c->wl == 0 && c->wr == 0) return;
    /* The angle the model predicts is the one the robot reports: the Create 1 computes it
     * with its own wheelbase constant. */
    wb = c->oi_model == PL_OI_MODEL_CREATE1 ? PL_ODOM_CREATE1_OI_WHEELBASE_MM
                                             : c->odom.wheelbase_mm;
    if (dt_ms > 1000) dt_ms = 1000; /* a stalled caller: keep the loop bounded */
    while (dt_ms-- > 0) { /* 1 ms steps of the wheel servo model */
        c->wl = pl_wheel_step(c->wl, tl, 0.001f);
        c->wr = pl_wheel_step(c->wr, tr, 0.001f);
        c->model_d_mm += 0.5f * (c->wl + c->wr) * 0.001f;
        c->model_a_deg += (c->wr - c->wl) / wb * 0.001f * PL_RAD2DEG;
        pl_odom_ground_step(&c->odom, c->wl, c->wr, 0.001f);
    }
}

static int16_t speed_cap(const pl_core *c)
{
    return (int16_t)c->params[PL_PARAM_SPEED_CAP_MM_S];
}

static void drive_now(pl_core *c)
{
    uint8_t cmd[5];
    advance_model(c, c->now_ms);
    pl_oi_cmd_drive_direct(cmd, c->want_right, c->want_left, PL_OI_MAX_SPEED);
    if (!oi_send(c, cmd, sizeof cmd)) return; /* retried next step */
    c->cmd_left = c->want_left;
    c->cmd_right = c->want_right;
    c->last_drive_ms = c->now_ms;
}

/* Ask for wheel speeds; sent at once when stopping or when the rate limit allows,
 * otherwise on a later step. */
static void set_wheels(pl_core *c, int32_t left, int32_t right)
{
    c->want_left = pl_oi_clamp_speed(left, speed_cap(c));
    c->want_right = pl_oi_clamp_speed(right, speed_cap(c));
    if (c->want_left == c->cmd_left && c->want_right == c->cmd_right) return;
    if ((c->want_left == 0 && c->want_right == 0) ||
        reached(c->now_ms, c->last_drive_ms + DRIVE_MIN_INTERVAL_MS))
        drive_now(c);
}

static void stop_wheels(pl_core *c)
{
    c->want_left = 0;
    c->want_right = 0;
    drive_now(c); /* always sent, even if already stopped */
}

static void send_mode(pl_core *c)
{
    uint8_t cmd[2];
    pl_oi_cmd_start(cmd);
    pl_oi_cmd_mode(cmd + 1, c->want_full_mode);
    if (oi_send(c, cmd, 2)) c->mode_sent_ms = c->now_ms;
}

/* ---------------------------------------------------------------- states */

static bool is_moving_state(uint8_t s)
{
    return s == PL_FW_STATE_DRIVE || s == PL_FW_STATE_MOVE || s == PL_FW_STATE_TURN ||
           s == PL_FW_STATE_DOCKING || s == PL_FW_STATE_UNDOCKING;
}

static bool is_motion_state(uint8_t s)
{
    return s == PL_FW_STATE_MOVE || s == PL_FW_STATE_TURN || s == PL_FW_STATE_UNDOCKING;
}

static void leave_full_mode(pl_core *c)
{
    if (c->want_full_mode) {
        c->want_full_mode = false;
        send_mode(c);
    }
}

/* Stop the wheels, report `code` for the current motion and go to `next`. */
static void end_motion(pl_core *c, uint8_t code, int32_t detail, uint8_t next)
{
    stop_wheels(c);
    send_event(c, code, c->motion_seq, detail);
    if (c->state == PL_FW_STATE_UNDOCKING || c->state == PL_FW_STATE_DOCKING)
        if (next != PL_FW_STATE_DOCKED) leave_full_mode(c);
    c->state = next;
    c->motion.phase = PL_MOTION_IDLE;
}

static float motion_progress_delta(const pl_core *c)
{
    /* Progress in the motion's frame: centre mm for moves, wheel-arc mm for turns. */
    float d = c->motion.kind == PL_MOTION_TURN
                  ? c->odom.last_a_rad * 0.5f * c->odom.wheelbase_mm
                  : c->odom.last_d_mm;
    return (float)c->motion.dir * d;
}

/* A modelled angle (in the robot's reported degrees) as a true heading change. */
static float model_angle_rad(const pl_core *c, float a_deg)
{
    float k = c->oi_model == PL_OI_MODEL_CREATE1
                  ? PL_ODOM_CREATE1_OI_WHEELBASE_MM / c->odom.wheelbase_mm
                  : 1.0f;
    return a_deg * PL_DEG2RAD * k;
}

static float model_progress(const pl_core *c, float d_mm, float a_deg)
{
    float d = c->motion.kind == PL_MOTION_TURN
                  ? model_angle_rad(c, a_deg) * 0.5f * c->odom.wheelbase_mm
                  : d_mm;
    return (float)c->motion.dir * d;
}

static void finish_motion(pl_core *c)
{
    float r = pl_motion_result(&c->motion);
    int32_t detail;
    uint8_t code;
    if (c->state == PL_FW_STATE_TURN) {
        code = PL_EVENT_TURN_DONE;
        detail = (int32_t)lroundf(r / (0.5f * c->odom.wheelbase_mm) * 1000.0f);
    } else if (c->state == PL_FW_STATE_UNDOCKING) {
        code = PL_EVENT_UNDOCKED;
        detail = (int32_t)lroundf(-r);
    } else {
        code = PL_EVENT_MOVE_DONE;
        detail = (int32_t)lroundf(r);
    }
    end_motion(c, code, detail, PL_FW_STATE_IDLE);
}

static void wheel_drop(pl_core *c, uint8_t bits)
{
    uint8_t ref = is_moving_state(c->state) ? c->motion_seq : 0;
    stop_wheels(c);
    if (c->state == PL_FW_STATE_DOCKING)
        send_event(c, PL_EVENT_DOCK_FAILED, c->motion_seq, PL_DOCK_FAIL_WHEEL_DROP);
    send_event(c, PL_EVENT_WHEEL_DROP, ref, bits);
    c->motion.phase = PL_MOTION_IDLE;
    c->state = PL_FW_STATE_FAULT;
}

/* ---------------------------------------------------------------- OI polling */

/* Modelled wheel speed along the current motion (mm/s). */
static float motion_speed(const pl_core *c)
{
    return c->motion.kind == PL_MOTION_TURN ? 0.5f * fabsf(c->wr - c->wl)
                                            : 0.5f * fabsf(c->wr + c->wl);
}

/* Create 1 during a MOVE/TURN/UNDOCK: every read of 19/20 throws away a fraction, so the
 * deltas are read only every PL_C1_READ_MM of predicted progress, once more when the
 * target is PL_C1_FINAL_READ_MM (plus the coast) away, at the stop and after it; the
 * 200 ms telemetry polls leave 19/20 out. Between reads the wheel model predicts. */
#define PL_C1_READ_MM 100.0f
#define PL_C1_FINAL_READ_MM 30.0f

static bool c1_sparse_odometry(const pl_core *c)
{
    return c->oi_model == PL_OI_MODEL_CREATE1 && is_motion_state(c->state);
}

static bool query_has_odometry(const pl_core *c, uint8_t kind)
{
    return !(kind == Q_FULL && c1_sparse_odometry(c));
}

static uint8_t build_query(const pl_core *c, uint8_t kind, uint8_t *ids)
{
    uint8_t n = 0;
    bool c2 = c->oi_model == PL_OI_MODEL_CREATE2;
    ids[n++] = PL_OI_PKT_BUMPS;
    if (c2) {
        ids[n++] = PL_OI_PKT_ENC_LEFT;
        ids[n++] = PL_OI_PKT_ENC_RIGHT;
    } else if (query_has_odometry(c, kind)) {
        ids[n++] = PL_OI_PKT_DISTANCE;
        ids[n++] = PL_OI_PKT_ANGLE;
    }
    if (kind == Q_FULL) {
        ids[n++] = PL_OI_PKT_CHARGING_STATE;
        ids[n++] = PL_OI_PKT_VOLTAGE;
        ids[n++] = PL_OI_PKT_CURRENT;
        ids[n++] = PL_OI_PKT_TEMPERATURE;
        ids[n++] = PL_OI_PKT_CHARGE;
        ids[n++] = PL_OI_PKT_CAPACITY;
    }
    if (kind == Q_FULL || kind == Q_DOCK) {
        ids[n++] = PL_OI_PKT_CLIFF_LEFT;
        ids[n++] = PL_OI_PKT_CLIFF_FRONT_LEFT;
        ids[n++] = PL_OI_PKT_CLIFF_FRONT_RIGHT;
        ids[n++] = PL_OI_PKT_CLIFF_RIGHT;
    }
    if (kind == Q_FULL) ids[n++] = PL_OI_PKT_MODE;
    return n;
}

static bool send_query(pl_core *c, uint8_t kind)
{
    uint8_t ids[PL_OI_MAX_QUERY];
    uint8_t cmd[PL_OI_MAX_QUERY + 2];
    uint8_t n = build_query(c, kind, ids);
    size_t len = pl_oi_cmd_query(cmd, ids, n);
    uint32_t baud = c->oi_model == PL_OI_MODEL_CREATE2 ? 115200u : 57600u;
    uint32_t bytes = 0, i, timeout;
    for (i = 0; i < n; i++) bytes += pl_oi_packet_size(ids[i]);
    timeout = (bytes + len) * 10000u / baud + 1u + REPLY_MARGIN_MS;
    if (len == 0u || !oi_send(c, cmd, len)) return false;
    pl_oi_parser_begin(&c->parser, ids, n, c->now_ms, timeout);
    c->query_kind = kind;
    c->query_odometry = query_has_odometry(c, kind);
    c->last_query_ms = c->now_ms;
    if (!c->query_odometry) return true;
    /* Odometry bookkeeping: the reply describes the robot as of now. */
    advance_model(c, c->now_ms);
    c->q_model_d_mm = c->model_d_mm;
    c->q_model_a_deg = c->model_a_deg;
    c->model_d_mm = 0;
    c->model_a_deg = 0;
    pl_odom_ground_query(&c->odom);
    if (is_motion_state(c->state)) pl_motion_query_sent(&c->motion, c->now_ms, motion_speed(c));
    return true;
}

static void oi_failed(pl_core *c)
{
    c->oi_ready = false;
    c->oi_consecutive_errors = 0;
    pl_odom_reset_reference(&c->odom);
    if (is_moving_state(c->state)) {
        if (c->state == PL_FW_STATE_DOCKING) leave_full_mode(c);
        end_motion(c, PL_EVENT_OI_FAULT, c->oi_errors, PL_FW_STATE_FAULT);
        c->oi_fault_reported = true;
    } else if (!c->oi_fault_reported) {
        send_event(c, PL_EVENT_OI_FAULT, 0, c->oi_errors);
        c->oi_fault_reported = true;
    }
    if (c->state != PL_FW_STATE_FAULT) c->state = PL_FW_STATE_INIT;
    c->init_step = 0; /* send the start sequence again */
    c->init_ms = c->now_ms;
}

static void reply_failed(pl_core *c, uint8_t kind, uint8_t got)
{
    c->oi_errors++;
    if (!c->query_odometry) {
        /* no odometry in this query: nothing lost */
    } else if (c->oi_model == PL_OI_MODEL_CREATE1) {
        if (got == 0u) {
            /* Nothing came back: most likely the robot never saw the query, so its
             * counters still hold this interval; the next read will carry it. */
            c->model_d_mm += c->q_model_d_mm;
            c->model_a_deg += c->q_model_a_deg;
            if (is_motion_state(c->state)) pl_motion_query_lost(&c->motion);
        } else {
            /* A garbled reply: the robot has cleared its counters, the interval's
             * deltas are gone. Credit the commanded motion instead of losing it. */
            pl_odom_credit(&c->odom, c->q_model_d_mm, model_angle_rad(c, c->q_model_a_deg));
            if (is_motion_state(c->state))
                pl_motion_measure(&c->motion,
                                  model_progress(c, c->q_model_d_mm, c->q_model_a_deg));
        }
    } else if (is_motion_state(c->state)) {
        pl_motion_query_lost(&c->motion); /* counts are cumulative: next read catches up */
    }
    if (++c->oi_consecutive_errors >= PL_CORE_OI_FAIL_COUNT) oi_failed(c);
    if (kind == Q_FULL) send_telemetry(c);
}

static void battery_check(pl_core *c)
{
    int32_t soc, thr = c->params[PL_PARAM_BATTERY_LOW_PCT];
    if (c->sens.capacity_mah == 0u) return;
    soc = (int32_t)((uint32_t)c->sens.charge_mah * 100u / c->sens.capacity_mah);
    if (soc < thr) {
        if (c->battery_low_armed) send_event(c, PL_EVENT_BATTERY_LOW, 0, soc);
        c->battery_low_armed = false;
    } else {
        c->battery_low_armed = true; /* re-armed on the way back up: once per crossing */
    }
}

static void mode_check(pl_core *c)
{
    uint8_t want = c->want_full_mode ? PL_OI_MODE_FULL : PL_OI_MODE_SAFE;
    uint8_t mode = c->sens.oi_mode;
    if (mode == want) {
        c->reported_mode = mode;
        return;
    }
    if (!reached(c->now_ms, c->mode_sent_ms + MODE_GRACE_MS)) return;
    if (mode != c->reported_mode) {
        /* The Create left the mode on its own (Safe drops to Passive on a cliff, a wheel
         * drop or charger power). It has stopped its wheels; say so and end the motion. */
        if (is_moving_state(c->state)) {
            end_motion(c, PL_EVENT_MODE_CHANGE, mode, PL_FW_STATE_IDLE);
        } else {
            send_event(c, PL_EVENT_MODE_CHANGE, 0, mode);
        }
        c->reported_mode = mode;
    }
    send_mode(c); /* and take it back */
}

static void dock_read(pl_core *c)
{
    float driven = pl_accum_value(&c->odom.distance_mm) - c->dock_start_mm;
    int16_t l, r, v;
    int32_t ramp;
    if (c->sens.bumps_drops & PL_OI_BUMPS) {
        stop_wheels(c);
        send_event(c, PL_EVENT_DOCKED, c->motion_seq, (int32_t)lroundf(driven));
        c->state = PL_FW_STATE_DOCKED;
        return;
    }
    if (driven >= (float)c->dock_max_mm) {
        end_motion(c, PL_EVENT_DOCK_FAILED, PL_DOCK_FAIL_MAX_DISTANCE, PL_FW_STATE_IDLE);
        return;
    }
    /* Ramp up to the dock speed within the acceleration limit. */
    ramp = (int32_t)(c->now_ms - c->dock_accel_start_ms) * c->params[PL_PARAM_ACCEL_MM_S2] / 1000;
    v = (int16_t)(ramp < (int32_t)c->dock_speed ? (ramp < 20 ? 20 : ramp) : (int32_t)c->dock_speed);
    if (!pl_dock_steer(&c->dock, c->sens.cliff, (uint16_t)c->params[PL_PARAM_CLIFF_THRESHOLD],
                       c->now_ms, v, &l, &r)) {
        end_motion(c, PL_EVENT_DOCK_FAILED, PL_DOCK_FAIL_LOST_LINE, PL_FW_STATE_IDLE);
        return;
    }
    set_wheels(c, l, r);
}

static void reply_ok(pl_core *c, uint8_t kind)
{
    const pl_oi_sensors *s = &c->sens;
    bool odom_ok = true;
    c->oi_consecutive_errors = 0;
    c->have_sensors = true;

    if (c->oi_model == PL_OI_MODEL_CREATE2) {
        bool back_l = c->cmd_left == 0 && c->wl < -0.5f;
        bool back_r = c->cmd_right == 0 && c->wr < -0.5f;
        odom_ok = pl_odom_update_create2(&c->odom, s->enc_left, s->enc_right, back_l, back_r);
        if (!odom_ok) {
            /* A count jump no wheel can make: re-anchor, lose this interval. */
            c->oi_errors++;
            pl_odom_reset_reference(&c->odom);
            pl_odom_update_create2(&c->odom, s->enc_left, s->enc_right, false, false);
            if (is_motion_state(c->state)) pl_motion_query_lost(&c->motion);
        }
    } else if (c->query_odometry) {
        pl_odom_update_create1(&c->odom, s->distance_mm, s->angle_deg, c->q_model_d_mm,
                               c->q_model_a_deg);
    } else {
        odom_ok = false; /* telemetry poll without 19/20 */
    }
    if (odom_ok && is_motion_state(c->state))
        pl_motion_measure(&c->motion, motion_progress_delta(c));

    if (kind == Q_FULL) {
        if (!c->oi_ready) {
            c->oi_ready = true;
            c->oi_fault_reported = false;
            c->reported_mode = s->oi_mode;
            if (c->state == PL_FW_STATE_INIT) c->state = PL_FW_STATE_IDLE;
        }
    }

    /* Safety first: a dropped wheel stops everything. */
    if ((s->bumps_drops & PL_OI_DROPS) && c->state != PL_FW_STATE_FAULT) {
        wheel_drop(c, s->bumps_drops);
    } else if ((s->bumps_drops & PL_OI_BUMPS) &&
               (c->state == PL_FW_STATE_MOVE || c->state == PL_FW_STATE_TURN ||
                c->state == PL_FW_STATE_DRIVE)) {
        /* Unexpected contact. Backing away from it is fine; anything else stops. */
        bool backing = (c->cmd_left < 0 && c->cmd_right < 0) ||
                       (c->state == PL_FW_STATE_MOVE && c->motion.dir < 0);
        if (!backing) end_motion(c, PL_EVENT_BUMP, s->bumps_drops, PL_FW_STATE_IDLE);
    }

    if (c->state == PL_FW_STATE_DOCKING) dock_read(c);

    if (kind == Q_FULL) {
        if (c->oi_ready) mode_check(c);
        battery_check(c);
        send_telemetry(c);
    }
}

static void poll_oi(pl_core *c)
{
    pl_oi_status st = pl_oi_parser_poll(&c->parser, c->now_ms, REPLY_SETTLE_MS);
    uint8_t kind = c->query_kind;
    if (st == PL_OI_COMPLETE) {
        st = pl_oi_parser_take(&c->parser, &c->sens);
        c->query_kind = Q_NONE;
        if (st == PL_OI_COMPLETE) reply_ok(c, kind);
        else reply_failed(c, kind, c->parser.got);
    } else if (st == PL_OI_ERR_TIMEOUT || st == PL_OI_ERR_LONG) {
        c->query_kind = Q_NONE;
        reply_failed(c, kind, c->parser.got);
    }
}

static bool fast_poll_wanted(const pl_core *c, uint32_t *period)
{
    if (c->state == PL_FW_STATE_DOCKING) {
        *period = (uint32_t)c->params[PL_PARAM_DOCK_POLL_MS];
        return true;
    }
    if (is_motion_state(c->state)) {
        if (c->stop_read_pending || pl_motion_wants_read(&c->motion, c->now_ms)) {
            *period = 0;
            return true;
        }
        /* Create 2 counts lose nothing however often they are read: read fast. */
        if (c->oi_model == PL_OI_MODEL_CREATE2 && c->motion.phase == PL_MOTION_RUN) {
            *period = PL_CORE_MOVE_POLL_MS;
            return true;
        }
        /* Create 1 loses a fraction on every read: read sparsely (see PL_C1_READ_MM). */
        if (c->oi_model == PL_OI_MODEL_CREATE1 && c->motion.phase == PL_MOTION_RUN) {
            float rem = pl_motion_remaining(&c->motion) -
                        pl_wheel_coast_mm(motion_speed(c)) - PL_C1_FINAL_READ_MM;
            *period = 0;
            if (pl_motion_since_read(&c->motion) >= PL_C1_READ_MM) return true;
            if (!c->final_read_done && rem <= 0 && !c->motion.query_pending) {
                return true;
            }
        }
    }
    return false;
}

static void schedule_queries(pl_core *c)
{
    uint32_t period = 0;
    uint32_t quiet = c->oi_consecutive_errors ? PL_CORE_FLUSH_QUIET_MS : 0u;
    if (c->init_step < 3u || c->parser.active) return;
    if (!reached(c->now_ms, c->last_query_ms + PL_OI_REFRESH_MS)) return;
    if (!pl_oi_parser_line_quiet(&c->parser, c->now_ms, quiet)) return;
    if (reached(c->now_ms, c->next_full_ms)) {
        if (send_query(c, Q_FULL)) {
            /* The full poll carries odometry too: the next fast poll counts from it. */
            if (fast_poll_wanted(c, &period)) c->next_fast_ms = c->now_ms + (period < 15u ? 15u : period);
            c->next_full_ms += (uint32_t)c->params[PL_PARAM_POLL_PERIOD_MS];
            if (reached(c->now_ms, c->next_full_ms))
                c->next_full_ms = c->now_ms + (uint32_t)c->params[PL_PARAM_POLL_PERIOD_MS];
        }
        return;
    }
    if (fast_poll_wanted(c, &period) && reached(c->now_ms, c->next_fast_ms)) {
        if (send_query(c, c->state == PL_FW_STATE_DOCKING ? Q_DOCK : Q_FAST)) {
            c->next_fast_ms = c->now_ms + (period < 15u ? 15u : period);
            if (c1_sparse_odometry(c) && c->motion.phase == PL_MOTION_RUN &&
                pl_motion_remaining(&c->motion) - pl_wheel_coast_mm(motion_speed(c)) <=
                    PL_C1_FINAL_READ_MM)
                c->final_read_done = true;
            c->stop_read_pending = false;
        }
    }
}

static void init_sequence(pl_core *c)
{
    uint8_t b;
    if (c->init_step >= 3u) return;
    if (c->init_step == 0u) {
        pl_oi_cmd_start(&b);
        if (oi_send(c, &b, 1)) {
            c->init_step = 1;
            c->init_ms = c->now_ms;
        }
    } else if (c->init_step == 1u && reached(c->now_ms, c->init_ms + INIT_STEP_MS)) {
        pl_oi_cmd_mode(&b, c->want_full_mode);
        if (oi_send(c, &b, 1)) {
            c->init_step = 2;
            c->init_ms = c->now_ms;
            c->mode_sent_ms = c->now_ms;
        }
    } else if (c->init_step == 2u && reached(c->now_ms, c->init_ms + INIT_STEP_MS)) {
        c->init_step = 3;
        c->next_full_ms = c->now_ms;
    }
}

/* ---------------------------------------------------------------- commands */

static bool dedup_hit(const pl_core *c, const pl_frame *f)
{
    uint8_t i;
    for (i = 0; i < c->dedup_n; i++)
        if (c->dedup_seq[i] == f->seq && c->dedup_id[i] == f->msg_id) return true;
    return false;
}

static void dedup_remember(pl_core *c, const pl_frame *f)
{
    c->dedup_seq[c->dedup_next] = f->seq;
    c->dedup_id[c->dedup_next] = f->msg_id;
    c->dedup_next = (uint8_t)((c->dedup_next + 1u) % PL_CORE_DEDUP);
    if (c->dedup_n < PL_CORE_DEDUP) c->dedup_n++;
}

/* Common checks before a motion command; 0 if it may start. UNDOCK (from_docked) is also
 * taken from IDLE while the bumper is pressed: the robot stands against an end stop, the
 * same evidence DOCK ends on, without having docked since boot (booted on a charger, or
 * the host resumed after a power cut). */
static uint8_t motion_refusal(const pl_core *c, bool from_docked)
{
    if (c->sens.bumps_drops & PL_OI_DROPS) return PL_ERROR_WHEEL_DROP;
    if (c->state == PL_FW_STATE_FAULT) return PL_ERROR_BAD_STATE;
    if (c->state == PL_FW_STATE_INIT || !c->oi_ready) return PL_ERROR_OI_NOT_READY;
    if (c->state == PL_FW_STATE_DOCKED) return from_docked ? 0 : PL_ERROR_BAD_STATE;
    if (from_docked)
        return c->state == PL_FW_STATE_IDLE && (c->sens.bumps_drops & PL_OI_BUMPS) ? 0 : PL_ERROR_BAD_STATE;
    if (c->state != PL_FW_STATE_IDLE) return PL_ERROR_BUSY;
    return 0;
}

static uint16_t accel_or_default(const pl_core *c, uint16_t a)
{
    if (a == 0u) return (uint16_t)c->params[PL_PARAM_ACCEL_MM_S2];
    if (a < PL_PARAM_ACCEL_MM_S2_MIN) return PL_PARAM_ACCEL_MM_S2_MIN;
    if (a > PL_PARAM_ACCEL_MM_S2_MAX) return PL_PARAM_ACCEL_MM_S2_MAX;
    return a;
}

static float capped_speed(const pl_core *c, uint16_t v)
{
    int32_t cap = c->params[PL_PARAM_SPEED_CAP_MM_S];
    return (float)((int32_t)v < cap ? (int32_t)v : cap);
}

/* DRIVE: wheel speeds until they expire; zero speeds stop and end the drive. */
static uint8_t exec_drive(pl_core *c, const pl_frame *f)
{
    pl_drive_t m;
    uint8_t err;
    if (pl_unpack_drive(f->payload, f->len, &m) != PL_OK) return PL_ERROR_BAD_PAYLOAD;
    if (c->state != PL_FW_STATE_DRIVE && (err = motion_refusal(c, false)) != 0) return err;
    if (c->state != PL_FW_STATE_DRIVE && c->state != PL_FW_STATE_IDLE) return PL_ERROR_BUSY;
    if (m.left_mm_s == 0 && m.right_mm_s == 0) {
        set_wheels(c, 0, 0);
        c->state = PL_FW_STATE_IDLE;
    } else {
        set_wheels(c, m.left_mm_s, m.right_mm_s);
        c->state = PL_FW_STATE_DRIVE;
        c->drive_ms = c->now_ms;
        c->drive_until_ms = c->now_ms + (m.expiry_ms ? (uint32_t)m.expiry_ms
                                                       : (uint32_t)c->params[PL_PARAM_WATCHDOG_MS]);
    }
    c->motion_seq = f->seq;
    return 0;
}

/* STOP: end any motion (a dock as failed); a fault clears once stopped. */
static uint8_t exec_stop(pl_core *c)
{
    uint8_t s = c->state;
    if (s == PL_FW_STATE_DOCKING) {
        end_motion(c, PL_EVENT_DOCK_FAILED, PL_DOCK_FAIL_STOPPED, PL_FW_STATE_IDLE);
    } else if (is_moving_state(s)) {
        end_motion(c, PL_EVENT_STOPPED, s, PL_FW_STATE_IDLE);
    } else {
        stop_wheels(c);
        if (s == PL_FW_STATE_FAULT) {
            leave_full_mode(c); /* a fault during docking left Full mode on */
            c->state = c->oi_ready ? PL_FW_STATE_IDLE : PL_FW_STATE_INIT;
        }
    }
    return 0;
}

/* MOVE and TURN: a closed-loop profile over a distance or an angle. */
static uint8_t exec_move_turn(pl_core *c, const pl_frame *f)
{
    pl_move_t m; /* TURN has the same layout: i32, u16, u16 */
    uint8_t err;
    float progress, vmax;
    if (f->msg_id == PL_MSG_MOVE) {
        if (pl_unpack_move(f->payload, f->len, &m) != PL_OK) return PL_ERROR_BAD_PAYLOAD;
    } else {
        pl_turn_t t;
        if (pl_unpack_turn(f->payload, f->len, &t) != PL_OK) return PL_ERROR_BAD_PAYLOAD;
        m.distance_mm = t.angle_mrad;
        m.speed_mm_s = t.speed_mm_s;
        m.accel_mm_s2 = t.accel_mm_s2;
    }
    if (m.speed_mm_s == 0u) return PL_ERROR_BAD_PAYLOAD;
    if (f->msg_id == PL_MSG_MOVE && (m.distance_mm > 100000L || m.distance_mm < -100000L))
        return PL_ERROR_BAD_PAYLOAD;
    if (f->msg_id == PL_MSG_TURN && (m.distance_mm > 63000L || m.distance_mm < -63000L))
        return PL_ERROR_BAD_PAYLOAD;
    if ((err = motion_refusal(c, false)) != 0) return err;
    vmax = capped_speed(c, m.speed_mm_s);
    if (f->msg_id == PL_MSG_MOVE) {
        progress = (float)m.distance_mm;
        c->state = PL_FW_STATE_MOVE;
    } else {
        progress = (float)m.distance_mm * 0.001f * 0.5f * c->odom.wheelbase_mm;
        c->state = PL_FW_STATE_TURN;
    }
    pl_motion_start(&c->motion, f->msg_id == PL_MSG_MOVE ? PL_MOTION_MOVE : PL_MOTION_TURN,
                    progress, vmax, (float)accel_or_default(c, m.accel_mm_s2), c->now_ms);
    c->final_read_done = false;
    c->motion_seq = f->seq;
    return 0;
}

/* DOCK: line-following into the lane, in Full mode (the tape looks like a cliff). */
static uint8_t exec_dock(pl_core *c, const pl_frame *f)
{
    pl_dock_t m;
    uint8_t err;
    if (pl_unpack_dock(f->payload, f->len, &m) != PL_OK) return PL_ERROR_BAD_PAYLOAD;
    if ((err = motion_refusal(c, false)) != 0) return err;
    c->dock_speed = (uint16_t)(m.speed_mm_s ? m.speed_mm_s : c->params[PL_PARAM_DOCK_SPEED_MM_S]);
    if (c->dock_speed > (uint16_t)speed_cap(c)) c->dock_speed = (uint16_t)speed_cap(c);
    c->dock_max_mm = (uint16_t)(m.max_distance_mm ? m.max_distance_mm : c->params[PL_PARAM_DOCK_MAX_MM]);
    c->dock_timeout_ms = m.timeout_ms ? m.timeout_ms : (uint32_t)c->params[PL_PARAM_DOCK_TIMEOUT_MS];
    c->dock_start_ms = c->now_ms;
    c->dock_accel_start_ms = c->now_ms;
    c->dock_start_mm = pl_accum_value(&c->odom.distance_mm);
    pl_dock_track_init(&c->dock);
    c->want_full_mode = true; /* tape looks like a cliff: Safe mode would stop us */
    send_mode(c);
    c->state = PL_FW_STATE_DOCKING;
    c->motion_seq = f->seq;
    c->next_fast_ms = c->now_ms;
    return 0;
}

/* UNDOCK: reverse out of the lane. */
static uint8_t exec_undock(pl_core *c, const pl_frame *f)
{
    pl_undock_t m;
    uint8_t err;
    uint16_t dist, speed;
    if (pl_unpack_undock(f->payload, f->len, &m) != PL_OK) return PL_ERROR_BAD_PAYLOAD;
    if ((err = motion_refusal(c, true)) != 0) return err;
    dist = (uint16_t)(m.distance_mm ? m.distance_mm : c->params[PL_PARAM_UNDOCK_MM]);
    speed = (uint16_t)(m.speed_mm_s ? m.speed_mm_s : c->params[PL_PARAM_DOCK_SPEED_MM_S]);
    pl_motion_start(&c->motion, PL_MOTION_MOVE, -(float)dist, capped_speed(c, speed),
                    (float)c->params[PL_PARAM_ACCEL_MM_S2], c->now_ms);
    c->final_read_done = false;
    c->state = PL_FW_STATE_UNDOCKING;
    c->motion_seq = f->seq;
    return 0;
}

/* GET_PARAM: the ACK is the answer; only the parameter number is checked. */
static uint8_t exec_get_param(const pl_frame *f)
{
    pl_get_param_t m;
    pl_param_info info;
    if (pl_unpack_get_param(f->payload, f->len, &m) != PL_OK) return PL_ERROR_BAD_PAYLOAD;
    if (m.param > PL_PARAM_COUNT || !pl_param_info_get(m.param, &info)) return PL_ERROR_BAD_PARAM;
    return 0;
}

/* SET_POSE: the odometry pose the host sets (a camera fix, an initial position). */
static uint8_t exec_set_pose(pl_core *c, const pl_frame *f)
{
    pl_set_pose_t m;
    if (pl_unpack_set_pose(f->payload, f->len, &m) != PL_OK) return PL_ERROR_BAD_PAYLOAD;
    if (m.heading_mrad > 3142 || m.heading_mrad < -3142) return PL_ERROR_BAD_PAYLOAD;
    pl_odom_set_pose(&c->odom, m.x_mm, m.y_mm, (float)m.heading_mrad * 0.001f);
    return 0;
}

/* Returns 0 (ACK) or an error code (NACK). */
static uint8_t execute(pl_core *c, const pl_frame *f)
{
    switch (f->msg_id) {
    case PL_MSG_PING:
        return 0;
    case PL_MSG_DRIVE:
        return exec_drive(c, f);
    case PL_MSG_STOP:
        return exec_stop(c);
    case PL_MSG_MOVE:
    case PL_MSG_TURN:
        return exec_move_turn(c, f);
    case PL_MSG_DOCK:
        return exec_dock(c, f);
    case PL_MSG_UNDOCK:
        return exec_undock(c, f);
    case PL_MSG_SET_PARAM: {
        pl_set_param_t m;
        if (pl_unpack_set_param(f->payload, f->len, &m) != PL_OK) return PL_ERROR_BAD_PAYLOAD;
        return pl_core_set_param(c, m.param, m.value);
    }
    case PL_MSG_GET_PARAM:
        return exec_get_param(f);
    case PL_MSG_SET_POSE:
        return exec_set_pose(c, f);
    default:
        return PL_ERROR_UNKNOWN_MESSAGE; /* known to the protocol, not a command */
    }
}

static uint32_t mix32(uint32_t x)
{
    x ^= x >> 16;
    x *= 0x85EBCA6BUL;
    x ^= x >> 13;
    x *= 0xC2B2AE35UL;
    x ^= x >> 16;
    return x;
}

void pl_core_add_entropy(pl_core *c, uint32_t noise)
{
    c->entropy = mix32(c->entropy + noise + 0x9E3779B9UL);
}

static void open_session(pl_core *c, uint32_t nonce)
{
    uint16_t prev = c->session, s;
    uint8_t st = c->state;
    pl_core_add_entropy(c, nonce ^ c->now_ms);
    do {
        pl_core_add_entropy(c, 0x6A09E667UL);
        s = (uint16_t)(c->entropy >> 16);
    } while (s == 0u || s == prev);
    /* Whatever the previous session started is no longer anyone's: stop it. */
    if (st == PL_FW_STATE_DOCKING)
        end_motion(c, PL_EVENT_DOCK_FAILED, PL_DOCK_FAIL_STOPPED, PL_FW_STATE_IDLE);
    else if (is_moving_state(st))
        end_motion(c, PL_EVENT_STOPPED, st, PL_FW_STATE_IDLE);
    c->session = s;
    c->hello_nonce = nonce;
    c->dedup_n = 0;
    c->dedup_next = 0;
}

static void on_hello(pl_core *c, const pl_frame *f)
{
    pl_hello_t h;
    if (pl_unpack_hello(f->payload, f->len, &h) != PL_OK) return;
    if (c->session == 0u || h.host_nonce != c->hello_nonce) open_session(c, h.host_nonce);
    send_info(c); /* a repeated HELLO (lost INFO) gets the same session */
}

/* With a key: 0 if f may run (a valid signature, newer than the last; or an unsigned
 * STOP: anyone may stop a robot), else the NACK error. HELLO is signed too, or a replayed
 * HELLO would end the owner's session. An accepted timestamp moves the link clock; every
 * NACK carries the robot's clock, so a host behind it (the robot rebooted) catches up. */
static uint8_t signature_refusal(pl_core *c, const pl_frame *f)
{
    const pl_trailer *t = &f->trailer;
    if (!c->keyed) return 0;
    if (!(t->flags & PL_FLAG_SIGNED)) return f->msg_id == PL_MSG_STOP ? 0u : PL_ERROR_UNSIGNED;
    if (!pl_sign_check(&c->key, f, PL_LINK_HOST)) return PL_ERROR_BAD_SIGNATURE;
    if (pl_ts_cmp(t->timestamp, c->rx_ts) <= 0) return PL_ERROR_REPLAYED;
    memcpy(c->rx_ts, t->timestamp, PL_TS_LEN);
    if (pl_ts_cmp(t->timestamp, c->ts) > 0) {
        memcpy(c->ts, t->timestamp, PL_TS_LEN);
        ts_advanced(c);
    }
    return 0;
}

static void handle_frame(pl_core *c, const pl_frame *f)
{
    uint8_t err = signature_refusal(c, f);
    if (err != 0u) {
        /* Not from the key's holder (or a recording): never executed, feeds no watchdog. */
        c->bad_frames++;
        send_nack_in(c, f->trailer.session, f, err);
        return;
    }
    if (f->msg_id == PL_MSG_HELLO) {
        on_hello(c, f);
        return;
    }
    if (c->session == 0u || f->trailer.session != c->session) {
        /* Not this session's: never executed, never feeds the watchdog. */
        send_nack_in(c, f->trailer.session, f,
                     c->session == 0u ? PL_ERROR_NO_SESSION : PL_ERROR_OLD_SESSION);
        return;
    }
    c->last_host_ms = c->now_ms;
    if (dedup_hit(c, f)) { /* a retry of a command already executed: ack, do not re-run */
        send_ack(c, f);
        return;
    }
    err = execute(c, f);
    if (err != 0u) {
        send_nack(c, f, err);
        return;
    }
    send_ack(c, f);
    /* PING and GET_PARAM change nothing: a retry may run again, and they must not push
     * a retried MOVE out of the history. */
    if (f->msg_id != PL_MSG_PING && f->msg_id != PL_MSG_GET_PARAM) dedup_remember(c, f);
    if (f->msg_id == PL_MSG_SET_PARAM || f->msg_id == PL_MSG_GET_PARAM) send_param(c, f->payload[0]);
    /* A zero-length move is done at once. */
    if (is_motion_state(c->state) && c->motion.phase == PL_MOTION_DONE) finish_motion(c);
}

void pl_core_radio_rx(pl_core *c, uint8_t byte, uint32_t now_ms)
{
    bool ready = false;
    pl_err e;
    c->now_ms = now_ms;
    e = pl_rx_push(&c->rx, byte, &c->frame, &ready);
    if (ready) {
        handle_frame(c, &c->frame);
        return;
    }
    switch (e) {
    case PL_OK:
        return;
    case PL_ERR_VERSION: /* tell the peer what we are so it can report the mismatch */
        c->bad_frames++;
        send_info(c);
        return;
    case PL_ERR_UNKNOWN_ID: /* answered, but feeds no watchdog */
        send_nack(c, &c->frame, PL_ERROR_UNKNOWN_MESSAGE);
        return;
    case PL_ERR_LENGTH:
        send_nack(c, &c->frame, PL_ERROR_BAD_PAYLOAD);
        return;
    default:
        c->bad_frames++;
        return;
    }
}

void pl_core_oi_rx(pl_core *c, uint8_t byte, uint32_t now_ms)
{
    pl_oi_status st = pl_oi_parser_push(&c->parser, byte, now_ms);
    if (st == PL_OI_ERR_STRAY && c->oi_consecutive_errors == 0u) {
        /* Bytes nobody asked for (boot banner, a late reply): one error per burst; the
         * next query waits for a quiet line. */
        c->oi_errors++;
        c->oi_consecutive_errors = 1;
    }
}

/* ---------------------------------------------------------------- step */

void pl_core_step(pl_core *c, uint32_t now_ms)
{
    c->now_ms = now_ms;
    advance_model(c, now_ms);
    init_sequence(c);
    poll_oi(c);

    if (is_motion_state(c->state)) {
        float v_eff = motion_speed(c);
        float v;
        /* Predictions from the wheel model are wheel mm; progress is ground mm. */
        c->motion.model_scale = pl_odom_ground_factor(&c->odom, c->wl, c->wr);
        bool was_running = c->motion.phase == PL_MOTION_RUN;
        v = pl_motion_step(&c->motion, now_ms, v_eff);
        /* A read right at the stop splits the odometry interval there: before it the
         * Create 2 counts follow the commanded direction, after it (command zero, wheels
         * coasting) they count up whatever the direction. */
        if (was_running && c->motion.phase == PL_MOTION_SETTLE) {
            c->stop_read_pending = true;
            c->next_fast_ms = now_ms;
        }
        if (c->motion.phase == PL_MOTION_DONE) {
            finish_motion(c);
        } else if (c->motion.phase == PL_MOTION_SETTLE) {
            if (c->cmd_left != 0 || c->cmd_right != 0 || c->want_left != 0 || c->want_right != 0)
                stop_wheels(c);
        } else {
            int32_t w = (int32_t)lroundf(v) * c->motion.dir;
            if (c->motion.kind == PL_MOTION_TURN) set_wheels(c, -w, w);
            else set_wheels(c, w, w);
        }
    }

    if (c->state == PL_FW_STATE_DOCKING &&
        reached(now_ms, c->dock_start_ms + c->dock_timeout_ms))
        end_motion(c, PL_EVENT_DOCK_FAILED, PL_DOCK_FAIL_TIMEOUT, PL_FW_STATE_IDLE);

    if (c->state == PL_FW_STATE_DRIVE && reached(now_ms, c->drive_until_ms))
        end_motion(c, PL_EVENT_DRIVE_EXPIRED, (int32_t)(now_ms - c->drive_ms), PL_FW_STATE_IDLE);

    /* Link watchdog: no valid command of this session for WATCHDOG_MS while moving. */
    if (is_moving_state(c->state)) {
        uint32_t since = now_ms - c->last_host_ms;
        if (since >= (uint32_t)c->params[PL_PARAM_WATCHDOG_MS])
            end_motion(c, PL_EVENT_WATCHDOG_STOP, (int32_t)since, PL_FW_STATE_IDLE);
    }

    /* Wheel speeds held back by the rate limit. */
    if ((c->want_left != c->cmd_left || c->want_right != c->cmd_right) &&
        reached(now_ms, c->last_drive_ms + DRIVE_MIN_INTERVAL_MS))
        drive_now(c);

    schedule_queries(c);
}

uint8_t pl_core_state(const pl_core *c)
{
    return c->state;
}

void pl_core_init(pl_core *c, const pl_core_config *cfg, uint32_t now_ms)
{
    uint8_t i;
    memset(c, 0, sizeof *c);
    c->robot_id = cfg->robot_id;
    c->oi_model = cfg->oi_model == PL_OI_MODEL_CREATE2 ? PL_OI_MODEL_CREATE2 : PL_OI_MODEL_CREATE1;
    for (i = 0; i < PL_PARAM_COUNT; i++) {
        pl_param_info info;
        uint8_t id = pl_param_id_at(i);
        if (id != 0u && id <= PL_PARAM_COUNT && pl_param_info_get(id, &info))
            c->params[id] = info.def;
    }
    /* The wheelbase default in messages.yaml is the Create 1's; the Create 2's is known. */
    if (c->oi_model == PL_OI_MODEL_CREATE2) c->params[PL_PARAM_WHEELBASE_UM] = 235000L;
    c->now_ms = now_ms;
    c->model_ms = now_ms;
    c->last_host_ms = now_ms;
    c->last_drive_ms = now_ms;
    c->radio_idx.cap = PL_CORE_RADIO_TX_CAP;
    c->oi_idx.cap = PL_CORE_OI_TX_CAP;
    pl_rx_init(&c->rx);
    pl_oi_parser_init(&c->parser);
    c->parser.last_rx_ms = now_ms;
    pl_odom_init(&c->odom, c->oi_model, wheelbase_mm(c));
    set_ground(c);
    pl_motion_init(&c->motion);
    c->state = PL_FW_STATE_INIT;
    c->battery_low_armed = true;
    c->entropy = cfg->entropy;
    pl_core_add_entropy(c, cfg->robot_id);
    if (cfg->key != NULL) {
        c->keyed = true;
        pl_hmac_key_init(&c->key, cfg->key, PL_KEY_LEN);
        /* Everything accepted or sent before this boot is at or below the mark. */
        memcpy(c->ts, cfg->ts_mark, PL_TS_LEN);
        memcpy(c->rx_ts, cfg->ts_mark, PL_TS_LEN);
        memcpy(c->ts_mark, cfg->ts_mark, PL_TS_LEN);
    }
    send_event(c, PL_EVENT_BOOT, 0, cfg->reset_cause);
}
