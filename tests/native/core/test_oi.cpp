// OI command encoding and reply parsing against byte sequences from the OI manuals, and
// resynchronisation of the whole core after garbage / boot text on the OI line.
#include <gtest/gtest.h>

#include <cstring>
#include <string>

#include "rig.h"

TEST(OiCommands, DriveDirectIsRightThenLeftBigEndian)
{
    uint8_t b[5];
    // -200 = 0xFF38 and 500 = 0x01F4, the values of the manual's drive example.
    ASSERT_EQ(pl_oi_cmd_drive_direct(b, -200, 500, 500), 5u);
    const uint8_t want[5] = {145, 255, 56, 1, 244};
    EXPECT_EQ(0, memcmp(b, want, 5));
}

TEST(OiCommands, DriveDirectClampsToLimitAndTo500)
{
    uint8_t b[5];
    pl_oi_cmd_drive_direct(b, 600, -900, 200);
    EXPECT_EQ((int16_t)((b[1] << 8) | b[2]), 200);
    EXPECT_EQ((int16_t)((b[3] << 8) | b[4]), -200);
    pl_oi_cmd_drive_direct(b, 32767, -32768, 30000);
    EXPECT_EQ((int16_t)((b[1] << 8) | b[2]), 500);
    EXPECT_EQ((int16_t)((b[3] << 8) | b[4]), -500);
}

TEST(OiCommands, QueryListMatchesManualExample)
{
    // Create manual: cliff left (9) and virtual wall (13): [149] [2] [9] [13]
    uint8_t ids[2] = {9, 13}, b[8];
    ASSERT_EQ(pl_oi_cmd_query(b, ids, 2), 4u);
    const uint8_t want[4] = {149, 2, 9, 13};
    EXPECT_EQ(0, memcmp(b, want, 4));
    uint8_t one = 7;
    ASSERT_EQ(pl_oi_cmd_query(b, &one, 1), 2u);
    EXPECT_EQ(b[0], 142);
    EXPECT_EQ(b[1], 7);
    uint8_t bad = 99;
    EXPECT_EQ(pl_oi_cmd_query(b, &bad, 1), 0u);
}

TEST(OiCommands, PacketSizesFromTheManual)
{
    EXPECT_EQ(pl_oi_packet_size(7), 1);
    EXPECT_EQ(pl_oi_packet_size(19), 2);
    EXPECT_EQ(pl_oi_packet_size(20), 2);
    EXPECT_EQ(pl_oi_packet_size(21), 1);
    EXPECT_EQ(pl_oi_packet_size(22), 2);
    EXPECT_EQ(pl_oi_packet_size(24), 1);
    EXPECT_EQ(pl_oi_packet_size(28), 2);
    EXPECT_EQ(pl_oi_packet_size(35), 1);
    EXPECT_EQ(pl_oi_packet_size(43), 2);
    EXPECT_EQ(pl_oi_packet_size(0), 0); // groups are not used
    EXPECT_EQ(pl_oi_packet_size(45), 0);
}

TEST(OiDecode, SignedBigEndianValues)
{
    // distance -200 (FF 38), angle +90 (00 5A), voltage 15200 mV, current -600 mA,
    // temperature -5 C, mode Full.
    uint8_t ids[] = {19, 20, 22, 23, 24, 35};
    uint8_t data[] = {0xFF, 0x38, 0x00, 0x5A, 0x3B, 0x60, 0xFD, 0xA8, 0xFB, 3};
    pl_oi_sensors s{};
    ASSERT_TRUE(pl_oi_decode(ids, 6, data, sizeof data, &s));
    EXPECT_EQ(s.distance_mm, -200);
    EXPECT_EQ(s.angle_deg, 90);
    EXPECT_EQ(s.voltage_mv, 15200);
    EXPECT_EQ(s.current_ma, -600);
    EXPECT_EQ(s.temperature_c, -5);
    EXPECT_EQ(s.oi_mode, 3);
    EXPECT_TRUE(s.have & (1u << PL_OI_F_DISTANCE));
    EXPECT_FALSE(s.have & (1u << PL_OI_F_CHARGE));
}

