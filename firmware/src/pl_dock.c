/* pl_dock — cliff-sensor line following (see pl_dock.h). */
#include "pl_dock.h"

#include <string.h>

void pl_dock_track_init(pl_dock_track *t)
{
    memset(t, 0, sizeof *t);
}

bool pl_dock_steer(pl_dock_track *t, const uint16_t cliff[4], uint16_t threshold,
                   uint32_t now_ms, int16_t v, int16_t *left, int16_t *right)
{
    bool l_tape = cliff[0] < threshold;
    bool fl_tape = cliff[1] < threshold;
    bool fr_tape = cliff[2] < threshold;
    bool r_tape = cliff[3] < threshold;
    int16_t dv = (int16_t)((int32_t)v * PL_DOCK_STEER_NUM / PL_DOCK_STEER_DEN);
    int8_t side = 0;

    if ((l_tape && r_tape) || fl_tape || fr_tape) {
        if (t->bad_reads < 255u) t->bad_reads++;
    } else {
        t->bad_reads = 0;
    }
    if (l_tape && !r_tape) side = -1;
    if (r_tape && !l_tape) side = +1;
    if (side != t->side) {
        t->side = side;
        t->side_since_ms = now_ms;
    }

    if (side < 0) { /* drifted left: steer right */
        *left = (int16_t)(v + dv);
        *right = (int16_t)(v - dv);
    } else if (side > 0) { /* drifted right: steer left */
        *left = (int16_t)(v - dv);
        *right = (int16_t)(v + dv);
    } else {
        *left = v;
        *right = v;
    }
    if (t->bad_reads >= PL_DOCK_LOST_READS) return false;
    if (side != 0 && (int32_t)(now_ms - t->side_since_ms) >= (int32_t)PL_DOCK_STUCK_MS)
        return false;
    return true;
}
