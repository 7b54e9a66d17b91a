/*
 * pl_odom — odometry on the robot: turns OI readings into distance/heading deltas,
 * accumulates them without ever losing a delta, and integrates the pose along arcs.
 *
 * Create 1 (packets 19/20): the robot returns distance (mm) and angle (deg) since the last
 * read, truncated to integers, and forgets the fraction. The true delta therefore lies in
 * a one-unit window next to the reading ([d, d+1) for d > 0, (d-1, d] for d < 0, (-1, 1)
 * for 0). The firmware knows what it commanded, so it predicts the delta from the
 * modelled wheel speeds (pl_wheel.h), and uses that prediction clamped into the window:
 * the reading bounds the error to under one unit per read, the model recovers the
 * fraction the robot threw away. The robot's reading covers whole 15 ms sensor ticks,
 * so the rule follows the summed model (pl_odom_fuse_carry), not each reading's own.
 * The raw integer sums are kept too (exact, 32 bit).
 *
 * Ground calibration (both models): what the encoders cannot see (rolling radius,
 * backward factor, traction slip at speed) is corrected per read interval from the
 * params ODOM_SCALE_PPM, ODOM_REVERSE_PPM, ODOM_SLIP_PPM; the defaults change nothing.
 *
 * Create 2 (packets 43/44): cumulative 16-bit encoder counts per wheel, wrapping in both
 * directions (the robot counts down while it is commanded backwards). Deltas are the
 * 16-bit modular difference; totals are 32-bit. 0.4446 mm per count.
 *
 * C99, no heap. Units: mm, rad.
 */
#ifndef PL_ODOM_H
#define PL_ODOM_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define PL_ODOM_CREATE1 1u
#define PL_ODOM_CREATE2 2u

/* Create 2: mm = counts * pi * 72 / 508.8 */
#define PL_ODOM_MM_PER_COUNT 0.44456729f
#define PL_ODOM_CREATE2_WHEELBASE_MM 235.0f
/* The Create 1 computes its angle packet with this wheelbase. When the effective
 * wheelbase differs (calibrated with param WHEELBASE_UM), the reported angle is scaled by
 * this / wheelbase_mm. */
#define PL_ODOM_CREATE1_OI_WHEELBASE_MM 258.0f
/* Largest plausible encoder delta per read: 500 mm/s for 2 s is 2250 counts. */
#define PL_ODOM_MAX_COUNT_DELTA 4000

/* An unbounded accumulator: exact integer part + fraction in [0, 1). */
typedef struct {
    int32_t whole;
    float frac;
} pl_accum;

void pl_accum_add(pl_accum *a, float delta);
float pl_accum_value(const pl_accum *a); /* for telemetry; loses precision past 2^24 */
int32_t pl_accum_round(const pl_accum *a);

/* Largest model lead over the fused estimate kept: one unit plus this fraction of the
 * reading's model (a 15 ms tick of a 200 ms read is 7.5 %), see pl_odom_fuse_carry. */
#define PL_ODOM_CARRY_FRACTION 0.1f

typedef struct {
    uint8_t model;        /* PL_ODOM_CREATE1 / CREATE2 */
    /* Create 1: how far the summed model is ahead of the summed estimate (mm, deg). */
    float carry_d, carry_a;
    /* Ground calibration (params ODOM_SCALE_PPM, ODOM_SLIP_PPM): what the encoders cannot
     * see. ground = wheel * scale * (reverse if v < 0)
     *                * (1 - slip_k * max(0, |v| - PL_WHEEL_SLIP_ONSET)^2)
     * per wheel, weighted over each read interval by the modelled wheel speeds. */
    float ground_scale, ground_reverse, slip_k;
    float wheel_acc, ground_acc; /* since the last odometry query */
    float q_factor;            /* ground per wheel mm over the outstanding query */
    float wheelbase_mm;   /* used for heading from wheel distances and the Create 1 model */

    /* Create 1: exact sums of what the robot reported. */
    int32_t raw_distance_mm;
    int32_t raw_angle_deg;
    /* Create 2: 32-bit count totals and the last raw readings. */
    int32_t enc_left_total, enc_right_total;
    uint16_t enc_left_last, enc_right_last;
    bool enc_valid;

    /* Best estimate, both models: accumulated distance (mm) and heading change (rad). */
    pl_accum distance_mm;
    pl_accum angle_mrad;

    /* Pose integrated along arcs, plant frame, heading wrapped to [-pi, pi). */
    float x_mm, y_mm, heading_rad;

    /* Last update's deltas. */
    float last_d_mm, last_a_rad;
} pl_odom;