TEST(OiDecode, EncoderCountsAreRaw16Bit)
{
    uint8_t ids[] = {43, 44};
    uint8_t data[] = {0xFF, 0xFE, 0x7F, 0xFF};
    pl_oi_sensors s{};
    ASSERT_TRUE(pl_oi_decode(ids, 2, data, 4, &s));
    EXPECT_EQ(s.enc_left, 0xFFFE);
    EXPECT_EQ(s.enc_right, 0x7FFF);
}

TEST(OiDecode, ImplausibleValuesRejectWholeReplyAndLeaveStateUnchanged)
{
    pl_oi_sensors s{};
    s.oi_mode = 2;
    uint8_t ids[] = {7, 35};
    uint8_t bad_mode[] = {0, 9};
    EXPECT_FALSE(pl_oi_decode(ids, 2, bad_mode, 2, &s));
    EXPECT_EQ(s.oi_mode, 2);
    uint8_t bad_bumps[] = {0xE0, 2};
    EXPECT_FALSE(pl_oi_decode(ids, 2, bad_bumps, 2, &s));
    uint8_t cl[] = {28};
    uint8_t bad_cliff[] = {0x10, 0x00}; // 4096 > 4095
    EXPECT_FALSE(pl_oi_decode(cl, 1, bad_cliff, 2, &s));
    uint8_t ok[] = {0x0F, 0xFF};
    EXPECT_TRUE(pl_oi_decode(cl, 1, ok, 2, &s));
    EXPECT_EQ(s.cliff[0], 4095);
    // Wrong length.
    EXPECT_FALSE(pl_oi_decode(cl, 1, ok, 1, &s));
}

TEST(OiParser, CompleteAfterSettle)
{
    pl_oi_parser p;
    pl_oi_parser_init(&p);
    uint8_t ids[] = {7, 19};
    ASSERT_TRUE(pl_oi_parser_begin(&p, ids, 2, 100, 30));
    EXPECT_EQ(pl_oi_parser_push(&p, 0x01, 101), PL_OI_PENDING);
    EXPECT_EQ(pl_oi_parser_push(&p, 0x00, 101), PL_OI_PENDING);
    EXPECT_EQ(pl_oi_parser_push(&p, 0x05, 101), PL_OI_COMPLETE);
    EXPECT_EQ(pl_oi_parser_poll(&p, 102, 2), PL_OI_PENDING); // settling
    EXPECT_EQ(pl_oi_parser_poll(&p, 103, 2), PL_OI_COMPLETE);
    pl_oi_sensors s{};
    EXPECT_EQ(pl_oi_parser_take(&p, &s), PL_OI_COMPLETE);
    EXPECT_EQ(s.bumps_drops, 1);
    EXPECT_EQ(s.distance_mm, 5);
    EXPECT_EQ(pl_oi_parser_poll(&p, 104, 2), PL_OI_IDLE);
}

TEST(OiParser, ShortReplyTimesOut)
{
    pl_oi_parser p;
    pl_oi_parser_init(&p);
    uint8_t ids[] = {22};
    ASSERT_TRUE(pl_oi_parser_begin(&p, ids, 1, 0, 30));
    pl_oi_parser_push(&p, 0x3B, 1);
    EXPECT_EQ(pl_oi_parser_poll(&p, 29, 2), PL_OI_PENDING);
    EXPECT_EQ(pl_oi_parser_poll(&p, 30, 2), PL_OI_ERR_TIMEOUT);
    EXPECT_EQ(pl_oi_parser_poll(&p, 31, 2), PL_OI_IDLE);
}

TEST(OiParser, LongReplyIsRejected)
{
    pl_oi_parser p;
    pl_oi_parser_init(&p);
    uint8_t ids[] = {35};
    ASSERT_TRUE(pl_oi_parser_begin(&p, ids, 1, 0, 30));
    EXPECT_EQ(pl_oi_parser_push(&p, 2, 1), PL_OI_COMPLETE);
    EXPECT_EQ(pl_oi_parser_push(&p, 2, 1), PL_OI_ERR_LONG);
    EXPECT_EQ(pl_oi_parser_poll(&p, 5, 2), PL_OI_ERR_LONG);
}

