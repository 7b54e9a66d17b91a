// Every golden vector in protocol/vectors against the C codec, byte for byte.
//
// The field lists below are written by hand (not generated) so that a generator bug in
// offsets, sizes or signedness shows up as a mismatch with the Python-made vectors.
#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "pl_frame.h"
#include "pl_sign.h"
#include "protocol_gen.h"

using nlohmann::json;

namespace {

std::vector<uint8_t> unhex(const std::string &h)
{
    std::vector<uint8_t> v;
    for (size_t i = 0; i + 1 < h.size(); i += 2) {
        v.push_back(static_cast<uint8_t>(std::stoi(h.substr(i, 2), nullptr, 16)));
    }
    return v;
}

json load(const std::string &name)
{
    std::ifstream f(std::string(PL_VECTORS_DIR) + "/" + name);
    if (!f) throw std::runtime_error("cannot open vectors file " + name);
    return json::parse(f);
}

// X-macro field lists, one per message, in payload order.
#define F_HELLO(X) X(host_major) X(host_minor) X(host_nonce)
#define F_INFO(X) \
    X(proto_major) X(proto_minor) X(fw_major) X(fw_minor) X(fw_patch) X(robot_id) \
    X(oi_model) X(capabilities) X(session_id) X(keyed)
#define F_ACK(X) X(ack_seq) X(ack_id)
#define F_NACK(X) X(ack_seq) X(ack_id) X(error)
#define F_LOG(X) X(level)
#define F_PING(X)
#define F_DRIVE(X) X(left_mm_s) X(right_mm_s) X(expiry_ms)
#define F_STOP(X)
#define F_MOVE(X) X(distance_mm) X(speed_mm_s) X(accel_mm_s2)
#define F_TURN(X) X(angle_mrad) X(speed_mm_s) X(accel_mm_s2)
#define F_DOCK(X) X(speed_mm_s) X(max_distance_mm) X(timeout_ms)
#define F_UNDOCK(X) X(distance_mm) X(speed_mm_s)
#define F_SET_PARAM(X) X(param) X(value)
#define F_GET_PARAM(X) X(param)
#define F_PARAM(X) X(param) X(value)
#define F_SET_POSE(X) X(x_mm) X(y_mm) X(heading_mrad)
#define F_TELEMETRY(X) \
    X(t_ms) X(distance_mm) X(angle_mrad) X(x_mm) X(y_mm) X(heading_mrad) X(battery_mv) \
    X(current_ma) X(charge_mah) X(capacity_mah) X(temperature_c) X(charging_state) \
    X(bumps_drops) X(cliff_left) X(cliff_front_left) X(cliff_front_right) X(cliff_right) \
    X(oi_mode) X(fw_state) X(bad_frames) X(oi_errors)
#define F_EVENT(X) X(code) X(ref_seq) X(detail)

#define ALL_MESSAGES(M) \
    M(HELLO, hello) M(INFO, info) M(ACK, ack) M(NACK, nack) M(LOG, log) M(PING, ping) \
    M(DRIVE, drive) M(STOP, stop) M(MOVE, move) M(TURN, turn) M(DOCK, dock) \
    M(UNDOCK, undock) M(SET_PARAM, set_param) M(GET_PARAM, get_param) M(PARAM, param) \
    M(SET_POSE, set_pose) M(TELEMETRY, telemetry) M(EVENT, event)

#define FROM_JSON(f) s.f = fields.at(#f).get<decltype(s.f)>(); used++;
#define TO_JSON(f) j[#f] = static_cast<long long>(s.f);

void log_text_from_json(pl_log_t &s, const json &fields, size_t &used)
{
    std::string t = fields.at("text").get<std::string>();
    s.text_len = static_cast<uint8_t>(t.size());
    std::memcpy(s.text, t.data(), t.size() < sizeof s.text ? t.size() : sizeof s.text);
    used++;
}

template <typename T> void text_from_json(T &, const json &, size_t &) {}
void text_from_json(pl_log_t &s, const json &f, size_t &used) { log_text_from_json(s, f, used); }
template <typename T> void text_to_json(const T &, json &) {}
void text_to_json(const pl_log_t &s, json &j) { j["text"] = std::string(s.text, s.text_len); }

// Pack a payload from vector fields. Returns false for an unknown message id.
bool pack_from_json(uint8_t id, const json &fields, std::vector<uint8_t> &payload)
{
    payload.assign(PL_MAX_PAYLOAD, 0xEE);
    size_t used = 0;
    uint8_t n = 0;
    switch (id) {
#define CASE(NAME, lname)                                   \
    case PL_MSG_##NAME: {                                   \
        pl_##lname##_t s;                                   \
        std::memset(&s, 0, sizeof s);                       \
        F_##NAME(FROM_JSON)                                 \
        text_from_json(s, fields, used);                    \
        n = pl_pack_##lname(&s, payload.data());            \
        EXPECT_LE(n, PL_##NAME##_MAX_LEN);                  \
        break;                                              \
    }
        ALL_MESSAGES(CASE)
#undef CASE
    default:
        return false;
    }
    EXPECT_EQ(used, fields.size()) << "vector has fields the test does not know";
    payload.resize(n);
    return true;
}

// Unpack a payload into a json object of its fields (or return the error).
pl_err unpack_to_json(uint8_t id, const uint8_t *p, uint8_t len, json &j,
                      std::vector<uint8_t> *repacked = nullptr)
{
    j = json::object();
    pl_err e = PL_ERR_UNKNOWN_ID;
    uint8_t buf[PL_MAX_PAYLOAD];
    uint8_t n = 0;
    switch (id) {
#define CASE(NAME, lname)                                   \
    case PL_MSG_##NAME: {                                   \
        pl_##lname##_t s;                                   \
        e = pl_unpack_##lname(p, len, &s);                  \
        if (e == PL_OK) {                                   \
            F_##NAME(TO_JSON)                               \
            text_to_json(s, j);                             \
            n = pl_pack_##lname(&s, buf);                   \
        }                                                   \
        break;                                              \
    }
        ALL_MESSAGES(CASE)
#undef CASE
    default:
        break;
    }
    if (repacked) repacked->assign(buf, buf + n);
    return e;
}

