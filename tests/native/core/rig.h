// Test rig for the firmware core: a byte-level fake iRobot Create, a fake host that speaks
// the protocol, and a fake clock that advances both in 1 ms ticks.
//
// The fake Create implements what the firmware uses: 128/131/132 modes, 145 drive direct,
// 142/149 queries with the OI's packet sizes and big-endian values, Create 1 distance/angle
// deltas truncated toward zero with the fraction discarded on every read, Create 2
// cumulative 16-bit encoder counts, packet 7 bumps/drops, cliff signals from two tape
// lines, a bumper end stop, battery values. Wheels follow the commanded speeds at once,
// optionally scaled (wheel calibration error).
#pragma once

#include <cmath>
#include <cstdint>
#include <deque>
#include <algorithm>
#include <functional>
#include <vector>

extern "C" {
#include "pl_core.h"
}

struct FakeCreate {
    int model = 1;
    double wheelbase = 258.0;
    int mode = 0;               // 0 off, 1 passive, 2 safe, 3 full
    int16_t vl = 0, vr = 0;     // commanded
    double wl = 0, wr = 0;      // real wheel speeds: a servo follows the command
    bool servo = true;          // first order 90 ms, 200 / 900 mm/s^2 (the simulator's)
    double scale_l = 1.0, scale_r = 1.0;
    double x = 0, y = 0, th = 0; // true pose (mm, rad)
    double travelled = 0;       // true centre distance, signed
    double turned = 0;          // true heading change, rad
    double acc_dist = 0, acc_angle_deg = 0; // Create 1 counters since last read (as of the last tick)
    double live_dist = 0, live_angle_deg = 0; // since the last 15 ms sensor tick
    double live_cnt_l = 0, live_cnt_r = 0;
    int tick_ms = 0;
    double cnt_l = 0, cnt_r = 0;           // Create 2 cumulative counts (wrap on report)
    uint8_t drops = 0;
    uint8_t bumps_forced = 0;
    uint16_t cliff_floor = 2500, cliff_tape = 100;
    bool tapes = false;          // two tape lines at y = +-tape_offset, from x = -100
    double tape_offset = 160, tape_width = 19;
    bool end_stop = false;
    double end_stop_x = 615;     // bumper touches when x + 165 >= this
    uint16_t voltage = 15200, charge = 3000, capacity = 3500;
    int16_t current = -600;
    int8_t temperature = 28;
    uint8_t charging = 0;
    bool respond = true;
    std::vector<uint8_t> cmd;    // partial command being received
    std::deque<uint8_t> out;     // reply bytes
    std::vector<uint32_t> query_times;
    std::vector<std::vector<uint8_t>> queries;
    struct DriveCmd { uint32_t t; int16_t l, r; };
    std::vector<DriveCmd> drives;
    uint32_t now = 0;

    explicit FakeCreate(int m) : model(m), wheelbase(m == 2 ? 235.0 : 258.0) {}

    bool bumper() const
    {
        return bumps_forced != 0 || (end_stop && x + 165.0 >= end_stop_x);
    }
    uint8_t bumps_byte() const
    {
        uint8_t b = drops;
        if (bumps_forced) b |= bumps_forced;
        else if (bumper()) b |= 0x03;
        return b;
    }
    // Cliff sensor positions in the robot frame (mm): left, front-left, front-right, right.
    uint16_t cliff(int i) const
    {
        static const double sx[4] = {40, 150, 150, 40}, sy[4] = {140, 60, -60, -140};
        if (!tapes) return cliff_floor;
        double wx = x + sx[i] * std::cos(th) - sy[i] * std::sin(th);
        double wy = y + sx[i] * std::sin(th) + sy[i] * std::cos(th);
        if (wx < -100) return cliff_floor;
        for (double c : {tape_offset, -tape_offset})
            if (std::fabs(wy - c) <= tape_width / 2) return cliff_tape;
        return cliff_floor;
    }

