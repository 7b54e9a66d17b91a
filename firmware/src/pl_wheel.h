/*
 * pl_wheel — a model of the Create's wheel speed servo, so the firmware knows how fast the
 * wheels really turn after a drive command, not just what it commanded.
 *
 * A commanded wheel speed is followed with a first-order lag (time constant
 * PL_WHEEL_TAU_S) whose rate of change is limited (PL_WHEEL_ACCEL_UP speeding up,
 * PL_WHEEL_ACCEL_DOWN braking). The Create 2 quantises commanded speeds to steps of about
 * 28.5 mm/s. Consequences the motion code uses:
 *   - odometry between reads is predicted from the modelled wheel speed;
 *   - after a stop command the wheel still coasts pl_wheel_coast_mm(v): at the 30 mm/s
 *     final approach that is ~2.7 mm, more than the 0.5 % budget of a 500 mm move, so the
 *     stop is commanded that much early.
 * Values: the simulator's wheel servo (host/pipeless/sim/params.py): its tau exactly, its
 * fitted limits (195 / 1750 mm/s^2) only roughly. The coasts this model predicts come from
 * slow final approaches, where braking is first order (tau * v) at either braking limit.
 * A real robot can be measured the same way (a step response in the Create 2 encoder
 * counts).
 */
#ifndef PL_WHEEL_H
#define PL_WHEEL_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define PL_WHEEL_TAU_S 0.09f
#define PL_WHEEL_ACCEL_UP 200.0f   /* mm/s^2: the Create's own speed-up limit */
#define PL_WHEEL_ACCEL_DOWN 900.0f /* mm/s^2 */
#define PL_WHEEL_STEP_CREATE2 28.5f
/* The servo settles this far below a (nonzero) command: its steady-state P error. The
 * encoders see it, so the odometry model must too, or the Create 1 fusion over-reads at
 * low speed. The simulator's servo_deficit_mm_s (0: Tables 3-4 of Garza et al., Advanced AGV Drive
 * Control in a Pipeless Plant, group project report, TU Dortmund, April 2015, show
 * no low-speed loss). */
#define PL_WHEEL_DEFICIT_MM_S 0.0f
/* Traction slip (the encoders do not see it) starts at this wheel speed; its size is the
 * calibration param ODOM_SLIP_PPM (pl_odom). The simulator's slip_onset_mm_s. */
#define PL_WHEEL_SLIP_ONSET_MM_S 80.0f

/* The speed the wheel really settles at for a command (Create 2 quantisation, servo
 * deficit). */
float pl_wheel_effective_cmd(float cmd_mm_s, uint8_t oi_model);
/* Advance a modelled wheel speed w toward cmd by dt seconds (dt <= 10 ms for accuracy). */
float pl_wheel_step(float w, float cmd, float dt);
/* Distance the wheel still turns after a stop command at speed v (mm, >= 0). */
float pl_wheel_coast_mm(float v);

#ifdef __cplusplus
}
#endif
#endif
