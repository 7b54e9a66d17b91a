// Signed frames (protocol/SPEC.md "Signed frames"): with a key the firmware runs only
// frames signed with it, newer than the last it accepted; it signs what it sends; the
// timestamps survive a reboot through the persisted high-water mark. Ground truth is the
// fake Create's travelled distance.
#include <gtest/gtest.h>

#include "pl_eeprom.h"
#include "rig.h"

namespace {

const uint8_t KEY[PL_KEY_LEN] = {1,  2,  3,  4,  5,  6,  7,  8,  9,  10, 11, 12, 13, 14, 15, 16,
                                 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32};

int nack_of(const Rig &rig, uint8_t seq, uint8_t id)
{
    int err = 0;
    if (rig.acked(seq, id, &err)) return 0;
    return err;
}

} // namespace

TEST(Sign, SignedSessionWorksAndRobotFramesAreSigned)
{
    Rig rig(2, 7, KEY);
    rig.boot();
    pl_info_t info;
    ASSERT_EQ(rig.frames.back().msg_id, PL_MSG_INFO);
    ASSERT_EQ(pl_unpack_info(rig.frames.back().payload, rig.frames.back().len, &info), PL_OK);
    EXPECT_EQ(info.keyed, 1);
    uint8_t s = rig.move(200, 150);
    EXPECT_TRUE(rig.acked(s, PL_MSG_MOVE));
    EXPECT_TRUE(rig.run_until([&] { return rig.has_event(PL_EVENT_MOVE_DONE); }, 5000));
    EXPECT_NEAR(rig.bot.travelled, 200.0, 5.0);
    // Everything the robot sent verifies under its key as an AGV frame, timestamps rising.
    uint8_t prev[PL_TS_LEN] = {0};
    for (const auto &f : rig.frames) {
        EXPECT_TRUE(pl_sign_check(&rig.host_key, &f, PL_LINK_AGV)) << (int)f.msg_id;
        EXPECT_GT(pl_ts_cmp(f.trailer.timestamp, prev), 0);
        std::copy(f.trailer.timestamp, f.trailer.timestamp + PL_TS_LEN, prev);
    }
    // ... and not as a host frame: a robot frame can never be reflected as a command.
    EXPECT_FALSE(pl_sign_check(&rig.host_key, &rig.frames.back(), PL_LINK_HOST));
}

TEST(Sign, UnsignedMotionDockingAndParamsAreRefused)
{
    Rig rig(2, 7, KEY);
    rig.boot();
    rig.sign = false;
    uint8_t m = rig.move(300, 150);
    uint8_t d = rig.drive(100, 100, 1000);
    uint8_t k = rig.dock();
    uint8_t p = rig.set_param(PL_PARAM_SPEED_CAP_MM_S, 500);
    uint8_t w = rig.set_param(PL_PARAM_WATCHDOG_MS, 10000);
    EXPECT_EQ(nack_of(rig, m, PL_MSG_MOVE), PL_ERROR_UNSIGNED);
    EXPECT_EQ(nack_of(rig, d, PL_MSG_DRIVE), PL_ERROR_UNSIGNED);
    EXPECT_EQ(nack_of(rig, k, PL_MSG_DOCK), PL_ERROR_UNSIGNED);
    EXPECT_EQ(nack_of(rig, p, PL_MSG_SET_PARAM), PL_ERROR_UNSIGNED);
    EXPECT_EQ(nack_of(rig, w, PL_MSG_SET_PARAM), PL_ERROR_UNSIGNED);
    rig.run(2000);
    EXPECT_NEAR(rig.bot.travelled, 0.0, 0.01);
    EXPECT_EQ(pl_core_param(&rig.core, PL_PARAM_SPEED_CAP_MM_S), 200);
    EXPECT_EQ(pl_core_param(&rig.core, PL_PARAM_WATCHDOG_MS), 250);
}

