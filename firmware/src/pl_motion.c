/* pl_motion — profile, prediction and stop of MOVE/TURN (see pl_motion.h). */
#include "pl_motion.h"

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
    if (m->target < 0.05f) {
        m->phase = PL_MOTION_DONE;
    } else {
        m->phase = PL_MOTION_RUN;
    }
}

void pl_motion_query_sent(pl_motion *m, uint32_t now_ms)
{
    m->cmd_at_query = m->cmd_total;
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
    if (m->phase == PL_MOTION_SETTLE &&
        reached(m->query_ms, m->stop_ms + PL_MOTION_SETTLE_MS))
        m->phase = PL_MOTION_DONE;
}

void pl_motion_query_lost(pl_motion *m)
{
    m->query_pending = false;
}

float pl_motion_estimate(const pl_motion *m)
{
    return m->meas + (m->cmd_total - m->cmd_at_meas);
}

float pl_motion_result(const pl_motion *m)
{
    return (float)m->dir * (m->phase == PL_MOTION_DONE ? m->meas : pl_motion_estimate(m));
}

bool pl_motion_wants_read(const pl_motion *m, uint32_t now_ms)
{
    return m->phase == PL_MOTION_SETTLE && reached(now_ms, m->stop_ms + PL_MOTION_SETTLE_MS);
}

float pl_motion_step(pl_motion *m, uint32_t now_ms, float v_in_effect)
{
    float dt = (float)(int32_t)(now_ms - m->last_ms) * 0.001f;
    float remaining, v, v_dec;
    if (dt < 0) dt = 0;
    m->last_ms = now_ms;
    m->cmd_total += v_in_effect * dt;

    if (m->phase == PL_MOTION_SETTLE) {
        if (reached(now_ms, m->stop_ms + PL_MOTION_SETTLE_TIMEOUT_MS)) {
            m->meas = pl_motion_estimate(m); /* no read came: report the prediction */
            m->phase = PL_MOTION_DONE;
        }
        return 0.0f;
    }
    if (m->phase != PL_MOTION_RUN) return 0.0f;

    remaining = m->target - pl_motion_estimate(m);
    /* Stop when the target is within half a step of travel at the current speed: the
     * decision is made every step on the prediction, not when a read arrives. */
    if (remaining <= v_in_effect * 0.0005f + 0.02f) {
        m->phase = PL_MOTION_SETTLE;
        m->stop_ms = now_ms;
        return 0.0f;
    }
    /* Trapezoid: ramp up at accel from 0, cruise at vmax, and decelerate so the speed is
     * vmin when the remaining distance is zero: v^2 = vmin^2 + 2 a remaining. */
    m->v_ramp += m->accel * dt;
    v_dec = sqrtf(m->vmin * m->vmin + 2.0f * m->accel * remaining);
    v = m->vmax;
    if (m->v_ramp < v) v = m->v_ramp;
    if (v_dec < v) v = v_dec;
    return v;
}
