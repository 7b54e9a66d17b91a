/* pl_motion — profile, prediction and stop of MOVE/TURN (see pl_motion.h). */
#include "pl_motion.h"

#include "pl_wheel.h"

#include <math.h>
#include <string.h>

static bool reached(uint32_t now, uint32_t t)
{
    return (int32_t)(now - t) >= 0;
}

void pl_motion_init(pl_motion *m)
{
    memset(m, 0, sizeof *m);
}

void pl_motion_start(pl_motion *m, pl_motion_kind kind, float progress_mm, float vmax,
                     float accel, uint32_t now_ms)
{
    pl_motion_init(m);
    m->kind = (uint8_t)kind;
    m->dir = progress_mm < 0 ? -1 : 1;
    m->target = fabsf(progress_mm);
    m->vmax = vmax;
    m->accel = accel > 1.0f ? accel : 1.0f;
    m->vmin = PL_MOTION_VMIN_MM_S < vmax ? PL_MOTION_VMIN_MM_S : vmax;
    m->last_ms = now_ms;
    m->model_scale = 1.0f;
    if (m->target < 0.05f) {
        m->phase = PL_MOTION_DONE;
    } else {
        m->phase = PL_MOTION_RUN;
    }
}

void pl_motion_query_sent(pl_motion *m, uint32_t now_ms, float v_mm_s)
{
    m->cmd_at_query = m->cmd_total - v_mm_s * PL_MOTION_SENSOR_AGE_S;
    m->query_ms = now_ms;
    m->query_pending = true;
}

void pl_motion_measure(pl_motion *m, float progress_delta_mm)
{
    m->meas += progress_delta_mm;
    if (m->query_pending) m->cmd_at_meas = m->cmd_at_query;
    else m->cmd_at_meas = m->cmd_total; /* read without a marked query: treat as now */
    m->query_pending = false;
    /* A read whose query went out after the wheels stood still ends the settle phase. */
    if (m->phase == PL_MOTION_SETTLE && m->stood && reached(m->query_ms, m->stood_ms))
        m->phase = PL_MOTION_DONE;
}

void pl_motion_query_lost(pl_motion *m)
{
    m->query_pending = false;
}

float pl_motion_estimate(const pl_motion *m)
{
    return m->meas + m->model_scale * (m->cmd_total - m->cmd_at_meas);
}

float pl_motion_since_read(const pl_motion *m)
{
    return m->model_scale * (m->cmd_total - m->cmd_at_meas);
}

float pl_motion_remaining(const pl_motion *m)
{
    return m->target - pl_motion_estimate(m);
}

float pl_motion_result(const pl_motion *m)
{
    return (float)m->dir * (m->phase == PL_MOTION_DONE ? m->meas : pl_motion_estimate(m));
}

bool pl_motion_wants_read(const pl_motion *m, uint32_t now_ms)
{
    return m->phase == PL_MOTION_SETTLE && m->stood && reached(now_ms, m->stood_ms);
}

float pl_motion_step(pl_motion *m, uint32_t now_ms, float v_in_effect)
{
    float dt = (float)(int32_t)(now_ms - m->last_ms) * 0.001f;
    float remaining, v, v_dec, coast;
    if (dt < 0) dt = 0;
    m->last_ms = now_ms;
    m->cmd_total += v_in_effect * dt;

    if (m->phase == PL_MOTION_SETTLE) {
        if (!m->stood && v_in_effect < 0.5f) {
            m->stood = true;
            m->stood_ms = now_ms;
        }
        if (reached(now_ms, m->stop_ms + PL_MOTION_SETTLE_TIMEOUT_MS)) {
            m->meas = pl_motion_estimate(m); /* no read came: report the prediction */
            m->phase = PL_MOTION_DONE;
        }
        return 0.0f;
    }
    if (m->phase != PL_MOTION_RUN) return 0.0f;

    remaining = m->target - pl_motion_estimate(m);
    coast = m->model_scale * pl_wheel_coast_mm(v_in_effect);
    /* Stop when what is left is what the wheels coast after a stop (plus half a step of
     * travel): decided every step on the prediction, not when a read arrives. */
    if (remaining <= coast + v_in_effect * 0.0005f + 0.02f) {
        m->phase = PL_MOTION_SETTLE;
        m->stop_ms = now_ms;
        return 0.0f;
    }
    /* Trapezoid: ramp up at accel from 0, cruise at vmax, and decelerate so the speed is
     * vmin when the remaining distance is zero: v^2 = vmin^2 + 2 a remaining. */
    m->v_ramp += m->accel * dt;
    if (m->v_ramp > m->vmax) m->v_ramp = m->vmax;
    remaining -= coast;
    if (remaining < 0) remaining = 0;
    v_dec = sqrtf(m->vmin * m->vmin + 2.0f * m->accel * remaining);
    v = m->vmax;
    if (m->v_ramp < v) v = m->v_ramp;
    if (v_dec < v) v = v_dec;
    /* Slow down no faster than the limit either, even when a read moves the estimate:
     * the stop itself is decided on position, so arriving a little fast is safe. */
    if (v < m->v_last - m->accel * dt) v = m->v_last - m->accel * dt;
    m->v_last = v;
    return v;
}