TEST(Sign, ForgedFramesMoveNothing)
{
    const uint8_t other[PL_KEY_LEN] = {9};
    Rig rig(2, 7, KEY);
    rig.boot();
    pl_hmac_key_init(&rig.host_key, other, PL_KEY_LEN); // the attacker's guess
    uint8_t m = rig.move(300, 150);
    EXPECT_EQ(nack_of(rig, m, PL_MSG_MOVE), PL_ERROR_BAD_SIGNATURE);
    // The right key, but a frame claiming to come from the robot's side (a reflection).
    pl_hmac_key_init(&rig.host_key, KEY, PL_KEY_LEN);
    rig.host_link = PL_LINK_AGV;
    m = rig.move(300, 150);
    EXPECT_EQ(nack_of(rig, m, PL_MSG_MOVE), PL_ERROR_BAD_SIGNATURE);
    // A good frame with one payload bit flipped (and the CRC fixed up).
    rig.host_link = PL_LINK_HOST;
    pl_move_t mv{300, 150, 0};
    uint8_t pay[PL_MOVE_MAX_LEN];
    uint8_t n = pl_pack_move(&mv, pay);
    pl_frame f{};
    f.major = PL_PROTO_MAJOR;
    f.minor = PL_PROTO_MINOR;
    f.msg_id = PL_MSG_MOVE;
    f.seq = 99;
    f.len = n;
    std::copy(pay, pay + n, f.payload);
    f.trailer.session = rig.session;
    f.trailer.flags = PL_FLAG_SIGNED;
    f.trailer.link_id = PL_LINK_HOST;
    pl_ts_inc(rig.host_ts);
    std::copy(rig.host_ts, rig.host_ts + PL_TS_LEN, f.trailer.timestamp);
    pl_sign_mac(&rig.host_key, &f, f.trailer.mac);
    pay[0] ^= 0x40; // 300 mm -> 364 mm
    uint8_t enc[PL_MAX_ENCODED];
    size_t len = pl_frame_encode(PL_MSG_MOVE, 99, pay, n, &f.trailer, enc, sizeof enc);
    rig.feed(std::vector<uint8_t>(enc, enc + len));
    EXPECT_EQ(nack_of(rig, 99, PL_MSG_MOVE), PL_ERROR_BAD_SIGNATURE);
    rig.run(2000);
    EXPECT_NEAR(rig.bot.travelled, 0.0, 0.01);
}

TEST(Sign, ReplayedFramesMoveNothing)
{
    Rig rig(2, 7, KEY);
    rig.boot();
    uint8_t s = rig.move(200, 150);
    std::vector<uint8_t> recorded = rig.last_sent;
    ASSERT_TRUE(rig.run_until([&] { return rig.has_event(PL_EVENT_MOVE_DONE); }, 5000));
    rig.run(500); // the wheels coast to a stand
    double after = rig.bot.travelled;
    EXPECT_NEAR(after, 200.0, 5.0);
    for (int i = 0; i < 4; i++) rig.send(PL_MSG_PING, nullptr, 0);
    size_t before = rig.frames.size();
    rig.feed(recorded); // the same 31 bytes again
    ASSERT_GT(rig.frames.size(), before);
    pl_nack_t nack;
    ASSERT_EQ(rig.frames.back().msg_id, PL_MSG_NACK);
    pl_unpack_nack(rig.frames.back().payload, rig.frames.back().len, &nack);
    EXPECT_EQ(nack.ack_seq, s);
    EXPECT_EQ(nack.error, PL_ERROR_REPLAYED);
    rig.run(2000);
    EXPECT_NEAR(rig.bot.travelled, after, 0.01);
}

TEST(Sign, UnsignedOrReplayedHelloOpensNoSession)
{
    Rig rig(2, 7, KEY);
    rig.boot();
    uint16_t mine = rig.session;
    std::vector<uint8_t> my_hello;
    rig.sign = false;
    uint16_t before = rig.session;
    rig.hello(); // unsigned
    EXPECT_EQ(rig.frames.back().msg_id, PL_MSG_NACK);
    EXPECT_EQ(rig.session, before);
    rig.sign = true;
    rig.hello();
    uint16_t second = rig.session;
    ASSERT_NE(second, mine);
    my_hello = rig.last_sent;
    uint8_t s = rig.move(200, 150);
    EXPECT_TRUE(rig.acked(s, PL_MSG_MOVE));
    rig.feed(my_hello); // the same HELLO again: refused, the session and the move go on
    pl_nack_t nack;
    ASSERT_EQ(rig.frames.back().msg_id, PL_MSG_NACK);
    pl_unpack_nack(rig.frames.back().payload, rig.frames.back().len, &nack);
    EXPECT_EQ(nack.error, PL_ERROR_REPLAYED);
    EXPECT_TRUE(rig.run_until([&] { return rig.has_event(PL_EVENT_MOVE_DONE); }, 5000));
    EXPECT_FALSE(rig.has_event(PL_EVENT_STOPPED));
}

TEST(Sign, UnsignedStopStillStops)
{
    Rig rig(2, 7, KEY);
    rig.boot();
    rig.move(1000, 150);
    rig.run(500);
    rig.sign = false;
    uint8_t s = rig.stop();
    EXPECT_TRUE(rig.acked(s, PL_MSG_STOP));
    EXPECT_TRUE(rig.has_event(PL_EVENT_STOPPED));
    EXPECT_EQ(pl_core_state(&rig.core), PL_FW_STATE_IDLE);
}

TEST(Sign, UnsignedPingsDoNotFeedTheWatchdog)
{
    Rig rig(2, 7, KEY);
    rig.boot();
    rig.move(2000, 150);
    rig.sign = false; // the rig's auto pings are now unsigned
    EXPECT_TRUE(rig.run_until([&] { return rig.has_event(PL_EVENT_WATCHDOG_STOP); }, 600));
}

