/* pl_odom — accumulation and pose integration (see pl_odom.h). */
#include "pl_odom.h"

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

void pl_scale_init(pl_scale *s)
{
    s->sum_r = 0;
    s->sum_m = 0;
}

void pl_scale_update(pl_scale *s, int16_t reading, float model)
{
    float m = fabsf(model), r = (float)(reading < 0 ? -reading : reading);
    if (m < PL_SCALE_MIN_MODEL) return;
    if ((reading > 0 && model < 0) || (reading < 0 && model > 0)) return;
    s->sum_r += r + 0.5f;
    s->sum_m += m;
    if (s->sum_m > PL_SCALE_MEMORY) {
        s->sum_r *= 0.5f;
        s->sum_m *= 0.5f;
    }
}

float pl_scale_value(const pl_scale *s)
{
    float k;
    if (s->sum_m < PL_SCALE_MIN_SUM) return 1.0f;
    k = s->sum_r / s->sum_m;
    if (k < 0.8f) k = 0.8f; /* beyond this the model, not the scale, is wrong */
    if (k > 1.2f) k = 1.2f;
    return k;
}

void pl_odom_init(pl_odom *o, uint8_t model, float wheelbase_mm)
{
    memset(o, 0, sizeof *o);
    o->model = model;
    o->wheelbase_mm = wheelbase_mm;
    pl_scale_init(&o->scale_d);
    pl_scale_init(&o->scale_a);
}

void pl_odom_set_pose(pl_odom *o, float x_mm, float y_mm, float heading_rad)
{
    o->x_mm = x_mm;
    o->y_mm = y_mm;
    o->heading_rad = pl_wrap_pi(heading_rad);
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
    d = pl_odom_fuse_truncated(distance_mm, model_distance_mm * pl_scale_value(&o->scale_d));
    a = pl_odom_fuse_truncated(angle_deg, model_angle_deg * pl_scale_value(&o->scale_a));
    pl_scale_update(&o->scale_d, distance_mm, model_distance_mm);
    pl_scale_update(&o->scale_a, angle_deg, model_angle_deg);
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