void pl_odom_init(pl_odom *o, uint8_t model, float wheelbase_mm);
void pl_odom_set_pose(pl_odom *o, float x_mm, float y_mm, float heading_rad);

/* Ground calibration from the params (1e6 = 1; slip in ppm at 200 mm/s). */
void pl_odom_set_ground(pl_odom *o, int32_t scale_ppm, int32_t reverse_ppm, int32_t slip_ppm);
/* The modelled wheel speeds over dt (called with the wheel model's steps). */
void pl_odom_ground_step(pl_odom *o, float wl, float wr, float dt);
/* Ground mm per wheel mm at these (modelled) wheel speeds: the calibrated scale of a
 * prediction from the wheel model (pl_motion's model_scale). */
float pl_odom_ground_factor(const pl_odom *o, float wl, float wr);
/* An odometry query goes out: the interval it closes gets its ground factor. */
void pl_odom_ground_query(pl_odom *o);

/* The window rule for one truncated reading r and a model prediction m (same unit). */
float pl_odom_fuse_truncated(int16_t reading, float model);

/* The window rule on the running sums: the estimate is the model plus what the model
 * is ahead of the estimate so far (*carry), clamped into the reading's window; *carry
 * keeps the difference (bounded, PL_ODOM_CARRY_FRACTION). The Create's reading covers whole
 * 15 ms sensor ticks, not the time between queries (13 or 14 ticks for 200 ms): one
 * reading's model is off by up to a tick, but the sum of the models is off by at most
 * one tick at any time, so following the sum is unbiased where the per-read rule read a
 * 150 mm/s turn 2 % low (a 14-tick reading's window accepted the 13.3-tick model). A
 * model that is wrong (speed) is still bounded by the readings. */
float pl_odom_fuse_carry(int16_t reading, float model, float *carry);

/* Create 1 reading (packets 19, 20) with the model prediction of the same interval
 * (mm along the centre, degrees CCW as the robot reports them), from the modelled wheel
 * speeds (pl_odom_fuse_carry). Updates totals and pose; any int16 is possible. */
void pl_odom_update_create1(pl_odom *o, int16_t distance_mm, int16_t angle_deg,
                            float model_distance_mm, float model_angle_deg);

/* Credit a modelled delta when a Create 1 reply was lost after the robot had already
 * cleared its counters (garbage reply): better than losing the interval. */
void pl_odom_credit(pl_odom *o, float d_mm, float a_rad);

/* Create 2 reading (packets 43, 44). The first reading only sets the reference.
 * Returns false (nothing changed) if a delta is implausibly large.
 * The encoders are not quadrature: the robot counts down only while a wheel is commanded
 * backwards, and counts UP when the command is zero and the wheel still turns (it coasts
 * after a stop). back_l / back_r true = "this wheel is commanded zero but still turning
 * backwards": a count increase is then backward motion. */
bool pl_odom_update_create2(pl_odom *o, uint16_t enc_left, uint16_t enc_right, bool back_l,
                            bool back_r);
/* Forget the encoder reference (after an OI restart the counts may jump). */
void pl_odom_reset_reference(pl_odom *o);

/* Signed 16-bit modular difference new - old: correct across the wrap both ways. */
int16_t pl_odom_count_delta(uint16_t new_count, uint16_t old_count);

/* Advance the pose by a distance along the centre and a heading change (exact arc). */
void pl_odom_integrate(pl_odom *o, float d_mm, float dth_rad);

float pl_wrap_pi(float a);

#ifdef __cplusplus
}
#endif
#endif