TEST(OiParser, StrayBytesAndQuietLine)
{
    pl_oi_parser p;
    pl_oi_parser_init(&p);
    EXPECT_EQ(pl_oi_parser_push(&p, 'r', 10), PL_OI_ERR_STRAY);
    EXPECT_FALSE(pl_oi_parser_line_quiet(&p, 20, 20));
    EXPECT_TRUE(pl_oi_parser_line_quiet(&p, 30, 20));
}

// Boot banner text of the Create 2 on the OI line while the firmware polls: the core
// counts errors, waits for a quiet line, resynchronises and keeps producing telemetry.
TEST(OiResync, SurvivesBootBannerAndGarbage)
{
    Rig rig(2);
    rig.boot();
    ASSERT_EQ(pl_core_state(&rig.core), PL_FW_STATE_IDLE);
    const std::string banner =
        "bl-start\r\nSTR730\r\nbootloader id: #x47186549 82ECCFFF\r\n"
        "r3_robot/tags/release-3.3.0:5993 CLEAN\r\n2015-03-16-1549-L   \r\n";
    size_t telem_before = rig.count(PL_MSG_TELEMETRY);
    uint16_t err_before = rig.core.oi_errors;
    // Deliver the banner one byte per ms, interleaved with the firmware's own polling.
    size_t i = 0;
    rig.on_tick = [&](Rig &r) {
        if (i < banner.size()) pl_core_oi_rx(&r.core, (uint8_t)banner[i++], r.now);
    };
    rig.run(1500);
    EXPECT_GT(rig.core.oi_errors, err_before);
    // Then garbage bursts in the middle of replies.
    int k = 0;
    rig.on_tick = [&](Rig &r) {
        if (++k % 97 == 0) pl_core_oi_rx(&r.core, 0xAA, r.now);
    };
    rig.run(1000);
    rig.on_tick = nullptr;
    size_t telem_mid = rig.count(PL_MSG_TELEMETRY);
    rig.run(1000);
    // Clean line again: a telemetry frame every 200 ms, state back to IDLE, no OI fault
    // left standing.
    EXPECT_GE(rig.count(PL_MSG_TELEMETRY) - telem_mid, 4u);
    EXPECT_GT(telem_mid, telem_before);
    EXPECT_EQ(pl_core_state(&rig.core), PL_FW_STATE_IDLE);
    pl_telemetry_t t;
    ASSERT_TRUE(rig.last_telemetry(&t));
    EXPECT_EQ(t.oi_errors, rig.core.oi_errors);
    EXPECT_EQ(t.battery_mv, 15200);
    EXPECT_EQ(t.oi_mode, 2);
}

TEST(OiResync, CorruptedReplyValuesAreNotUsed)
{
    Rig rig(1);
    rig.boot();
    pl_telemetry_t t;
    // The fake robot answers one query with an impossible charging state.
    rig.bot.charging = 9;
    rig.run(250);
    EXPECT_GE(rig.core.oi_errors, 1);
    ASSERT_TRUE(rig.last_telemetry(&t));
    EXPECT_EQ(t.charging_state, 0); // previous good value kept
    rig.bot.charging = 2;
    rig.run(250);
    ASSERT_TRUE(rig.last_telemetry(&t));
    EXPECT_EQ(t.charging_state, 2);
}

TEST(OiResync, SilentRobotIsAnOiFaultAndRecovers)
{
    Rig rig(1);
    rig.boot();
    rig.bot.respond = false;
    rig.run(2000);
    EXPECT_TRUE(rig.has_event(PL_EVENT_OI_FAULT));
    EXPECT_EQ(rig.events(PL_EVENT_OI_FAULT).size(), 1u); // reported once
    EXPECT_EQ(pl_core_state(&rig.core), PL_FW_STATE_INIT);
    int err = 0;
    uint8_t s = rig.move(100, 100);
    EXPECT_FALSE(rig.acked(s, PL_MSG_MOVE, &err));
    EXPECT_EQ(err, PL_ERROR_OI_NOT_READY);
    rig.bot.respond = true;
    rig.run(2000);
    EXPECT_EQ(pl_core_state(&rig.core), PL_FW_STATE_IDLE);
    EXPECT_EQ(rig.bot.mode, 2); // the start sequence was sent again
}
