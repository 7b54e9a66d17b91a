#!/usr/bin/env python3
"""Write the golden vectors protocol/vectors/good.json and bad.json.

    .venv/bin/python protocol/vectors/gen_vectors.py          write both files
    .venv/bin/python protocol/vectors/gen_vectors.py --check  exit 1 if they would change

The frames are built with the Python codec, but every bad vector states the outcome it
must produce by hand here, and generation stops if the codec disagrees. The C tests
(tests/native/protocol) and the Python tests (tests/host/protocol) then check both codecs
against the committed files independently.

good.json  {"version": [major, minor], "vectors": [{name, message, msg_id, seq, version,
            fields, trailer, payload_hex, frame_hex, decode_only}]}
           trailer: {session, flags, link_id, timestamp, mac_hex} (the link trailer).
           frame_hex is the complete wire frame including the trailing 00 delimiter.
           decode_only: the frame cannot be re-encoded from its fields (it was sent by a
           newer minor version, with trailing bytes this side ignores).
bad.json   {"vectors": [{name, doc, stream_hex, results, frame_hex?, error?, peer_version?}]}
signed.json {"key_hex", "vectors": [{name, doc, link_id, frame_hex, mac_input_hex, valid}]}
           frames signed under key_hex (a fixed test key): valid says whether a receiver
           expecting link_id accepts the signature (timestamps aside); mac_input_hex is what
           the MAC covers, for a reader checking the spec by hand.
           stream_hex is fed to a stream decoder in one piece; results lists what it must
           yield in order: an error code ("crc", ...) or the name of a good message.
           frame_hex/error: the same bad frame without delimiter, for a whole-frame decode.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "host"))

from pipeless.protocol.signing import (  # noqa: E402
    LINK_AGV, LINK_HOST, frame_mac, mac_input,
)
from pipeless.protocol import (  # noqa: E402
    MAX_ENCODED, MESSAGE_IDS, PROTOCOL_VERSION, ProtocolError, StreamDecoder, Trailer, VersionMismatch,
    cobs_decode, cobs_encode, crc16, decode_frame, encode_frame, encode_raw, enum_value, pack_payload,
)

HERE = Path(__file__).resolve().parent
E = enum_value
# The session of most vectors; HELLO and the BOOT-time frames carry none (0).
SESSION = 0x5A17
NO_SESSION = ("hello", "hello_max", "ping")

# (name, message, seq, fields). Boundary values, negatives, maximum lengths, every message.
GOOD = [
    ("hello", "HELLO", 0, dict(host_major=1, host_minor=0)),
    ("hello_max", "HELLO", 255, dict(host_major=255, host_minor=255)),
    ("info_create1", "INFO", 0, dict(proto_major=1, proto_minor=0, fw_major=0, fw_minor=1,
                                     fw_patch=0, robot_id=1, oi_model=E("oi_model", "CREATE1"),
                                     capabilities=0x1B)),
    ("info_create2_all_caps", "INFO", 1, dict(proto_major=1, proto_minor=0, fw_major=2,
                                              fw_minor=10, fw_patch=255, robot_id=255,
                                              oi_model=E("oi_model", "CREATE2"),
                                              capabilities=0xFFFF)),
    ("ack", "ACK", 17, dict(ack_seq=42, ack_id=MESSAGE_IDS["MOVE"])),
    ("ack_zero", "ACK", 0, dict(ack_seq=0, ack_id=0)),
    ("nack_busy", "NACK", 18, dict(ack_seq=43, ack_id=MESSAGE_IDS["TURN"],
                                   error=E("error", "BUSY"))),
    ("nack_version", "NACK", 255, dict(ack_seq=255, ack_id=MESSAGE_IDS["DRIVE"],
                                       error=E("error", "VERSION_MISMATCH"))),
    ("log_empty", "LOG", 3, dict(level=0, text="")),
    ("log_info", "LOG", 4, dict(level=1, text="dock lane 2: docked after 512 mm")),
    ("log_max_len", "LOG", 5, dict(level=3, text="".join(chr(ord("A") + i % 26)
                                                         for i in range(80)))),
    ("log_utf8", "LOG", 6, dict(level=2, text="Akku 21 °C — niedrig")),
    ("ping", "PING", 0, {}),
    ("ping_seq_255", "PING", 255, {}),
    ("drive_forward", "DRIVE", 1, dict(left_mm_s=100, right_mm_s=100)),
    ("drive_spin", "DRIVE", 2, dict(left_mm_s=-500, right_mm_s=500)),
    ("drive_i16_limits", "DRIVE", 3, dict(left_mm_s=-32768, right_mm_s=32767)),
    ("drive_zero", "DRIVE", 0, dict(left_mm_s=0, right_mm_s=0)),
    ("stop", "STOP", 9, {}),
    ("move_500", "MOVE", 10, dict(distance_mm=500, speed_mm_s=100, accel_mm_s2=0)),
    ("move_back", "MOVE", 11, dict(distance_mm=-500, speed_mm_s=150, accel_mm_s2=200)),
    ("move_i32_min", "MOVE", 12, dict(distance_mm=-2147483648, speed_mm_s=65535,
                                      accel_mm_s2=65535)),
    ("move_i32_max", "MOVE", 13, dict(distance_mm=2147483647, speed_mm_s=1, accel_mm_s2=1)),
    ("turn_360_ccw", "TURN", 14, dict(angle_mrad=6283, speed_mm_s=100, accel_mm_s2=0)),
    ("turn_90_cw", "TURN", 15, dict(angle_mrad=-1571, speed_mm_s=200, accel_mm_s2=400)),
    ("dock_defaults", "DOCK", 16, dict(speed_mm_s=0, max_distance_mm=0, timeout_ms=0)),
    ("dock_explicit", "DOCK", 17, dict(speed_mm_s=100, max_distance_mm=800, timeout_ms=15000)),
    ("undock", "UNDOCK", 18, dict(distance_mm=500, speed_mm_s=100)),
    ("undock_u16_max", "UNDOCK", 19, dict(distance_mm=65535, speed_mm_s=65535)),
    ("set_param_poll", "SET_PARAM", 20, dict(param=E("param", "POLL_PERIOD_MS"), value=200)),
    ("set_param_wheelbase", "SET_PARAM", 21, dict(param=E("param", "WHEELBASE_UM"),
                                                  value=258000)),
    ("set_param_negative", "SET_PARAM", 22, dict(param=E("param", "CLIFF_THRESHOLD"),
                                                 value=-1)),
    ("get_param", "GET_PARAM", 23, dict(param=E("param", "CLIFF_THRESHOLD"))),
    ("param_watchdog", "PARAM", 24, dict(param=E("param", "WATCHDOG_MS"), value=500)),
    ("param_i32_min", "PARAM", 25, dict(param=255, value=-2147483648)),
    ("set_pose", "SET_POSE", 26, dict(x_mm=-1500, y_mm=1200, heading_mrad=-3141)),
    ("set_pose_limits", "SET_POSE", 27, dict(x_mm=32767, y_mm=-32768, heading_mrad=3141)),
    ("telemetry_typical", "TELEMETRY", 100, dict(
        t_ms=123400, distance_mm=4521, angle_mrad=-6283, x_mm=-812, y_mm=455,
        heading_mrad=1571, battery_mv=15870, current_ma=-1210, charge_mah=2050,
        capacity_mah=2700, temperature_c=27, charging_state=0, bumps_drops=0,
        cliff_left=1520, cliff_front_left=1800, cliff_front_right=1790, cliff_right=410,
        oi_mode=3, fw_state=E("fw_state", "DOCKING"), bad_frames=2, oi_errors=1)),
    ("telemetry_zero", "TELEMETRY", 0, {}),
    ("telemetry_limits", "TELEMETRY", 255, dict(
        t_ms=4294967295, distance_mm=-2147483648, angle_mrad=2147483647, x_mm=-32768,
        y_mm=32767, heading_mrad=-3142, battery_mv=65535, current_ma=-32768,
        charge_mah=65535, capacity_mah=65535, temperature_c=-128, charging_state=5,
        bumps_drops=0x1F, cliff_left=4095, cliff_front_left=0, cliff_front_right=4095,
        cliff_right=0, oi_mode=2, fw_state=E("fw_state", "FAULT"), bad_frames=65535,
        oi_errors=65535)),
    ("event_move_done", "EVENT", 30, dict(code=E("event", "MOVE_DONE"), ref_seq=10,
                                          detail=498)),
    ("event_dock_failed", "EVENT", 31, dict(code=E("event", "DOCK_FAILED"), ref_seq=17,
                                            detail=E("dock_fail", "LOST_LINE"))),
    ("event_watchdog", "EVENT", 32, dict(code=E("event", "WATCHDOG_STOP"), ref_seq=0,
                                         detail=512)),
    ("event_turn_done_negative", "EVENT", 33, dict(code=E("event", "TURN_DONE"), ref_seq=15,
                                                   detail=-1566)),
]


def _raw(name: str, seq: int, payload: bytes, version=None, trailer_bytes: bytes | None = None
         ) -> bytes:
    """A frame of this major with the default trailer, or with `trailer_bytes` verbatim."""
    if trailer_bytes is None:
        return encode_raw(MESSAGE_IDS[name], seq, payload, version)
    body = bytes((PROTOCOL_VERSION[0] << 4 | PROTOCOL_VERSION[1], MESSAGE_IDS[name], seq)) \
        + payload + trailer_bytes
    return cobs_encode(body + crc_bytes(body)) + b"\x00"


def crc_bytes(body: bytes) -> bytes:
    c = crc16(body)
    return bytes((c & 0xFF, c >> 8))


def trailer_json(t: Trailer) -> dict:
    return dict(session=t.session, flags=t.flags, link_id=t.link_id, timestamp=t.timestamp,
                mac_hex=t.mac.hex())


def good_vectors() -> list[dict]:
    out = []
    for name, msg, seq, fields in GOOD:
        trailer = Trailer(0 if name in NO_SESSION else SESSION)
        frame = encode_frame(msg, seq, trailer=trailer, **fields)
        m = decode_frame(frame[:-1])
        assert m.trailer == trailer, name
        out.append(dict(name=name, message=msg, msg_id=MESSAGE_IDS[msg], seq=seq,
                        version=list(PROTOCOL_VERSION), fields=m.fields,
                        trailer=trailer_json(m.trailer),
                        payload_hex=pack_payload(msg, **fields).hex(), frame_hex=frame.hex(),
                        decode_only=False))
    # Frames from a newer minor version of the same major: appended fields this side does
    # not know are ignored, the known ones decode as usual.
    major = PROTOCOL_VERSION[0]
    for name, msg, seq, fields, extra in [
        ("telemetry_from_minor_3", "TELEMETRY", 7, dict(next(g for g in GOOD if g[0] == "telemetry_typical")[3]), b"\x01\x02\x03\x04"),
        ("ack_from_minor_15", "ACK", 8, dict(ack_seq=1, ack_id=2), b"\xff" * 10),
    ]:
        minor = 3 if "minor_3" in name else 15
        payload = pack_payload(msg, **fields) + extra
        frame = _raw(msg, seq, payload, (major, minor))
        m = decode_frame(frame[:-1])
        assert m.version == (major, minor)
        out.append(dict(name=name, message=msg, msg_id=MESSAGE_IDS[msg], seq=seq,
                        version=[major, minor], fields=m.fields,
                        trailer=trailer_json(m.trailer), payload_hex=payload.hex(),
                        frame_hex=frame.hex(), decode_only=True))
    return out


def bad_vectors() -> list[dict]:
    major = PROTOCOL_VERSION[0]
    move = encode_frame("MOVE", 5, distance_mm=500, speed_mm_s=100)
    ping = encode_frame("PING", 6)
    stop = encode_frame("STOP", 7)
    move_body = bytes((PROTOCOL_VERSION[0] << 4 | PROTOCOL_VERSION[1], MESSAGE_IDS["MOVE"], 5)) \
        + pack_payload("MOVE", distance_mm=500, speed_mm_s=100) + Trailer().encode()
    crc = crc16(move_body)
    good_crc = bytes((crc & 0xFF, crc >> 8))

    def flip_crc() -> bytes:
        return cobs_encode(move_body + bytes((good_crc[0] ^ 0x01, good_crc[1]))) + b"\x00"

    def flip_payload_bit() -> bytes:
        body = bytearray(move_body)
        body[4] ^= 0x40
        return cobs_encode(bytes(body) + good_crc) + b"\x00"

    log_hdr = bytes((PROTOCOL_VERSION[0] << 4, MESSAGE_IDS["LOG"], 9))
    info_v2 = pack_payload("INFO", proto_major=major + 1, proto_minor=1, fw_major=2, fw_minor=0,
                           fw_patch=3, robot_id=4, oi_model=2, capabilities=0x1F)
    # (name, doc, stream bytes, expected results, single-frame error or None)
    cases: list[tuple[str, str, bytes, list[str], str | None]] = [
        ("bad_crc", "CRC low byte flipped", flip_crc(), ["crc"], "crc"),
        ("bad_crc_payload_bit", "one payload bit flipped, CRC of the original",
         flip_payload_bit(), ["crc"], "crc"),
        ("crc_big_endian", "CRC sent big-endian instead of little-endian",
         cobs_encode(move_body + good_crc[::-1]) + b"\x00", ["crc"], "crc"),
        ("move_payload_short", "MOVE with 7 of its 8 payload bytes, CRC valid",
         _raw("MOVE", 5, pack_payload("MOVE", distance_mm=1)[:7]), ["length"], "length"),
        ("telemetry_payload_short", "TELEMETRY one byte short, CRC valid",
         _raw("TELEMETRY", 1, pack_payload("TELEMETRY")[:-1]), ["length"], "length"),
        ("hello_payload_short", "HELLO with only host_major",
         _raw("HELLO", 0, b"\x01"), ["length"], "length"),
        ("log_text_over_max", "LOG text of 81 bytes, max_len is 80",
         _raw("LOG", 9, b"\x01\x51" + b"x" * 81), ["length"], "length"),
        ("log_text_past_end", "LOG text length 10 with 5 bytes present",
         _raw("LOG", 9, b"\x01\x0a" + b"hello"), ["length"], "length"),
        ("log_missing_text", "LOG with level only, no length byte",
         _raw("LOG", 9, b"\x01"), ["length"], "length"),
        ("unknown_id_7f", "message id 0x7F is not defined",
         encode_raw(0x7F, 1, b"\x01\x02"), ["unknown_id"], "unknown_id"),
        ("unknown_id_00", "message id 0x00 is not defined",
         encode_raw(0x00, 1, b""), ["unknown_id"], "unknown_id"),
        ("truncated_whole_block", "MOVE missing its last COBS block (3 bytes): well-formed "
         "COBS, wrong CRC", move[:-4] + b"\x00", ["crc"], "crc"),
        ("truncated_mid_block", "MOVE missing its last 2 bytes: the last COBS block is cut",
         move[:-3] + b"\x00", ["cobs"], "cobs"),
        ("truncated_to_header", "only a 3-byte header and no CRC",
         cobs_encode(move_body[:3]) + b"\x00", ["short"], "short"),
        ("single_byte", "a lone 0x01 code byte: decodes to nothing",
         b"\x01\x00", ["short"], "short"),
        ("future_major_move", "MOVE framed as protocol major+1",
         _raw("MOVE", 5, pack_payload("MOVE", distance_mm=500), (major + 1, 0)),
         ["version"], "version"),
        ("future_major_info", "INFO from a major+1 firmware: a version error whose frozen "
         "layout still decodes", _raw("INFO", 0, info_v2, (major + 1, 1)), ["version"],
         "version"),
        ("major_zero", "frame of protocol 0.9", encode_raw(MESSAGE_IDS["PING"], 0, b"", (0, 9)),
         ["version"], "version"),
        ("future_major_bad_crc", "a major+1 frame with a bad CRC is noise, not a version",
         cobs_encode(bytes(((major + 1) << 4, MESSAGE_IDS["PING"], 0)) + b"\x55\x55") + b"\x00",
         ["crc"], "crc"),
        ("no_trailer", "a PING of this major with no link trailer (header + CRC only)",
         cobs_encode(bytes((major << 4 | PROTOCOL_VERSION[1], MESSAGE_IDS["PING"], 1)) + crc_bytes(
             bytes((major << 4 | PROTOCOL_VERSION[1], MESSAGE_IDS["PING"], 1)))) + b"\x00",
         ["trailer"], "trailer"),
        ("signed_without_signature", "flags say SIGNED, but only session + flags follow the "
         "header", _raw("PING", 1, b"", trailer_bytes=b"\x17\x5a\x01"), ["trailer"], "trailer"),
        ("unsigned_payload_over_max", "an unsigned frame with 100 payload bytes (only a "
         "signature could make it that long)", _raw("LOG", 1, b"", trailer_bytes=b"\x41" * 100 +
                                                    b"\x17\x5a\x00"), ["trailer"], "trailer"),
        ("cobs_block_past_end", "code byte 0x05 with only 2 data bytes",
         b"\x05\x11\x22\x00", ["cobs"], "cobs"),
        ("too_long_150", "150 non-zero bytes before a delimiter",
         bytes([0x42]) * 150 + b"\x00", ["too_long"], "too_long"),
        (f"too_long_{MAX_ENCODED + 1}", f"{MAX_ENCODED + 1} non-zero bytes: one more than "
         f"the longest frame", bytes([0x67]) * (MAX_ENCODED + 1) + b"\x00", ["too_long"],
         "too_long"),
        (f"longest_non_frame_{MAX_ENCODED}", f"{MAX_ENCODED} non-zero bytes pass the length "
         f"check, fail COBS", bytes([0x67]) * MAX_ENCODED + b"\x00", ["cobs"], "cobs"),
        ("garbage_between_frames", "MOVE, line noise, PING: both good frames survive",
         move + b"\x13\x37\xde\xad\xbe\xef" + b"\x00" + ping, ["MOVE", "cobs", "PING"], None),
        ("boot_text_then_frame", "Create boot text on the line, then a frame",
         b"bl-start\r\nSTR730\r\n2006-10-11-1412-L\r\n" + b"\x00" + stop,
         ["cobs", "STOP"], None),
        ("short_boot_text_then_frame", "short text line, then a frame",
         b"battery 88%\r\n\x00" + stop, ["cobs", "STOP"], None),
        ("over_long_then_resync", "an endless run of bytes, then a good frame",
         bytes(range(1, 256)) + b"\x00" + ping, ["too_long", "PING"], None),
        ("empty_frames_ignored", "extra delimiters between frames are not errors",
         b"\x00\x00" + ping + b"\x00\x00\x00" + stop, ["PING", "STOP"], None),
        ("truncated_then_next", "a MOVE cut short runs into a PING: the merged frame fails, "
         "the stream resyncs at the next delimiter", move[:6] + ping + stop, ["crc", "STOP"],
         None),
    ]
    # A 0x00 inside data given to a whole-frame decoder (a stream would split there).
    cases.append(("zero_inside_frame", "a 0x00 inside the bytes handed to decode_frame",
                  move[:5] + b"\x00" + move[5:], [], "cobs"))

    out = []
    for name, doc, stream, results, single in cases:
        got = []
        for r in StreamDecoder().feed(stream):
            got.append(r.code if isinstance(r, ProtocolError) else r.name)
        if name == "zero_inside_frame":
            results = got  # the stream view of this one is incidental
        if got != results:
            raise SystemExit(f"gen_vectors: {name}: stream decoder gave {got}, "
                             f"expected {results}")
        v = dict(name=name, doc=doc, stream_hex=stream.hex(), results=results)
        if single is not None:
            frame = stream[:-1] if name != "zero_inside_frame" else stream
            try:
                decode_frame(frame)
                raise SystemExit(f"gen_vectors: {name}: decoded without error")
            except VersionMismatch as e:
                assert single == "version", name
                v["peer_version"] = [e.peer_major, e.peer_minor]
                if e.info is not None:
                    v["peer_info"] = e.info
            except ProtocolError as e:
                if e.code != single:
                    raise SystemExit(f"gen_vectors: {name}: got {e.code}, expected {single}")
            v["frame_hex"] = frame.hex()
            v["error"] = single
        out.append(v)
    return out


SIGN_KEY = bytes(range(0x40, 0x60))  # the vectors' key: 32 bytes 40 41 .. 5F


def _signed(name: str, seq: int, link_id: int, timestamp: int, session: int = SESSION,
            key: bytes = SIGN_KEY, **fields) -> tuple[bytes, bytes]:
    """(wire frame, MAC input) of a frame signed under key."""
    msg_id = MESSAGE_IDS[name]
    head = bytes((PROTOCOL_VERSION[0] << 4 | PROTOCOL_VERSION[1], msg_id, seq)) \
        + pack_payload(name, **fields)
    t = Trailer(session, True, link_id, timestamp)
    t = Trailer(session, True, link_id, timestamp, frame_mac(key, head, t))
    return encode_raw(msg_id, seq, head[3:], trailer=t), mac_input(head, t)


def signed_vectors() -> list[dict]:
    ts = 0x2F1A_5B3C_4D5E  # a 2026 host timestamp (10 us since 2015)
    cases = [
        ("move_signed", "a host MOVE, signed", "MOVE", 12, LINK_HOST, ts, {},
         dict(distance_mm=500, speed_mm_s=100), True),
        ("stop_signed", "a host STOP, the smallest signed frame", "STOP", 13, LINK_HOST, ts + 1,
         {}, {}, True),
        ("set_param_signed", "a host SET_PARAM of SPEED_CAP_MM_S", "SET_PARAM", 14, LINK_HOST,
         ts + 2, {}, dict(param=E("param", "SPEED_CAP_MM_S"), value=150), True),
        ("telemetry_signed", "a robot TELEMETRY (link 1), the longest fixed frame", "TELEMETRY", 3,
         LINK_AGV, 0x10000001, {}, dict(t_ms=123456, distance_mm=-5, battery_mv=15800), True),
        ("info_signed_no_session", "a robot INFO before any session (session 0)", "INFO", 0,
         LINK_AGV, 1, dict(session=0), dict(proto_major=2, robot_id=3, keyed=1), True),
        ("ts_max", "the largest timestamp", "PING", 200, LINK_HOST, (1 << 48) - 1, {}, {}, True),
        ("wrong_key", "a MOVE signed under another key", "MOVE", 12, LINK_HOST, ts,
         dict(key=bytes(32)), dict(distance_mm=500, speed_mm_s=100), False),
    ]
    out = []
    for name, doc, msg, seq, link, t, kw, fields, valid in cases:
        frame, covered = _signed(msg, seq, link, t, **kw, **fields)
        out.append(dict(name=name, doc=doc, message=msg, link_id=link, frame_hex=frame.hex(),
                        mac_input_hex=covered.hex(), valid=valid))
    # The same robot frame presented as a host frame (a reflection): the MAC is right for
    # link 1, so a receiver expecting link 0 must refuse it.
    frame, covered = _signed("ACK", 9, LINK_AGV, ts, ack_seq=12, ack_id=MESSAGE_IDS["MOVE"])
    out.append(dict(name="reflected_as_host", doc="a robot ACK offered as a host frame",
                    message="ACK", link_id=LINK_HOST, frame_hex=frame.hex(),
                    mac_input_hex=covered.hex(), valid=False))
    # One payload bit changed after signing (CRC recomputed): the MAC no longer matches.
    good, _ = _signed("MOVE", 12, LINK_HOST, ts, distance_mm=500, speed_mm_s=100)
    body = bytearray(cobs_decode(good[:-1])[:-2])
    body[3] ^= 0x01
    out.append(dict(name="payload_bit_flipped", doc="a signed MOVE with one payload bit "
                    "flipped and its CRC fixed up", message="MOVE", link_id=LINK_HOST,
                    frame_hex=(cobs_encode(bytes(body) + crc_bytes(bytes(body))) + b"\x00").hex(),
                    mac_input_hex="", valid=False))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="write protocol/vectors/{good,bad}.json")
    ap.add_argument("--check", action="store_true", help="exit 1 if the files would change")
    args = ap.parse_args(argv)
    files = {
        HERE / "good.json": {"version": list(PROTOCOL_VERSION), "vectors": good_vectors()},
        HERE / "bad.json": {"version": list(PROTOCOL_VERSION), "vectors": bad_vectors()},
        HERE / "signed.json": {"version": list(PROTOCOL_VERSION), "key_hex": SIGN_KEY.hex(),
                               "vectors": signed_vectors()},
    }
    stale = []
    for path, data in files.items():
        text = json.dumps(data, indent=1, ensure_ascii=False) + "\n"
        if (path.read_text(encoding="utf-8") if path.exists() else "") != text:
            stale.append(path.name)
            if not args.check:
                path.write_text(text, encoding="utf-8")
    counts = {p.name: len(d["vectors"]) for p, d in files.items()}
    if args.check and stale:
        print(f"gen_vectors: {stale} out of date", file=sys.stderr)
        return 1
    print(f"gen_vectors: {counts}" + (f", wrote {stale}" if stale and not args.check else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
