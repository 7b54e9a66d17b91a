/*
 * pl_dock — line following for docking: two black tapes run along the dock lane, one on
 * each side of the robot. Between them the floor is bright; black tape reads like a cliff
 * (a low cliff signal). When the left cliff sensor sees tape the robot has drifted left,
 * so it steers right, and vice versa.
 *
 * The line counts as lost when the robot can no longer be between the tapes: both side
 * sensors on tape at once, a front cliff sensor on tape (the robot is far off the lane
 * centre or crossing a tape), for PL_DOCK_LOST_READS reads in a row, or one side sensor
 * stuck on tape for PL_DOCK_STUCK_MS (steering is not bringing it back).
 *
 * The docking state machine itself (start, bumper, timeout, max distance, wheel drop)
 * lives in pl_core.c; this module only turns cliff signals into wheel speeds.
 */
#ifndef PL_DOCK_H
#define PL_DOCK_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define PL_DOCK_LOST_READS 4u
#define PL_DOCK_STUCK_MS 2500u
/* Steering: the wheel on the side away from the tape slows by this fraction of the speed,
 * the other speeds up by it. */
#define PL_DOCK_STEER_NUM 3
#define PL_DOCK_STEER_DEN 10

typedef struct {
    uint8_t bad_reads;      /* consecutive reads that say "not between the tapes" */
    int8_t side;            /* -1 left on tape, +1 right on tape, 0 none */
    uint32_t side_since_ms; /* when the current side contact began */
} pl_dock_track;

void pl_dock_track_init(pl_dock_track *t);

/* One read of the four cliff signals (left, front-left, front-right, right). Sets the wheel
 * speeds for base speed v (mm/s, > 0) and returns false when the line is lost. */
bool pl_dock_steer(pl_dock_track *t, const uint16_t cliff[4], uint16_t threshold,
                   uint32_t now_ms, int16_t v, int16_t *left, int16_t *right);

#ifdef __cplusplus
}
#endif
#endif