    void physics(double dt_s)
    {
        if (mode < 2) return;
        double tl = vl, tr = vr;
        if (model == 2) { // Create 2 quantises commanded speeds
            tl = std::round(tl / 28.5) * 28.5;
            tr = std::round(tr / 28.5) * 28.5;
        }
        if (servo) {
            wl = servo_step(wl, tl, dt_s);
            wr = servo_step(wr, tr, dt_s);
        } else {
            wl = tl;
            wr = tr;
        }
        double l = wl * scale_l * dt_s, r = wr * scale_r * dt_s;
        if (bumper() && (l + r) > 0) { l = 0; r = 0; } // pushing against the end stop
        double d = 0.5 * (l + r), dth = (r - l) / wheelbase;
        x += d * std::cos(th + dth / 2);
        y += d * std::sin(th + dth / 2);
        th += dth;
        travelled += d;
        turned += dth;
        live_dist += d;
        live_angle_deg += dth * 180.0 / M_PI;
        // Create 2 counts follow the commanded direction of each wheel.
        live_cnt_l += (vl >= 0 ? 1 : -1) * std::fabs(l) / 0.44456729;
        live_cnt_r += (vr >= 0 ? 1 : -1) * std::fabs(r) / 0.44456729;
    }
    // The Create refreshes what it reports every 15 ms (dt in 1 ms ticks).
    void sensor_tick()
    {
        if (++tick_ms < 15) return;
        tick_ms = 0;
        acc_dist += live_dist;
        acc_angle_deg += live_angle_deg;
        cnt_l += live_cnt_l;
        cnt_r += live_cnt_r;
        live_dist = live_angle_deg = live_cnt_l = live_cnt_r = 0;
    }
    static double servo_step(double w, double target, double dt)
    {
        double err = target - w;
        if (std::fabs(err) < 0.05) return target;
        double dv = err * std::min(1.0, dt / 0.09);
        double lim = ((w >= 0 && dv > 0) || (w <= 0 && dv < 0)) ? 200.0 * dt : 900.0 * dt;
        return w + std::max(-lim, std::min(lim, dv));
    }

    static int16_t trunc_reset(double &acc)
    {
        double t = std::trunc(acc);
        if (t > 32767) t = 32767;
        if (t < -32768) t = -32768;
        acc = 0; // the robot forgets the fraction
        return (int16_t)t;
    }
    static uint16_t wrap16(double c)
    {
        long long v = (long long)std::floor(c);
        return (uint16_t)(v & 0xFFFF);
    }
    void put16(uint16_t v)
    {
        out.push_back((uint8_t)(v >> 8));
        out.push_back((uint8_t)(v & 0xFF));
    }
    void packet(uint8_t id)
    {
        switch (id) {
        case 7: out.push_back(bumps_byte()); break;
        case 19: put16((uint16_t)trunc_reset(acc_dist)); break;
        case 20: put16((uint16_t)trunc_reset(acc_angle_deg)); break;
        case 21: out.push_back(charging); break;
        case 22: put16(voltage); break;
        case 23: put16((uint16_t)current); break;
        case 24: out.push_back((uint8_t)temperature); break;
        case 25: put16(charge); break;
        case 26: put16(capacity); break;
        case 28: case 29: case 30: case 31: put16(cliff(id - 28)); break;
        case 35: out.push_back((uint8_t)mode); break;
        case 41: put16((uint16_t)vr); break;
        case 42: put16((uint16_t)vl); break;
        case 43: put16(wrap16(cnt_l)); break;
        case 44: put16(wrap16(cnt_r)); break;
        default: {
            uint8_t n = pl_oi_packet_size(id);
            for (uint8_t i = 0; i < n; i++) out.push_back(0);
        }
        }
    }
    void rx(uint8_t b)
    {
        cmd.push_back(b);
        for (;;) {
            if (cmd.empty()) return;
            uint8_t op = cmd[0];
            size_t need = 1;
            if (op == 145 || op == 137) need = 5;
            else if (op == 142) need = 2;
            else if (op == 149) need = cmd.size() >= 2 ? 2u + cmd[1] : 2;
            if (cmd.size() < need) return;
            execute(op);
            cmd.erase(cmd.begin(), cmd.begin() + (long)need);
        }
    }
    void execute(uint8_t op)
    {
        switch (op) {
        case 128: mode = 1; break; // Start: Passive from any mode
        case 131: if (mode >= 1) mode = 2; break;
        case 132: if (mode >= 1) mode = 3; break;
        case 145:
            if (mode >= 2) {
                vr = (int16_t)((cmd[1] << 8) | cmd[2]);
                vl = (int16_t)((cmd[3] << 8) | cmd[4]);
                drives.push_back({now, vl, vr});
            }
            break;
        case 142:
        case 149: {
            std::vector<uint8_t> ids;
            if (op == 142) ids.push_back(cmd[1]);
            else ids.assign(cmd.begin() + 2, cmd.end());
            query_times.push_back(now);
            queries.push_back(ids);
            if (!respond) break;
            for (uint8_t id : ids) packet(id);
            break;
        }
        default: break;
        }
    }
};

struct Rig {
    pl_core core;
    FakeCreate bot;
    uint32_t now = 0;
    uint8_t host_seq = 1;
    uint16_t session = 0;          // the session the rig's frames carry (from INFO)
    uint32_t nonce = 0x1000;       // host nonce of the next hello()
    pl_rx hostrx;
    std::vector<pl_frame> frames;  // everything the firmware sent
    bool auto_ping = true;         // feed the watchdog every 100 ms
    uint32_t last_ping = 0;
    std::function<void(Rig &)> on_tick;

