/*
 * pl_motion — closed-loop MOVE (distance) and TURN (angle in place) on the robot's own
 * odometry, with a trapezoidal speed profile and a stop predicted between odometry reads.
 *
 * Progress is measured in wheel millimetres along the motion: the centre distance for a
 * MOVE, the arc each wheel runs (angle * wheelbase / 2) for a TURN, so speed and
 * acceleration limits are wheel limits in both cases.
 *
 * Why the 2015 host-side stop overshot by up to 8.8 %: the host saw the odometry 200 ms
 * late plus a radio round trip, at full speed. Here:
 *  1. the speed profile decelerates within the acceleration limit to a slow final approach
 *     speed (vmin), so whatever error remains is an error at vmin, not at vmax;
 *  2. between odometry reads, progress is predicted from the last measurement plus the
 *     integral of the speed actually commanded since the query that produced it (the
 *     reading describes the robot at the moment the query went out);
 *  3. the stop is decided every step (1 ms) on that prediction, not when a read arrives;
 *  4. the wheels coast after a stop command (wheel servo lag, pl_wheel.h), so the stop
 *     is commanded when the predicted remaining distance equals the coast distance;
 *  5. after the stop one more read (taken once the wheels stand) gives the travelled
 *     distance the done event reports.
 *
 * C99, no heap; time passed in.
 */
#ifndef PL_MOTION_H
#define PL_MOTION_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef enum {
    PL_MOTION_NONE = 0,
    PL_MOTION_MOVE,
    PL_MOTION_TURN
} pl_motion_kind;

typedef enum {
    PL_MOTION_IDLE = 0,
    PL_MOTION_RUN,    /* driving; stop not reached yet */
    PL_MOTION_SETTLE, /* stopped; waiting for the read that shows the final position */
    PL_MOTION_DONE    /* finished; pl_motion_result() has the travelled progress */
} pl_motion_phase;

/* Slow final approach speed (mm/s). Create 2 wheel speed has ~28 mm/s steps, so not lower. */
#define PL_MOTION_VMIN_MM_S 30.0f
/* Give up waiting for that read after this long and report the prediction. */
#define PL_MOTION_SETTLE_TIMEOUT_MS 600u

typedef struct {
    uint8_t kind;   /* pl_motion_kind */
    uint8_t phase;  /* pl_motion_phase */
    int8_t dir;     /* +1 forward / CCW, -1 backward / CW */
    float target;   /* progress to cover, mm, > 0 */
    float vmax, vmin, accel;
    float v_ramp;   /* ramp-up limit: accel * time since start */
    float v_last;   /* speed asked at the previous step */
    float meas;     /* measured progress at the last read */
    float cmd_total;     /* integral of the commanded speed since start, mm */
    float cmd_at_meas;   /* cmd_total when the query of the last read went out */
    float cmd_at_query;  /* cmd_total when the outstanding query went out */
    float model_scale;   /* ground progress per modelled wheel mm (pl_odom_ground_factor) */
    bool query_pending;
    uint32_t last_ms;
    uint32_t stop_ms;
    bool stood;          /* after the stop: the modelled wheels stand still */
    uint32_t stood_ms;
    uint32_t query_ms;   /* when the outstanding query went out */
} pl_motion;

void pl_motion_init(pl_motion *m);
/* Start a motion of `progress_mm` (signed: sign is the direction) at up to vmax with
 * acceleration limit accel (both > 0). A zero-length motion is DONE at once. */
void pl_motion_start(pl_motion *m, pl_motion_kind kind, float progress_mm, float vmax,
                     float accel, uint32_t now_ms);
/* The Create samples its odometry on a 15 ms tick, so a reply describes the robot on
 * average half a tick before the query: the prediction counts from then. */
#define PL_MOTION_SENSOR_AGE_S 0.0075f

/* An odometry query went out now, the wheels turning at v_mm_s (its reply will be passed
 * to pl_motion_measure). */
void pl_motion_query_sent(pl_motion *m, uint32_t now_ms, float v_mm_s);
/* The reply to that query: progress (signed, in the motion's frame: positive = toward
 * the target) since the previous read. */
void pl_motion_measure(pl_motion *m, float progress_delta_mm);
/* The query was lost (timeout / bad reply): keep predicting from the previous read. */
void pl_motion_query_lost(pl_motion *m);

/* Advance to now. v_in_effect is the speed magnitude (mm/s) the wheels turn at (the
 * wheel servo model's, pl_wheel.h) since the previous step. The stop is commanded early
 * by the distance the wheels coast after it. Returns the speed magnitude to command from now on (0 once the
 * stop point is reached). */
float pl_motion_step(pl_motion *m, uint32_t now_ms, float v_in_effect);

/* Predicted progress now (measured + commanded since the read). */
float pl_motion_estimate(const pl_motion *m);
/* Predicted progress since the last read, and left to the target (mm). */
float pl_motion_since_read(const pl_motion *m);
float pl_motion_remaining(const pl_motion *m);
/* Signed travelled progress (direction applied) once DONE. */
float pl_motion_result(const pl_motion *m);
/* True while the motion wants a read soon (settling after the stop). */
bool pl_motion_wants_read(const pl_motion *m, uint32_t now_ms);

#ifdef __cplusplus
}
#endif
#endif
