// SHA-256 (FIPS 180-4 examples) and HMAC-SHA256 (RFC 4231 test cases 1-7) of pl_sha256.
#include <gtest/gtest.h>

#include <string>
#include <vector>

extern "C" {
#include "pl_sha256.h"
}

namespace {

std::vector<uint8_t> unhex(const std::string &h)
{
    std::vector<uint8_t> out;
    for (size_t i = 0; i + 1 < h.size(); i += 2) out.push_back((uint8_t)std::stoul(h.substr(i, 2), nullptr, 16));
    return out;
}

std::string hex(const uint8_t *p, size_t n)
{
    static const char *d = "0123456789abcdef";
    std::string s;
    for (size_t i = 0; i < n; i++) {
        s += d[p[i] >> 4];
        s += d[p[i] & 15];
    }
    return s;
}

std::string sha(const std::string &msg)
{
    pl_sha256 s;
    uint8_t out[PL_SHA256_LEN];
    pl_sha256_init(&s);
    pl_sha256_update(&s, reinterpret_cast<const uint8_t *>(msg.data()), msg.size());
    pl_sha256_final(&s, out);
    return hex(out, sizeof out);
}

std::string hmac(const std::vector<uint8_t> &key, const std::vector<uint8_t> &data, uint8_t n = 32)
{
    uint8_t out[PL_SHA256_LEN] = {0};
    pl_hmac_sha256(key.data(), key.size(), data.data(), data.size(), out, n);
    return hex(out, n);
}

std::vector<uint8_t> bytes(const std::string &s)
{
    return std::vector<uint8_t>(s.begin(), s.end());
}

} // namespace

TEST(Sha256, FipsExamples)
{
    EXPECT_EQ(sha(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
    EXPECT_EQ(sha("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    EXPECT_EQ(sha("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
              "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
    EXPECT_EQ(sha("abcdefghbcdefghicdefghijdefghijkefghijklfghijklmghijklmnhijklmnoijklmnopjklmnopq"
                  "klmnopqrlmnopqrsmnopqrstnopqrstu"),
              "cf5b16a778af8380036ce59e7b0492370b249b11e8f07a51afac45037afee9d1");
}

TEST(Sha256, MillionAsInOddPieces)
{
    // One million 'a' fed in pieces of 1..97 bytes: the buffering across blocks.
    pl_sha256 s;
    uint8_t out[PL_SHA256_LEN];
    std::string chunk(97, 'a');
    size_t left = 1000000, step = 1;
    pl_sha256_init(&s);
    while (left > 0) {
        size_t n = step < left ? step : left;
        pl_sha256_update(&s, reinterpret_cast<const uint8_t *>(chunk.data()), n);
        left -= n;
        step = step % 97 + 1;
    }
    pl_sha256_final(&s, out);
    EXPECT_EQ(hex(out, sizeof out), "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST(Sha256, PaddingBoundaries)
{
    // 55, 56, 63, 64 and 65 bytes: the length field fits, just does not, and block ends.
    EXPECT_EQ(sha(std::string(55, 'a')), "9f4390f8d30c2dd92ec9f095b65e2b9ae9b0a925a5258e241c9f1e910f734318");
    EXPECT_EQ(sha(std::string(56, 'a')), "b35439a4ac6f0948b6d6f9e3c6af0f5f590ce20f1bde7090ef7970686ec6738a");
    EXPECT_EQ(sha(std::string(63, 'a')), "7d3e74a05d7db15bce4ad9ec0658ea98e3f06eeecf16b4c6fff2da457ddc2f34");
    EXPECT_EQ(sha(std::string(64, 'a')), "ffe054fe7ae0cb6dc65c3af9b61d5209f439851db43d0ba5997337df154668eb");
    EXPECT_EQ(sha(std::string(65, 'a')), "635361c48bb9eab14198e76ea8ab7f1a41685d6ad62aa9146d301d4f17eb0ae0");
}

TEST(HmacSha256, Rfc4231)
{
    // Test case 1
    EXPECT_EQ(hmac(std::vector<uint8_t>(20, 0x0b), bytes("Hi There")),
              "b0344c61d8db38535ca8afceaf0bf12b881dc200c9833da726e9376c2e32cff7");
    // Test case 2: a key shorter than the output
    EXPECT_EQ(hmac(bytes("Jefe"), bytes("what do ya want for nothing?")),
              "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843");
    // Test case 3
    EXPECT_EQ(hmac(std::vector<uint8_t>(20, 0xaa), std::vector<uint8_t>(50, 0xdd)),
              "773ea91e36800e46854db8ebd09181a72959098b3ef8c122d9635514ced565fe");
    // Test case 4
    EXPECT_EQ(hmac(unhex("0102030405060708090a0b0c0d0e0f10111213141516171819"),
                   std::vector<uint8_t>(50, 0xcd)),
              "82558a389a443c0ea4cc819899f2083a85f0faa3e578f8077a2e3ff46729665b");
    // Test case 5: output truncated to 128 bits
    EXPECT_EQ(hmac(std::vector<uint8_t>(20, 0x0c), bytes("Test With Truncation"), 16),
              "a3b6167473100ee06e0c796c2955552b");
    // Test case 6: a key longer than the block is hashed first
    EXPECT_EQ(hmac(std::vector<uint8_t>(131, 0xaa),
                   bytes("Test Using Larger Than Block-Size Key - Hash Key First")),
              "60e431591ee0b67f0d8a26aacbf5b77f8e0bc6213728c5140546040f0ee37f54");
    // Test case 7
    EXPECT_EQ(hmac(std::vector<uint8_t>(131, 0xaa),
                   bytes("This is a test using a larger than block-size key and a larger than "
                         "block-size data. The key needs to be hashed before being used by the "
                         "HMAC algorithm.")),
              "9b09ffa71b942fcb27635fbcd5b0e944bfdc63644f0713938a7f51535c3a35e2");
}
