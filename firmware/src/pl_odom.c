/* pl_odom — accumulation and pose integration (see pl_odom.h). */
#include "pl_odom.h"

#include "pl_wheel.h"

#include <math.h>
#include <string.h>

#define PL_PI 3.14159265f

void pl_accum_add(pl_accum *a, float delta)
{
    float f = a->frac + delta;
    float w = floorf(f);
    a->whole += (int32_t)w;
    a->frac = f - w;
    if (a->frac >= 1.0f) { /* rounding guard */
        a->frac -= 1.0f;
        a->whole += 1;
    }
}

float pl_accum_value(const pl_accum *a)
{
    return (float)a->whole + a->frac;
}

int32_t pl_accum_round(const pl_accum *a)
{
    return a->whole + (a->frac >= 0.5f ? 1 : 0);
}

float pl_wrap_pi(float a)
{
    while (a >= PL_PI) a -= 2.0f * PL_PI;
    while (a < -PL_PI) a += 2.0f * PL_PI;
    return a;
}

void pl_odom_init(pl_odom *o, uint8_t model, float wheelbase_mm)
{
    memset(o, 0, sizeof *o);
    o->model = model;
    o->wheelbase_mm = wheelbase_mm;
    o->ground_scale = 1.0f;
    o->ground_reverse = 1.0f;
    o->q_factor = 1.0f;
}

void pl_odom_set_pose(pl_odom *o, float x_mm, float y_mm, float heading_rad)
{
    o->x_mm = x_mm;
    o->y_mm = y_mm;
    o->heading_rad = pl_wrap_pi(heading_rad);
}

void pl_odom_set_ground(pl_odom *o, int32_t scale_ppm, int32_t reverse_ppm, int32_t slip_ppm)
{
    float e = 200.0f - PL_WHEEL_SLIP_ONSET_MM_S;
    o->ground_scale = (float)scale_ppm * 1e-6f;
    o->ground_reverse = (float)reverse_ppm * 1e-6f;
    o->slip_k = (float)slip_ppm * 1e-6f / (e * e);
}

/* Ground travel rate of one wheel turning at w (relative to the scale). */
static float ground_rate(const pl_odom *o, float w)
{
    float v = fabsf(w), e = v - PL_WHEEL_SLIP_ONSET_MM_S, g = v;
    if (w < 0.0f) g *= o->ground_reverse;
    if (e > 0.0f) g -= g * o->slip_k * e * e;
    return g;
}

float pl_odom_ground_factor(const pl_odom *o, float wl, float wr)
{
    float w = fabsf(wl) + fabsf(wr);
    if (w <= 0.0f) return o->ground_scale;
    return o->ground_scale * (ground_rate(o, wl) + ground_rate(o, wr)) / w;
}

void pl_odom_ground_step(pl_odom *o, float wl, float wr, float dt)
{
    /* Called every millisecond: nothing to weigh without reverse factor or slip (the
     * factory default), and the AVR has no time to spare. */
    if (o->slip_k == 0.0f && o->ground_reverse == 1.0f) return;
    o->wheel_acc += (fabsf(wl) + fabsf(wr)) * dt;
    o->ground_acc += (ground_rate(o, wl) + ground_rate(o, wr)) * dt;
}

void pl_odom_ground_query(pl_odom *o)
{
    float f = 1.0f;
    if (o->wheel_acc > 0.0f) f = o->ground_acc / o->wheel_acc;
    o->q_factor = o->ground_scale * f;
    o->wheel_acc = 0.0f;
    o->ground_acc = 0.0f;
}

float pl_odom_fuse_truncated(int16_t reading, float model)
{
    /* The robot truncates toward zero, so the true value is in a one-unit window on the
     * far side of the reading from zero. Keep a hair inside the open bound. */
    float lo, hi;
    if (reading > 0) {
        lo = (float)reading;
        hi = (float)reading + 0.999f;
    } else if (reading < 0) {
        lo = (float)reading - 0.999f;
        hi = (float)reading;
    } else {
        lo = -0.999f;
        hi = 0.999f;
    }
    if (model < lo) return lo;
    if (model > hi) return hi;
    return model;
}