    // Signing of the rig's own frames (host side): on when sign is set.
    bool sign = false;
    pl_hmac_key host_key{};
    uint8_t host_ts[PL_TS_LEN] = {0};
    uint8_t host_link = PL_LINK_HOST;
    std::vector<uint8_t> last_sent; // wire bytes of the last frame the rig sent

    // key: the robot's signing key (PL_KEY_LEN bytes) or none; mark: its persisted
    // timestamp high-water mark. With a key the rig signs with the same key.
    explicit Rig(int model = 1, uint8_t robot_id = 7, const uint8_t *key = nullptr,
                 const uint8_t *mark = nullptr)
        : bot(model)
    {
        pl_core_config cfg{robot_id, (uint8_t)model, 0, 0x5EED, key, {0}};
        if (mark) std::copy(mark, mark + PL_TS_LEN, cfg.ts_mark);
        if (key) {
            sign = true;
            pl_hmac_key_init(&host_key, key, PL_KEY_LEN);
        }
        pl_core_init(&core, &cfg, 0);
        pl_rx_init(&hostrx);
        drain();
    }

    void drain()
    {
        int b;
        while ((b = pl_core_radio_tx_pop(&core)) >= 0) {
            pl_frame f;
            bool ready = false;
            pl_rx_push(&hostrx, (uint8_t)b, &f, &ready);
            if (!ready) continue;
            frames.push_back(f);
            // The host's clock follows the robot's (protocol/SPEC.md, signed frames).
            if ((f.trailer.flags & PL_FLAG_SIGNED) && pl_ts_cmp(f.trailer.timestamp, host_ts) > 0)
                std::copy(f.trailer.timestamp, f.trailer.timestamp + PL_TS_LEN, host_ts);
        }
    }
    // Feed recorded wire bytes (a replay) to the radio.
    void feed(const std::vector<uint8_t> &bytes)
    {
        for (uint8_t b : bytes) pl_core_radio_rx(&core, b, now);
        drain();
    }

    void tick()
    {
        now++;
        bot.now = now;
        bot.physics(0.001);
        bot.sensor_tick();
        int b;
        while ((b = pl_core_oi_tx_pop(&core)) >= 0) bot.rx((uint8_t)b);
        while (!bot.out.empty()) {
            pl_core_oi_rx(&core, bot.out.front(), now);
            bot.out.pop_front();
        }
        if (auto_ping && now - last_ping >= 100) {
            last_ping = now;
            send(PL_MSG_PING, nullptr, 0);
        }
        if (on_tick) on_tick(*this);
        pl_core_step(&core, now);
        drain();
    }
    void run(uint32_t ms)
    {
        for (uint32_t i = 0; i < ms; i++) tick();
    }
    // Run until pred() or the time limit; true if pred() became true.
    bool run_until(const std::function<bool()> &pred, uint32_t max_ms)
    {
        for (uint32_t i = 0; i < max_ms; i++) {
            tick();
            if (pred()) return true;
        }
        return false;
    }
    void boot()
    {
        run(300);
        hello();
    }
    // Open a session (a fresh nonce each time) and take its id from the INFO; returns it.
    uint16_t hello()
    {
        pl_hello_t h{PL_PROTO_MAJOR, PL_PROTO_MINOR, nonce++};
        uint8_t p[PL_HELLO_MAX_LEN];
        send(PL_MSG_HELLO, p, pl_pack_hello(&h, p));
        // Signed and refused as replayed (the robot rebooted ahead of the rig's clock): the
        // NACK carried the robot's clock, so the repeat is newer.
        if (sign && !frames.empty() && frames.back().msg_id == PL_MSG_NACK)
            send(PL_MSG_HELLO, p, pl_pack_hello(&h, p));
        pl_info_t i;
        if (!frames.empty() && frames.back().msg_id == PL_MSG_INFO &&
            pl_unpack_info(frames.back().payload, frames.back().len, &i) == PL_OK)
            session = i.session_id;
        return session;
    }

