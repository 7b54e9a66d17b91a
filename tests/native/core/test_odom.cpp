// Odometry: 16-bit encoder wrap in both directions, 32-bit totals that never lose a delta,
// the Create 1 truncation window, pose integration along arcs.
#include <gtest/gtest.h>

#include <cmath>

#include "rig.h"

TEST(OdomCounts, DeltaAcrossWrapBothDirections)
{
    EXPECT_EQ(pl_odom_count_delta(5, 65530), 11);    // forward across 65535 -> 0
    EXPECT_EQ(pl_odom_count_delta(65530, 5), -11);   // backward across 0 -> 65535
    EXPECT_EQ(pl_odom_count_delta(0x8005, 0x7FFB), 10); // across the signed boundary
    EXPECT_EQ(pl_odom_count_delta(0x7FFB, 0x8005), -10);
    EXPECT_EQ(pl_odom_count_delta(1234, 1234), 0);
}

TEST(OdomCounts, TotalsAreThirtyTwoBitAndExact)
{
    pl_odom o;
    pl_odom_init(&o, PL_ODOM_CREATE2, 235.0f);
    uint16_t l = 65000, r = 64000;
    ASSERT_TRUE(pl_odom_update_create2(&o, l, r, false, false)); // reference
    // 40 reads of +3000 counts forward (wraps twice), then 50 of -2500 backward.
    for (int i = 0; i < 40; i++) {
        l = (uint16_t)(l + 3000);
        r = (uint16_t)(r + 3000);
        ASSERT_TRUE(pl_odom_update_create2(&o, l, r, false, false));
    }
    EXPECT_EQ(o.enc_left_total, 120000);
    EXPECT_EQ(o.enc_right_total, 120000);
    for (int i = 0; i < 50; i++) {
        l = (uint16_t)(l - 2500);
        r = (uint16_t)(r - 2500);
        ASSERT_TRUE(pl_odom_update_create2(&o, l, r, false, false));
    }
    EXPECT_EQ(o.enc_left_total, -5000);
    EXPECT_EQ(o.enc_right_total, -5000);
    EXPECT_NEAR(pl_accum_value(&o.distance_mm), -5000 * PL_ODOM_MM_PER_COUNT, 0.05);
    EXPECT_NEAR(pl_accum_value(&o.angle_mrad), 0.0, 0.01);
}

TEST(OdomCounts, ImplausibleJumpIsRejected)
{
    pl_odom o;
    pl_odom_init(&o, PL_ODOM_CREATE2, 235.0f);
    ASSERT_TRUE(pl_odom_update_create2(&o, 100, 100, false, false));
    EXPECT_FALSE(pl_odom_update_create2(&o, 30000, 100, false, false));
    EXPECT_EQ(o.enc_left_total, 0);
    EXPECT_TRUE(pl_odom_update_create2(&o, 110, 100, false, false));
    EXPECT_EQ(o.enc_left_total, 10);
}

TEST(OdomCounts, SpinTurnsByCountDifferenceOverWheelbase)
{
    pl_odom o;
    pl_odom_init(&o, PL_ODOM_CREATE2, 235.0f);
    pl_odom_update_create2(&o, 0, 0, false, false);
    // Left back 1000 counts, right forward 1000: angle = 2*1000*k / 235 rad CCW.
    pl_odom_update_create2(&o, (uint16_t)-1000, 1000, false, false);
    double want = 2000.0 * PL_ODOM_MM_PER_COUNT / 235.0;
    EXPECT_NEAR(pl_accum_value(&o.angle_mrad) / 1000.0, want, 1e-4);
    EXPECT_NEAR(pl_accum_value(&o.distance_mm), 0.0, 1e-4);
}

TEST(OdomTruncation, WindowRule)
{
    EXPECT_FLOAT_EQ(pl_odom_fuse_truncated(3, 3.4f), 3.4f);
    EXPECT_NEAR(pl_odom_fuse_truncated(3, 5.0f), 3.999f, 1e-4);
    EXPECT_FLOAT_EQ(pl_odom_fuse_truncated(3, 1.0f), 3.0f);
    EXPECT_FLOAT_EQ(pl_odom_fuse_truncated(0, 0.7f), 0.7f);
    EXPECT_FLOAT_EQ(pl_odom_fuse_truncated(0, -0.4f), -0.4f);
    EXPECT_NEAR(pl_odom_fuse_truncated(0, 2.0f), 0.999f, 1e-4);
    EXPECT_FLOAT_EQ(pl_odom_fuse_truncated(-2, -2.5f), -2.5f);
    EXPECT_FLOAT_EQ(pl_odom_fuse_truncated(-2, 0.0f), -2.0f);
}