// Outcome of one complete frame (header check, then payload unpack) as a vector string.
std::string outcome(pl_err frame_err, const pl_frame &f)
{
    if (frame_err != PL_OK) return pl_err_name(frame_err);
    json j;
    pl_err e = unpack_to_json(f.msg_id, f.payload, f.len, j);
    if (e != PL_OK) return pl_err_name(e);
    return pl_msg_name(f.msg_id);
}

std::vector<std::string> run_stream(const std::vector<uint8_t> &bytes)
{
    pl_rx rx;
    pl_rx_init(&rx);
    pl_frame f;
    std::vector<std::string> got;
    for (uint8_t b : bytes) {
        bool ready = false;
        pl_err e = pl_rx_push(&rx, b, &f, &ready);
        if (e != PL_OK || ready) got.push_back(outcome(e, f));
    }
    return got;
}

}  // namespace

TEST(GoodVectors, Counts)
{
    json g = load("good.json");
    EXPECT_GE(g["vectors"].size(), 30u);
    EXPECT_EQ(g["version"][0].get<int>(), PL_PROTO_MAJOR);
    EXPECT_EQ(g["version"][1].get<int>(), PL_PROTO_MINOR);
    // Every message type is covered.
    std::set<int> ids;
    for (const auto &v : g["vectors"]) ids.insert(v["msg_id"].get<int>());
    for (int id = 0; id < 256; id++) {
        if (pl_msg_known(static_cast<uint8_t>(id))) {
            EXPECT_TRUE(ids.count(id)) << id;
        }
    }
}

pl_trailer trailer_from_json(const json &j)
{
    pl_trailer t{};
    t.session = j["session"].get<uint16_t>();
    t.flags = j["flags"].get<uint8_t>();
    t.link_id = j["link_id"].get<uint8_t>();
    uint64_t ts = j["timestamp"].get<uint64_t>();
    for (int k = 0; k < 6; k++) t.timestamp[k] = (uint8_t)(ts >> (8 * k));
    std::vector<uint8_t> mac = unhex(j["mac_hex"]);
    for (size_t k = 0; k < mac.size() && k < PL_MAC_LEN; k++) t.mac[k] = mac[k];
    return t;
}

TEST(GoodVectors, EncodeByteForByte)
{
    const json doc = load("good.json");
    for (const auto &v : doc["vectors"]) {
        if (v["decode_only"].get<bool>()) continue;
        SCOPED_TRACE(v["name"].get<std::string>());
        uint8_t id = v["msg_id"].get<uint8_t>();
        std::vector<uint8_t> payload;
        ASSERT_TRUE(pack_from_json(id, v["fields"], payload));
        EXPECT_EQ(payload, unhex(v["payload_hex"]));
        uint8_t out[PL_MAX_ENCODED];
        pl_trailer t = trailer_from_json(v["trailer"]);
        size_t n = pl_frame_encode(id, v["seq"].get<uint8_t>(), payload.data(),
                                   static_cast<uint8_t>(payload.size()), &t, out, sizeof out);
        EXPECT_EQ(std::vector<uint8_t>(out, out + n), unhex(v["frame_hex"]));
    }
}