TEST(Sign, TimestampsSurviveAReboot)
{
    uint8_t ee[PL_EE_LEN];
    std::fill(ee, ee + PL_EE_LEN, 0xFF);
    std::vector<uint8_t> recorded;
    uint8_t last_robot_ts[PL_TS_LEN];
    {
        Rig rig(2, 7, KEY);
        uint8_t mark[PL_TS_LEN];
        // The first frame signed (BOOT) steps the mark at once: the board stores it.
        ASSERT_TRUE(pl_core_take_ts_mark(&rig.core, mark));
        pl_eeprom_put_mark(ee, mark);
        EXPECT_FALSE(pl_core_take_ts_mark(&rig.core, mark)); // only once per block
        rig.boot();
        rig.move(200, 150);
        recorded = rig.last_sent;
        ASSERT_TRUE(rig.run_until([&] { return rig.has_event(PL_EVENT_MOVE_DONE); }, 5000));
        const uint8_t *t = rig.frames.back().trailer.timestamp;
        std::copy(t, t + PL_TS_LEN, last_robot_ts);
        if (pl_core_take_ts_mark(&rig.core, mark)) pl_eeprom_put_mark(ee, mark);
    }
    // Reboot: the board reads the mark back from EEPROM.
    pl_core_config cfg{};
    uint8_t key[PL_KEY_LEN];
    ee[3] = PL_EE_KEY_MAGIC;
    std::copy(KEY, KEY + PL_KEY_LEN, ee + PL_EE_KEY_AT);
    pl_put_u16(ee + PL_EE_CRC_AT, pl_crc16(ee + 3, PL_EE_CRC_AT - 3));
    pl_eeprom_read_config(ee, &cfg, key);
    ASSERT_NE(cfg.key, nullptr);
    Rig rig(2, 7, KEY, cfg.ts_mark);
    ASSERT_FALSE(rig.frames.empty());
    // The robot's first frame after the reboot is newer than its last before.
    EXPECT_GT(pl_ts_cmp(rig.frames.front().trailer.timestamp, last_robot_ts), 0);
    rig.boot();
    rig.feed(recorded); // recorded before the reboot
    ASSERT_EQ(rig.frames.back().msg_id, PL_MSG_NACK);
    pl_nack_t nack;
    pl_unpack_nack(rig.frames.back().payload, rig.frames.back().len, &nack);
    EXPECT_EQ(nack.error, PL_ERROR_REPLAYED);
    rig.run(2000);
    EXPECT_NEAR(rig.bot.travelled, 0.0, 0.01);
    // The host, following the robot's clock from INFO, is accepted at once.
    uint8_t s = rig.move(100, 150);
    EXPECT_TRUE(rig.acked(s, PL_MSG_MOVE));
}

TEST(Sign, EepromMarkSlotsSurviveATornWrite)
{
    uint8_t ee[PL_EE_LEN], key[PL_KEY_LEN];
    std::fill(ee, ee + PL_EE_LEN, 0xFF);
    ee[3] = PL_EE_KEY_MAGIC;
    std::copy(KEY, KEY + PL_KEY_LEN, ee + PL_EE_KEY_AT);
    pl_put_u16(ee + PL_EE_CRC_AT, pl_crc16(ee + 3, PL_EE_CRC_AT - 3));
    uint8_t m1[PL_TS_LEN] = {0, 0, 0, 0x10, 0, 0}, m2[PL_TS_LEN] = {0, 0, 0, 0x20, 0, 0};
    uint8_t a = pl_eeprom_put_mark(ee, m1);
    uint8_t b = pl_eeprom_put_mark(ee, m2);
    EXPECT_NE(a, b);
    pl_core_config cfg{};
    pl_eeprom_read_config(ee, &cfg, key);
    EXPECT_EQ(pl_ts_cmp(cfg.ts_mark, m2), 0);
    // A reset halfway through writing the next mark into slot a: slot b still holds m2.
    uint8_t m3[PL_TS_LEN] = {0, 0, 0, 0x30, 0, 0};
    EXPECT_EQ(pl_eeprom_put_mark(ee, m3), a);
    ee[a + 4] ^= 0x55;
    pl_eeprom_read_config(ee, &cfg, key);
    EXPECT_EQ(pl_ts_cmp(cfg.ts_mark, m2), 0);
    // A corrupted key reads as no key (the host, expecting one, then refuses the robot).
    ee[PL_EE_KEY_AT] ^= 1;
    pl_eeprom_read_config(ee, &cfg, key);
    EXPECT_EQ(cfg.key, nullptr);
}

TEST(Sign, WithoutAKeyTheLinkWorksAsBefore)
{
    Rig rig(2, 7);
    rig.boot();
    pl_info_t info;
    pl_unpack_info(rig.frames.back().payload, rig.frames.back().len, &info);
    EXPECT_EQ(info.keyed, 0);
    EXPECT_FALSE(rig.frames.back().trailer.flags & PL_FLAG_SIGNED);
    uint8_t s = rig.move(200, 150);
    EXPECT_TRUE(rig.acked(s, PL_MSG_MOVE));
    EXPECT_TRUE(rig.run_until([&] { return rig.has_event(PL_EVENT_MOVE_DONE); }, 5000));
}