    uint8_t send_raw(uint8_t major, uint8_t minor, uint8_t id, uint8_t seq, const uint8_t *p,
                     uint8_t len)
    {
        return send_in(major, minor, id, seq, p, len, session);
    }
    uint8_t send_in(uint8_t major, uint8_t minor, uint8_t id, uint8_t seq, const uint8_t *p,
                    uint8_t len, uint16_t in_session)
    {
        uint8_t enc[PL_MAX_ENCODED];
        pl_trailer t{};
        t.session = in_session;
        if (sign && major == PL_PROTO_MAJOR) {
            pl_frame f{};
            f.major = major;
            f.minor = minor;
            f.msg_id = id;
            f.seq = seq;
            f.len = len;
            if (len) std::copy(p, p + len, f.payload);
            pl_ts_inc(host_ts);
            t.flags = PL_FLAG_SIGNED;
            t.link_id = host_link;
            std::copy(host_ts, host_ts + PL_TS_LEN, t.timestamp);
            f.trailer = t;
            pl_sign_mac(&host_key, &f, t.mac);
        }
        size_t n = pl_frame_encode_v(major, minor, id, seq, p, len,
                                     major == PL_PROTO_MAJOR ? &t : nullptr, enc, sizeof enc);
        last_sent.assign(enc, enc + n);
        for (size_t i = 0; i < n; i++) pl_core_radio_rx(&core, enc[i], now);
        drain();
        return seq;
    }
    uint8_t send(uint8_t id, const uint8_t *p, uint8_t len)
    {
        return send_raw(PL_PROTO_MAJOR, PL_PROTO_MINOR, id, host_seq++, p, len);
    }
    uint8_t send_seq(uint8_t id, uint8_t seq, const uint8_t *p, uint8_t len)
    {
        return send_raw(PL_PROTO_MAJOR, PL_PROTO_MINOR, id, seq, p, len);
    }
    uint8_t move(int32_t mm, uint16_t speed, uint16_t accel = 0)
    {
        pl_move_t m{mm, speed, accel};
        uint8_t p[PL_MOVE_MAX_LEN];
        return send(PL_MSG_MOVE, p, pl_pack_move(&m, p));
    }
    uint8_t turn(int32_t mrad, uint16_t speed, uint16_t accel = 0)
    {
        pl_turn_t m{mrad, speed, accel};
        uint8_t p[PL_TURN_MAX_LEN];
        return send(PL_MSG_TURN, p, pl_pack_turn(&m, p));
    }
    uint8_t drive(int16_t l, int16_t r, uint16_t expiry_ms = 0)
    {
        pl_drive_t m{l, r, expiry_ms};
        uint8_t p[PL_DRIVE_MAX_LEN];
        return send(PL_MSG_DRIVE, p, pl_pack_drive(&m, p));
    }
    uint8_t set_param(uint8_t id, int32_t v)
    {
        pl_set_param_t m{id, v};
        uint8_t p[PL_SET_PARAM_MAX_LEN];
        return send(PL_MSG_SET_PARAM, p, pl_pack_set_param(&m, p));
    }
    uint8_t dock(uint16_t speed = 0, uint16_t max_mm = 0, uint16_t timeout = 0)
    {
        pl_dock_t m{speed, max_mm, timeout};
        uint8_t p[PL_DOCK_MAX_LEN];
        return send(PL_MSG_DOCK, p, pl_pack_dock(&m, p));
    }
    uint8_t undock(uint16_t mm = 0, uint16_t speed = 0)
    {
        pl_undock_t m{mm, speed};
        uint8_t p[PL_UNDOCK_MAX_LEN];
        return send(PL_MSG_UNDOCK, p, pl_pack_undock(&m, p));
    }
    uint8_t stop()
    {
        return send(PL_MSG_STOP, nullptr, 0);
    }

    std::vector<pl_event_t> events(int code = -1) const
    {
        std::vector<pl_event_t> v;
        for (const auto &f : frames) {
            pl_event_t e;
            if (f.msg_id == PL_MSG_EVENT && pl_unpack_event(f.payload, f.len, &e) == PL_OK &&
                (code < 0 || e.code == code))
                v.push_back(e);
        }
        return v;
    }
    size_t count(uint8_t msg_id) const
    {
        size_t n = 0;
        for (const auto &f : frames) n += f.msg_id == msg_id;
        return n;
    }
    // ACK (true) or NACK error (false, *err) for the command with this seq and id.
    bool acked(uint8_t seq, uint8_t id, int *err = nullptr, int *count = nullptr) const
    {
        bool ok = false;
        int n = 0;
        for (const auto &f : frames) {
            if (f.msg_id == PL_MSG_ACK) {
                pl_ack_t a;
                pl_unpack_ack(f.payload, f.len, &a);
                if (a.ack_seq == seq && a.ack_id == id) { ok = true; n++; }
            } else if (f.msg_id == PL_MSG_NACK && err) {
                pl_nack_t a;
                pl_unpack_nack(f.payload, f.len, &a);
                if (a.ack_seq == seq && a.ack_id == id) *err = a.error;
            }
        }
        if (count) *count = n;
        return ok;
    }
    bool last_telemetry(pl_telemetry_t *t) const
    {
        for (auto it = frames.rbegin(); it != frames.rend(); ++it)
            if (it->msg_id == PL_MSG_TELEMETRY)
                return pl_unpack_telemetry(it->payload, it->len, t) == PL_OK;
        return false;
    }
    bool has_event(int code) const
    {
        return !events(code).empty();
    }
};
