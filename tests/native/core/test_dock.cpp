// Docking state machine: line following on the two tapes, DOCKED on the bumper, the
// failure paths (timeout, max distance, lost line, wheel drop, STOP), undocking, and the
// fast dock polling.
#include <gtest/gtest.h>

#include <cmath>

#include "rig.h"

namespace {

// A dock lane along +x from the robot's start: tapes at y = +-160, end stop 615 mm ahead.
Rig *lane(Rig &rig, double heading_deg, double y0 = 0)
{
    rig.bot.tapes = true;
    rig.bot.end_stop = true;
    rig.bot.th = heading_deg * M_PI / 180.0;
    rig.bot.y = y0;
    return &rig;
}

} // namespace

TEST(Dock, FollowsTheTapesAndDocksOnTheBumper)
{
    for (int model : {1, 2}) {
        Rig rig(model);
        lane(rig, 4.0, 5.0); // slightly crooked start: must correct on the tapes
        rig.boot();
        uint8_t s = rig.dock();
        ASSERT_TRUE(rig.acked(s, PL_MSG_DOCK));
        rig.run(5);
        EXPECT_EQ(rig.bot.mode, 3) << "docking runs in Full mode";
        ASSERT_TRUE(rig.run_until([&] { return rig.has_event(PL_EVENT_DOCKED) ||
                                               rig.has_event(PL_EVENT_DOCK_FAILED); }, 20000));
        auto ev = rig.events(PL_EVENT_DOCKED);
        ASSERT_EQ(ev.size(), 1u) << "model " << model;
        EXPECT_EQ(ev[0].ref_seq, s);
        EXPECT_NEAR(ev[0].detail, rig.bot.travelled, 10.0);
        EXPECT_NEAR(rig.bot.x + 165.0, 615.0, 6.0);
        EXPECT_LT(std::fabs(rig.bot.y), 25.0);
        EXPECT_EQ(pl_core_state(&rig.core), PL_FW_STATE_DOCKED);
        rig.run(50);
        EXPECT_EQ(rig.bot.vl, 0);
        EXPECT_EQ(rig.bot.vr, 0);
        EXPECT_EQ(rig.bot.mode, 3); // stays in Full while docked (charger)
    }
}

TEST(Dock, PollsOnlyWhatItNeedsFasterThan200msNotFasterThan15ms)
{
    Rig rig(1);
    lane(rig, 0.0);
    rig.boot();
    size_t q0 = rig.bot.query_times.size();
    rig.dock();
    ASSERT_TRUE(rig.run_until([&] { return rig.has_event(PL_EVENT_DOCKED); }, 20000));
    size_t small = 0;
    for (size_t i = q0 + 1; i < rig.bot.query_times.size(); i++) {
        uint32_t gap = rig.bot.query_times[i] - rig.bot.query_times[i - 1];
        EXPECT_GE(gap, 15u);
        EXPECT_LE(gap, 200u);
        if (rig.bot.queries[i].size() <= 7) small++;
    }
    EXPECT_GT(small, 20u); // mostly the short dock query (bumps, odometry, cliffs)
}

TEST(Dock, TimeoutFails)
{
    Rig rig(1);
    lane(rig, 0.0);
    rig.bot.end_stop = false;
    rig.boot();
    uint8_t s = rig.dock(50, 3000, 2000);
    ASSERT_TRUE(rig.run_until([&] { return rig.has_event(PL_EVENT_DOCK_FAILED); }, 5000));
    auto ev = rig.events(PL_EVENT_DOCK_FAILED);
    EXPECT_EQ(ev[0].detail, PL_DOCK_FAIL_TIMEOUT);
    EXPECT_EQ(ev[0].ref_seq, s);
    rig.run(300);
    EXPECT_EQ(rig.bot.vl, 0);
    EXPECT_EQ(rig.bot.mode, 2); // back to Safe
    EXPECT_EQ(pl_core_state(&rig.core), PL_FW_STATE_IDLE);
}