// The 2015 problem: reading every 15 ms at 50 mm/s gives 0 every time. The raw sum is
// exactly what the robot said (0); the fused estimate recovers the motion.
TEST(OdomTruncation, FastReadsAtLowSpeedRawZeroFusedRight)
{
    pl_odom o;
    pl_odom_init(&o, PL_ODOM_CREATE1, 258.0f);
    double truth = 0;
    for (int i = 0; i < 200; i++) { // 3 s of 15 ms reads at 50 mm/s
        double d = 50.0 * 0.015;
        truth += d;
        pl_odom_update_create1(&o, (int16_t)std::trunc(d), 0, (float)d, 0.0f);
    }
    EXPECT_EQ(o.raw_distance_mm, 0);
    EXPECT_NEAR(pl_accum_value(&o.distance_mm), truth, 0.5);
}

TEST(OdomTruncation, ModelErrorIsBoundedByTheReading)
{
    pl_odom o;
    pl_odom_init(&o, PL_ODOM_CREATE1, 258.0f);
    // The model is 10 % fast; the robot's truncated readings keep the estimate within one
    // unit per read of the truth.
    double truth = 0;
    for (int i = 0; i < 25; i++) {
        double d = 40.3;
        truth += d;
        pl_odom_update_create1(&o, (int16_t)std::trunc(d), 0, (float)(d * 1.1), 0.0f);
    }
    EXPECT_EQ(o.raw_distance_mm, 25 * 40);
    EXPECT_LE(std::fabs(pl_accum_value(&o.distance_mm) - truth), 25 * 1.0);
    EXPECT_GE(pl_accum_value(&o.distance_mm), o.raw_distance_mm);
}

TEST(OdomTruncation, RawSumsKeepEveryDeltaIncludingNegative)
{
    pl_odom o;
    pl_odom_init(&o, PL_ODOM_CREATE1, 258.0f);
    for (int i = 0; i < 1000; i++) pl_odom_update_create1(&o, 30000, -300, 30000.3f, -300.4f);
    EXPECT_EQ(o.raw_distance_mm, 30000000);
    EXPECT_EQ(o.raw_angle_deg, -300000);
    // The fused total stays within one unit per read above the raw sum.
    EXPECT_GE(o.distance_mm.whole, 30000000);
    EXPECT_LE(o.distance_mm.whole, 30000000 + 1000);
}

TEST(OdomPose, ArcIntegrationIsExact)
{
    pl_odom o;
    pl_odom_init(&o, PL_ODOM_CREATE2, 235.0f);
    // A quarter circle of radius 500 mm CCW in one step ends at (500, 500), heading pi/2.
    pl_odom_integrate(&o, (float)(M_PI / 2 * 500.0), (float)(M_PI / 2));
    EXPECT_NEAR(o.x_mm, 500.0, 0.05);
    EXPECT_NEAR(o.y_mm, 500.0, 0.05);
    EXPECT_NEAR(o.heading_rad, M_PI / 2, 1e-5);
    // Then straight 100 mm along +y and a full turn in place (heading wraps).
    pl_odom_integrate(&o, 100.0f, 0.0f);
    EXPECT_NEAR(o.y_mm, 600.0, 0.05);
    pl_odom_integrate(&o, 0.0f, (float)(2 * M_PI));
    EXPECT_NEAR(o.heading_rad, M_PI / 2, 1e-4);
    EXPECT_NEAR(o.x_mm, 500.0, 0.05);
}

TEST(OdomPose, HeadingWrapsToMinusPiPi)
{
    EXPECT_NEAR(pl_wrap_pi(3.5f), 3.5 - 2 * M_PI, 1e-5);
    EXPECT_NEAR(pl_wrap_pi(-3.5f), -3.5 + 2 * M_PI, 1e-5);
    EXPECT_NEAR(pl_wrap_pi((float)M_PI), -M_PI, 1e-5);
}

TEST(OdomAccum, FractionsAddUpExactly)
{
    pl_accum a{0, 0};
    for (int i = 0; i < 10; i++) pl_accum_add(&a, 0.3f);
    EXPECT_NEAR(pl_accum_value(&a), 3.0, 1e-4);
    for (int i = 0; i < 10; i++) pl_accum_add(&a, -0.7f);
    EXPECT_NEAR(pl_accum_value(&a), -4.0, 1e-4);
    EXPECT_EQ(pl_accum_round(&a), -4);
}

// In the loop: a Create 2 driving backwards across the encoder wrap still reports the
// right accumulated distance in telemetry.
TEST(OdomInLoop, Create2BackwardAcrossWrap)
{
    Rig rig(2);
    rig.bot.cnt_l = rig.bot.cnt_r = 200; // close to 0: backwards wraps to 65535
    rig.boot();
    uint8_t s = rig.move(-300, 150);
    ASSERT_TRUE(rig.acked(s, PL_MSG_MOVE));
    ASSERT_TRUE(rig.run_until([&] { return rig.has_event(PL_EVENT_MOVE_DONE); }, 6000));
    rig.run(300);
    pl_telemetry_t t;
    ASSERT_TRUE(rig.last_telemetry(&t));
    EXPECT_NEAR(t.distance_mm, rig.bot.travelled, 1.0);
    EXPECT_LT(rig.bot.cnt_l, 0); // really wrapped
    EXPECT_NEAR(t.x_mm, rig.bot.x, 1.5);
}