TEST(GoodVectors, DecodeWholeFrame)
{
    const json doc = load("good.json");
    for (const auto &v : doc["vectors"]) {
        SCOPED_TRACE(v["name"].get<std::string>());
        std::vector<uint8_t> frame = unhex(v["frame_hex"]);
        ASSERT_EQ(frame.back(), 0);
        pl_frame f;
        ASSERT_EQ(pl_frame_decode(frame.data(), frame.size() - 1, &f), PL_OK);
        EXPECT_EQ(f.msg_id, v["msg_id"].get<int>());
        EXPECT_EQ(f.seq, v["seq"].get<int>());
        EXPECT_EQ(f.major, v["version"][0].get<int>());
        EXPECT_EQ(f.minor, v["version"][1].get<int>());
        EXPECT_EQ(std::vector<uint8_t>(f.payload, f.payload + f.len), unhex(v["payload_hex"]));
        pl_trailer t = trailer_from_json(v["trailer"]);
        EXPECT_EQ(f.trailer.session, t.session);
        EXPECT_EQ(f.trailer.flags, t.flags);
        if (t.flags & PL_FLAG_SIGNED) {
            EXPECT_EQ(f.trailer.link_id, t.link_id);
            EXPECT_EQ(0, memcmp(f.trailer.timestamp, t.timestamp, 6));
            EXPECT_EQ(0, memcmp(f.trailer.mac, t.mac, PL_MAC_LEN));
        }
        json j;
        std::vector<uint8_t> repacked;
        ASSERT_EQ(unpack_to_json(f.msg_id, f.payload, f.len, j, &repacked), PL_OK);
        EXPECT_EQ(j, v["fields"]);
        if (!v["decode_only"].get<bool>()) {
            EXPECT_EQ(repacked, unhex(v["payload_hex"]));
        }
    }
}

TEST(GoodVectors, DecodeAsOneStream)
{
    // All good frames back to back, byte at a time: each arrives exactly once, in order.
    std::vector<uint8_t> all;
    std::vector<std::string> want;
    const json doc = load("good.json");
    for (const auto &v : doc["vectors"]) {
        std::vector<uint8_t> fr = unhex(v["frame_hex"]);
        all.insert(all.end(), fr.begin(), fr.end());
        want.push_back(v["message"]);
    }
    EXPECT_EQ(run_stream(all), want);
}

TEST(BadVectors, Counts)
{
    json b = load("bad.json");
    EXPECT_GE(b["vectors"].size(), 15u);
}

TEST(BadVectors, StreamResults)
{
    const json doc = load("bad.json");
    for (const auto &v : doc["vectors"]) {
        SCOPED_TRACE(v["name"].get<std::string>() + ": " + v["doc"].get<std::string>());
        std::vector<std::string> want = v["results"];
        EXPECT_EQ(run_stream(unhex(v["stream_hex"])), want);
    }
}

TEST(BadVectors, WholeFrameError)
{
    int checked = 0;
    const json doc = load("bad.json");
    for (const auto &v : doc["vectors"]) {
        if (!v.contains("frame_hex")) continue;
        SCOPED_TRACE(v["name"].get<std::string>() + ": " + v["doc"].get<std::string>());
        std::vector<uint8_t> frame = unhex(v["frame_hex"]);
        pl_frame f;
        pl_err e = pl_frame_decode(frame.data(), frame.size(), &f);
        EXPECT_EQ(outcome(e, f), v["error"].get<std::string>());
        if (v.contains("peer_version")) {
            ASSERT_EQ(e, PL_ERR_VERSION);
            EXPECT_EQ(f.major, v["peer_version"][0].get<int>());
            EXPECT_EQ(f.minor, v["peer_version"][1].get<int>());
        }
        if (v.contains("peer_info")) {
            // INFO's layout is frozen: readable whatever the major version.
            pl_info_t info;
            ASSERT_EQ(pl_unpack_info(f.payload, f.len, &info), PL_OK);
            EXPECT_EQ(info.proto_major, v["peer_info"]["proto_major"].get<int>());
            EXPECT_EQ(info.robot_id, v["peer_info"]["robot_id"].get<int>());
            EXPECT_EQ(info.capabilities, v["peer_info"]["capabilities"].get<int>());
        }
        checked++;
    }
    EXPECT_GE(checked, 15);
}

// Signed frames (protocol/SPEC.md section 4): the C signature check agrees with every
// vector, and re-signing the valid ones reproduces their MAC.
TEST(SignedVectors, CheckAndResign)
{
    const json doc = load("signed.json");
    std::vector<uint8_t> key = unhex(doc["key_hex"]);
    ASSERT_EQ(key.size(), PL_KEY_LEN);
    pl_hmac_key k;
    pl_hmac_key_init(&k, key.data(), key.size());
    int valid = 0, invalid = 0;
    for (const auto &v : doc["vectors"]) {
        SCOPED_TRACE(v["name"].get<std::string>());
        std::vector<uint8_t> frame = unhex(v["frame_hex"]);
        pl_frame f;
        ASSERT_EQ(pl_frame_decode(frame.data(), frame.size() - 1, &f), PL_OK);
        ASSERT_TRUE(f.trailer.flags & PL_FLAG_SIGNED);
        bool ok = pl_sign_check(&k, &f, v["link_id"].get<uint8_t>());
        EXPECT_EQ(ok, v["valid"].get<bool>());
        if (ok) {
            uint8_t mac[PL_MAC_LEN];
            pl_sign_mac(&k, &f, mac);
            EXPECT_EQ(0, memcmp(mac, f.trailer.mac, PL_MAC_LEN));
            valid++;
        } else {
            invalid++;
        }
    }
    EXPECT_GT(valid, 0);
    EXPECT_GT(invalid, 0);
}