TEST(Dock, MaxDistanceFails)
{
    Rig rig(2);
    lane(rig, 0.0);
    rig.bot.end_stop = false;
    rig.boot();
    rig.dock(150, 400, 30000);
    ASSERT_TRUE(rig.run_until([&] { return rig.has_event(PL_EVENT_DOCK_FAILED); }, 10000));
    EXPECT_EQ(rig.events(PL_EVENT_DOCK_FAILED)[0].detail, PL_DOCK_FAIL_MAX_DISTANCE);
    EXPECT_NEAR(rig.bot.travelled, 400.0, 10.0);
}

TEST(Dock, LostLineFails)
{
    Rig rig(1);
    lane(rig, 30.0); // far too crooked: crosses the tape with a front sensor
    rig.boot();
    rig.dock();
    ASSERT_TRUE(rig.run_until([&] { return rig.has_event(PL_EVENT_DOCK_FAILED) ||
                                           rig.has_event(PL_EVENT_DOCKED); }, 20000));
    ASSERT_TRUE(rig.has_event(PL_EVENT_DOCK_FAILED));
    EXPECT_EQ(rig.events(PL_EVENT_DOCK_FAILED)[0].detail, PL_DOCK_FAIL_LOST_LINE);
}

TEST(Dock, WheelDropFailsAndFaults)
{
    Rig rig(1);
    lane(rig, 0.0);
    rig.boot();
    uint8_t s = rig.dock();
    rig.run(500);
    rig.bot.drops = PL_OI_DROP_LEFT;
    ASSERT_TRUE(rig.run_until([&] { return rig.has_event(PL_EVENT_WHEEL_DROP); }, 500));
    EXPECT_EQ(rig.events(PL_EVENT_DOCK_FAILED)[0].detail, PL_DOCK_FAIL_WHEEL_DROP);
    EXPECT_EQ(rig.events(PL_EVENT_WHEEL_DROP)[0].ref_seq, s);
    EXPECT_EQ(pl_core_state(&rig.core), PL_FW_STATE_FAULT);
    rig.run(5);
    EXPECT_EQ(rig.bot.vl, 0);
    // Wheel back on the floor, STOP clears the fault and Safe mode returns.
    rig.bot.drops = 0;
    rig.run(300);
    rig.stop();
    rig.run(300);
    EXPECT_EQ(pl_core_state(&rig.core), PL_FW_STATE_IDLE);
    EXPECT_EQ(rig.bot.mode, 2);
}

TEST(Dock, StopCommandFailsTheDock)
{
    Rig rig(1);
    lane(rig, 0.0);
    rig.boot();
    rig.dock();
    rig.run(400);
    rig.stop();
    EXPECT_EQ(rig.events(PL_EVENT_DOCK_FAILED)[0].detail, PL_DOCK_FAIL_STOPPED);
    EXPECT_EQ(pl_core_state(&rig.core), PL_FW_STATE_IDLE);
}

TEST(Dock, UndockReversesTheSetDistance)
{
    Rig rig(2);
    lane(rig, 0.0);
    rig.boot();
    int err = 0;
    uint8_t s = rig.undock();
    EXPECT_FALSE(rig.acked(s, PL_MSG_UNDOCK, &err)); // not docked yet
    EXPECT_EQ(err, PL_ERROR_BAD_STATE);
    rig.dock();
    ASSERT_TRUE(rig.run_until([&] { return rig.has_event(PL_EVENT_DOCKED); }, 20000));
    s = rig.move(100, 100);
    EXPECT_FALSE(rig.acked(s, PL_MSG_MOVE, &err)); // docked: undock first
    EXPECT_EQ(err, PL_ERROR_BAD_STATE);
    double x0 = rig.bot.x;
    s = rig.undock(400, 100);
    ASSERT_TRUE(rig.acked(s, PL_MSG_UNDOCK));
    ASSERT_TRUE(rig.run_until([&] { return rig.has_event(PL_EVENT_UNDOCKED); }, 20000));
    auto ev = rig.events(PL_EVENT_UNDOCKED);
    EXPECT_EQ(ev[0].ref_seq, s);
    EXPECT_NEAR(x0 - rig.bot.x, 400.0, 2.0);
    EXPECT_NEAR(ev[0].detail, 400, 3);
    rig.run(300);
    EXPECT_EQ(rig.bot.mode, 2); // Safe again
    EXPECT_EQ(pl_core_state(&rig.core), PL_FW_STATE_IDLE);
    EXPECT_FALSE(rig.has_event(PL_EVENT_BUMP)); // the bumper pressed at the start is ignored
}