// The Create's 15 ms sensor tick: a reading covers 13 or 14 whole ticks when the firmware
// queries every 200 ms (13.33 ticks). At 0.9993 deg per tick (a 150 mm/s spin) a 14-tick
// reading is 13 with truth 13.99, while this read's model is 13.32.
TEST(OdomCarry, FollowsTheSummedModelWithinTheWindow)
{
    float carry = 0;
    const float model = 0.9993f * 200.0f / 15.0f;
    // 13 ticks (12.99, read 12): the model is clamped; the sum of the models leads by 0.33.
    EXPECT_NEAR(pl_odom_fuse_carry(12, model, &carry), 12.999f, 1e-4);
    EXPECT_NEAR(carry, model - 12.999f, 1e-4);
    // 14 ticks (13.99, read 13): model + lead, inside [13, 14).
    EXPECT_NEAR(pl_odom_fuse_carry(13, model, &carry), 2 * model - 12.999f, 1e-3);
    EXPECT_NEAR(carry, 0.0f, 1e-3);
    // The plain per-read rule accepts the 13.3 model in the 14-tick window: low.
    EXPECT_NEAR(pl_odom_fuse_truncated(13, model), model, 1e-6);
    // A model far off is still bounded by the reading, and the lead it leaves is capped.
    carry = 0;
    EXPECT_NEAR(pl_odom_fuse_carry(20, model, &carry), 20.0f, 1e-5);
    EXPECT_LE(std::fabs(carry), 1.0f + 0.1f * model + 1e-4f);
    carry = 0;
    EXPECT_NEAR(pl_odom_fuse_carry(-13, -model, &carry), -model, 1e-5);
}

// Many 200 ms reads at random phase against the Create's tick grid, with the robot's
// encoder counts quantised: the fused total stays within a unit or two of the truth at
// every speed.
TEST(OdomCarry, RandomPhaseReadsDoNotDrift)
{
    uint32_t seed = 12345;
    auto rnd = [&seed]() { seed = seed * 1103515245u + 12345u; return (seed >> 8) / 16777216.0; };
    const double per_ticks[] = {0.333, 0.75, 0.9993, 1.333, 3.0};
    const double count = 0.267; // mm (or deg-equivalent) per encoder count
    for (int k = 0; k < 5; k++) {
        const double per_tick = per_ticks[k];
        double t_query = rnd() * 0.015, truth = 0, fused = 0;
        float carry = 0;
        double last = 0;
        for (int i = 0; i < 300; i++) {
            double t_next = t_query + 0.2;
            // what the robot accumulated: whole ticks, whole encoder counts
            double now = std::floor(std::floor(t_next / 0.015) * per_tick / count) * count;
            double d = now - last;
            int16_t r = (int16_t)std::trunc(d);
            float model = (float)(per_tick * 0.2 / 0.015);
            truth += d;
            fused += pl_odom_fuse_carry(r, model, &carry);
            last = now;
            t_query = t_next;
        }
        EXPECT_NEAR(fused, truth, 2.0) << "per tick " << per_tick;
    }
}

TEST(OdomGround, ScaleAndSlipCalibrationApplyToEveryRead)
{
    pl_odom o;
    pl_odom_init(&o, PL_ODOM_CREATE1, 258.0f);
    pl_odom_set_ground(&o, 980000, 1010000, 50000); // 2 % short, 1 % more backwards, 5 % slip at 200
    for (int i = 0; i < 200; i++) pl_odom_ground_step(&o, 200.0f, 200.0f, 0.001f);
    pl_odom_ground_query(&o);
    EXPECT_NEAR(o.q_factor, 0.98 * 0.95, 1e-4);
    pl_odom_update_create1(&o, 40, 0, 40.5f, 0.0f);
    EXPECT_NEAR(pl_accum_value(&o.distance_mm), 40.5 * 0.98 * 0.95, 1e-3);
    // Below the slip onset (80 mm/s) only the scale (and, for the backward wheel, the reverse
    // factor) acts; a turn's angle is scaled the same way.
    for (int i = 0; i < 200; i++) pl_odom_ground_step(&o, -60.0f, 60.0f, 0.001f);
    pl_odom_ground_query(&o);
    EXPECT_NEAR(o.q_factor, 0.98 * 1.005, 1e-5);
    for (int i = 0; i < 200; i++) pl_odom_ground_step(&o, -50.0f, -50.0f, 0.001f);
    pl_odom_ground_query(&o);
    EXPECT_NEAR(o.q_factor, 0.98 * 1.01, 1e-5);
    // Default params: nothing changes.
    pl_odom_set_ground(&o, 1000000, 1000000, 0);
    for (int i = 0; i < 200; i++) pl_odom_ground_step(&o, 200.0f, 200.0f, 0.001f);
    pl_odom_ground_query(&o);
    EXPECT_FLOAT_EQ(o.q_factor, 1.0f);
}
