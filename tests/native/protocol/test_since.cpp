// The generator's minor-version rules, on tests/native/protocol/since_test.yaml:
// base fields required, `since` fields optional (zero when absent), extra bytes ignored.
#include <gtest/gtest.h>

#include <cstring>
#include <vector>

#include "protocol_gen.h"  // the since-test codec generated into the build tree

TEST(Since, Lengths)
{
    EXPECT_EQ(PL_PROTO_MAJOR, 1);
    EXPECT_EQ(PL_PROTO_MINOR, 2);
    EXPECT_EQ(PL_SAMPLE_MIN_LEN, 3);                  // a (u16) + b (i8)
    EXPECT_EQ(PL_SAMPLE_MAX_LEN, 3 + 4 + 1 + 1 + 8 + 2);
    EXPECT_EQ(pl_msg_min_len(PL_MSG_SAMPLE), 3);
    EXPECT_EQ(PL_PARAM_ONE_MIN, -2147483647L - 1);
}

TEST(Since, FullPayloadRoundTrip)
{
    pl_sample_t s;
    std::memset(&s, 0, sizeof s);
    s.a = 0xBEEF;
    s.b = -5;
    s.c = -123456;
    s.d = 200;
    std::memcpy(s.note, "hi", 2);
    s.note_len = 2;
    s.e = -2;
    uint8_t p[PL_SAMPLE_MAX_LEN];
    uint8_t n = pl_pack_sample(&s, p);
    EXPECT_EQ(n, 3 + 4 + 1 + 1 + 2 + 2);
    const uint8_t want[] = {0xEF, 0xBE, 0xFB, 0xC0, 0x1D, 0xFE, 0xFF, 200, 2, 'h', 'i', 0xFE, 0xFF};
    ASSERT_EQ(n, sizeof want);
    EXPECT_EQ(0, std::memcmp(p, want, n));
    pl_sample_t back;
    ASSERT_EQ(pl_unpack_sample(p, n, &back), PL_OK);
    EXPECT_EQ(back.a, 0xBEEF);
    EXPECT_EQ(back.b, -5);
    EXPECT_EQ(back.c, -123456);
    EXPECT_EQ(back.d, 200);
    EXPECT_STREQ(back.note, "hi");
    EXPECT_EQ(back.e, -2);
}

TEST(Since, OlderPeersFieldsReadAsZero)
{
    const uint8_t v10[] = {0x01, 0x00, 0x07};  // a 1.0 sender: base fields only
    pl_sample_t s;
    ASSERT_EQ(pl_unpack_sample(v10, sizeof v10, &s), PL_OK);
    EXPECT_EQ(s.a, 1);
    EXPECT_EQ(s.b, 7);
    EXPECT_EQ(s.c, 0);
    EXPECT_EQ(s.d, 0);
    EXPECT_EQ(s.note_len, 0);
    EXPECT_EQ(s.e, 0);

    const uint8_t v11[] = {0x01, 0x00, 0x07, 1, 0, 0, 0, 9};  // a 1.1 sender
    ASSERT_EQ(pl_unpack_sample(v11, sizeof v11, &s), PL_OK);
    EXPECT_EQ(s.c, 1);
    EXPECT_EQ(s.d, 9);
    EXPECT_EQ(s.note_len, 0);
    EXPECT_EQ(s.e, 0);

    // A partially present optional field is not read.
    const uint8_t part[] = {0x01, 0x00, 0x07, 1, 0};
    ASSERT_EQ(pl_unpack_sample(part, sizeof part, &s), PL_OK);
    EXPECT_EQ(s.c, 0);
}

TEST(Since, ShortBaseIsLengthError)
{
    const uint8_t p[] = {0x01, 0x00};
    pl_sample_t s;
    EXPECT_EQ(pl_unpack_sample(p, sizeof p, &s), PL_ERR_LENGTH);
}

TEST(Since, NewerPeersExtraBytesIgnored)
{
    const uint8_t p[] = {0x01, 0x00, 0x07, 1, 0, 0, 0, 9, 1, 'x', 3, 0, 0xAA, 0xBB, 0xCC};
    pl_sample_t s;
    ASSERT_EQ(pl_unpack_sample(p, sizeof p, &s), PL_OK);
    EXPECT_STREQ(s.note, "x");
    EXPECT_EQ(s.e, 3);
}

TEST(Since, RequiredFieldAfterString)
{
    pl_text_t t;
    const uint8_t ok[] = {3, 'a', 'b', 'c', 0x34, 0x12};
    ASSERT_EQ(pl_unpack_text(ok, sizeof ok, &t), PL_OK);
    EXPECT_STREQ(t.label, "abc");
    EXPECT_EQ(t.after, 0x1234);
    const uint8_t missing_after[] = {3, 'a', 'b', 'c', 0x34};
    EXPECT_EQ(pl_unpack_text(missing_after, sizeof missing_after, &t), PL_ERR_LENGTH);
    const uint8_t too_long[] = {5, 'a', 'b', 'c', 'd', 'e', 0, 0};
    EXPECT_EQ(pl_unpack_text(too_long, sizeof too_long, &t), PL_ERR_LENGTH);
    // Pack clamps an over-long length to max_len.
    std::memcpy(t.label, "wxyz", 4);
    t.label_len = 200;
    t.after = 1;
    uint8_t p[PL_TEXT_MAX_LEN];
    EXPECT_EQ(pl_pack_text(&t, p), 1 + 4 + 2);
    EXPECT_EQ(p[0], 4);
}