TEST(Dock, UndockFromIdleAgainstTheEndStop)
{
    // Booted on a charger (never docked since boot): the bumper pressed against the end
    // stop is the evidence UNDOCK needs; the firmware backs out as from DOCKED.
    for (int model : {1, 2}) {
        Rig rig(model);
        lane(rig, 0.0);
        rig.bot.x = 615.0 - 165.0 + 1.0;
        rig.boot();
        rig.run(300); // a sensor poll has seen the bumper
        ASSERT_EQ(pl_core_state(&rig.core), PL_FW_STATE_IDLE);
        double x0 = rig.bot.x;
        uint8_t s = rig.undock(300, 100);
        ASSERT_TRUE(rig.acked(s, PL_MSG_UNDOCK)) << "model " << model;
        ASSERT_TRUE(rig.run_until([&] { return rig.has_event(PL_EVENT_UNDOCKED); }, 20000));
        EXPECT_NEAR(x0 - rig.bot.x, 300.0, 3.0);
        EXPECT_FALSE(rig.has_event(PL_EVENT_BUMP));
        rig.run(300);
        EXPECT_EQ(pl_core_state(&rig.core), PL_FW_STATE_IDLE);
        // Out of the lane and off the end stop, UNDOCK is refused again.
        int err = 0;
        s = rig.undock(300, 100);
        EXPECT_FALSE(rig.acked(s, PL_MSG_UNDOCK, &err));
        EXPECT_EQ(err, PL_ERROR_BAD_STATE);
    }
}

TEST(DockSteer, SteersAwayFromTheSensorOnTape)
{
    pl_dock_track t;
    pl_dock_track_init(&t);
    int16_t l, r;
    uint16_t none[4] = {2000, 2000, 2000, 2000};
    uint16_t left[4] = {100, 2000, 2000, 2000};
    uint16_t right[4] = {2000, 2000, 2000, 100};
    EXPECT_TRUE(pl_dock_steer(&t, none, 600, 0, 100, &l, &r));
    EXPECT_EQ(l, 100);
    EXPECT_EQ(r, 100);
    EXPECT_TRUE(pl_dock_steer(&t, left, 600, 30, 100, &l, &r));
    EXPECT_GT(l, r); // turn right
    EXPECT_TRUE(pl_dock_steer(&t, right, 600, 60, 100, &l, &r));
    EXPECT_LT(l, r); // turn left
}

TEST(DockSteer, LostLineAfterConsecutiveBadReadsOrStuckSide)
{
    pl_dock_track t;
    pl_dock_track_init(&t);
    int16_t l, r;
    uint16_t both[4] = {100, 2000, 2000, 100};
    for (unsigned i = 0; i + 1 < PL_DOCK_LOST_READS; i++)
        EXPECT_TRUE(pl_dock_steer(&t, both, 600, i * 30, 100, &l, &r));
    EXPECT_FALSE(pl_dock_steer(&t, both, 600, 500, 100, &l, &r));
    pl_dock_track_init(&t);
    uint16_t left[4] = {100, 2000, 2000, 2000};
    EXPECT_TRUE(pl_dock_steer(&t, left, 600, 0, 100, &l, &r));
    EXPECT_TRUE(pl_dock_steer(&t, left, 600, PL_DOCK_STUCK_MS - 1, 100, &l, &r));
    EXPECT_FALSE(pl_dock_steer(&t, left, 600, PL_DOCK_STUCK_MS, 100, &l, &r));
}