float pl_odom_fuse_carry(int16_t reading, float model, float *carry)
{
    float est = pl_odom_fuse_truncated(reading, model + *carry);
    float c = *carry + model - est, cap = 1.0f + PL_ODOM_CARRY_FRACTION * fabsf(model);
    if (c > cap) c = cap;
    if (c < -cap) c = -cap;
    *carry = c;
    return est;
}

void pl_odom_integrate(pl_odom *o, float d_mm, float dth_rad)
{
    /* Along an arc of length d turning by dth the chord is 2 (d/dth) sin(dth/2), pointing
     * at the mean heading. */
    float chord = d_mm;
    float mid = o->heading_rad + 0.5f * dth_rad;
    if (fabsf(dth_rad) > 1e-4f) chord = 2.0f * (d_mm / dth_rad) * sinf(0.5f * dth_rad);
    o->x_mm += chord * cosf(mid);
    o->y_mm += chord * sinf(mid);
    o->heading_rad = pl_wrap_pi(o->heading_rad + dth_rad);
}

static void apply(pl_odom *o, float d_mm, float a_rad)
{
    d_mm *= o->q_factor;
    a_rad *= o->q_factor;
    o->last_d_mm = d_mm;
    o->last_a_rad = a_rad;
    pl_accum_add(&o->distance_mm, d_mm);
    pl_accum_add(&o->angle_mrad, a_rad * 1000.0f);
    pl_odom_integrate(o, d_mm, a_rad);
}

void pl_odom_credit(pl_odom *o, float d_mm, float a_rad)
{
    apply(o, d_mm, a_rad);
}

void pl_odom_update_create1(pl_odom *o, int16_t distance_mm, int16_t angle_deg,
                            float model_distance_mm, float model_angle_deg)
{
    float d, a;
    d = pl_odom_fuse_carry(distance_mm, model_distance_mm, &o->carry_d);
    a = pl_odom_fuse_carry(angle_deg, model_angle_deg, &o->carry_a);
    o->raw_distance_mm += distance_mm;
    o->raw_angle_deg += angle_deg;
    apply(o, d, a * (PL_PI / 180.0f) * (PL_ODOM_CREATE1_OI_WHEELBASE_MM / o->wheelbase_mm));
}

int16_t pl_odom_count_delta(uint16_t new_count, uint16_t old_count)
{
    return (int16_t)(uint16_t)(new_count - old_count);
}

void pl_odom_reset_reference(pl_odom *o)
{
    o->enc_valid = false;
}

bool pl_odom_update_create2(pl_odom *o, uint16_t enc_left, uint16_t enc_right, bool back_l,
                            bool back_r)
{
    int16_t dl, dr;
    float dl_mm, dr_mm;
    if (!o->enc_valid) {
        o->enc_left_last = enc_left;
        o->enc_right_last = enc_right;
        o->enc_valid = true;
        o->last_d_mm = 0;
        o->last_a_rad = 0;
        return true;
    }
    dl = pl_odom_count_delta(enc_left, o->enc_left_last);
    dr = pl_odom_count_delta(enc_right, o->enc_right_last);
    if (dl > PL_ODOM_MAX_COUNT_DELTA || dl < -PL_ODOM_MAX_COUNT_DELTA ||
        dr > PL_ODOM_MAX_COUNT_DELTA || dr < -PL_ODOM_MAX_COUNT_DELTA)
        return false;
    if (back_l && dl > 0) dl = (int16_t)-dl;
    if (back_r && dr > 0) dr = (int16_t)-dr;
    o->enc_left_last = enc_left;
    o->enc_right_last = enc_right;
    o->enc_left_total += dl;
    o->enc_right_total += dr;
    dl_mm = (float)dl * PL_ODOM_MM_PER_COUNT;
    dr_mm = (float)dr * PL_ODOM_MM_PER_COUNT;
    apply(o, 0.5f * (dl_mm + dr_mm), (dr_mm - dl_mm) / o->wheelbase_mm);
    return true;
}
