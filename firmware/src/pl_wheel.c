/* pl_wheel — wheel servo model (see pl_wheel.h). */
#include "pl_wheel.h"

#include <math.h>

float pl_wheel_effective_cmd(float cmd_mm_s, uint8_t oi_model)
{
    float v;
    if (oi_model == 2u) cmd_mm_s = roundf(cmd_mm_s / PL_WHEEL_STEP_CREATE2) * PL_WHEEL_STEP_CREATE2;
    v = fabsf(cmd_mm_s) - PL_WHEEL_DEFICIT_MM_S;
    if (v <= 0.0f) return 0.0f;
    return cmd_mm_s < 0.0f ? -v : v;
}

/* Called for both wheels every millisecond: keep one copy (flash on the AVR). */
#if defined(__GNUC__)
__attribute__((noinline))
#endif
float pl_wheel_step(float w, float cmd, float dt)
{
    float err = cmd - w, dv, lim;
    float k = dt / PL_WHEEL_TAU_S;
    if (k > 1.0f) k = 1.0f;
    if (err > -0.05f && err < 0.05f) return cmd;
    dv = err * k;
    /* Away from zero is speeding up; toward zero is braking. */
    lim = ((w >= 0 && dv > 0) || (w <= 0 && dv < 0)) ? PL_WHEEL_ACCEL_UP * dt
                                                     : PL_WHEEL_ACCEL_DOWN * dt;
    if (dv > lim) dv = lim;
    if (dv < -lim) dv = -lim;
    return w + dv;
}

float pl_wheel_coast_mm(float v)
{
    /* First-order decay covers v * tau; above v1 = a * tau braking is rate-limited. */
    float a = PL_WHEEL_ACCEL_DOWN, v1 = PL_WHEEL_ACCEL_DOWN * PL_WHEEL_TAU_S;
    v = fabsf(v);
    if (v <= v1) return v * PL_WHEEL_TAU_S;
    return (v * v - v1 * v1) / (2.0f * a) + v1 * PL_WHEEL_TAU_S;
}
