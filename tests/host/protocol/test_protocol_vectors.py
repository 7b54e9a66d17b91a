"""The Python codec against every golden vector in protocol/vectors, byte for byte."""

import json
from pathlib import Path

import pytest

from pipeless.protocol import (
    PROTOCOL_VERSION, ProtocolError, StreamDecoder, Trailer, VersionMismatch, decode_frame,
    encode_frame, pack_payload,
)


def trailer(j: dict) -> Trailer:
    return Trailer(j["session"], bool(j["flags"] & 1), j["link_id"], j["timestamp"],
                   bytes.fromhex(j["mac_hex"]))

VECTORS = Path(__file__).resolve().parents[3] / "protocol" / "vectors"
GOOD = json.loads((VECTORS / "good.json").read_text(encoding="utf-8"))
BAD = json.loads((VECTORS / "bad.json").read_text(encoding="utf-8"))


def test_vector_counts_and_coverage():
    from pipeless.protocol import MESSAGE_IDS
    assert len(GOOD["vectors"]) >= 30
    assert len(BAD["vectors"]) >= 15
    assert tuple(GOOD["version"]) == PROTOCOL_VERSION
    assert {v["message"] for v in GOOD["vectors"]} == set(MESSAGE_IDS)
    codes = {v.get("error") for v in BAD["vectors"]} | {
        r for v in BAD["vectors"] for r in v["results"]}
    for code in ("too_long", "cobs", "short", "crc", "version", "trailer", "unknown_id",
                 "length"):
        assert code in codes


@pytest.mark.parametrize("v", [v for v in GOOD["vectors"] if not v["decode_only"]],
                         ids=lambda v: v["name"])
def test_good_encode(v):
    assert pack_payload(v["message"], **v["fields"]).hex() == v["payload_hex"]
    assert encode_frame(v["message"], v["seq"], trailer=trailer(v["trailer"]),
                        **v["fields"]).hex() == v["frame_hex"]


@pytest.mark.parametrize("v", GOOD["vectors"], ids=lambda v: v["name"])
def test_good_decode(v):
    frame = bytes.fromhex(v["frame_hex"])
    assert frame[-1] == 0
    m = decode_frame(frame[:-1])
    assert (m.name, m.msg_id, m.seq) == (v["message"], v["msg_id"], v["seq"])
    assert list(m.version) == v["version"]
    assert m.fields == v["fields"]
    assert m.trailer == trailer(v["trailer"])


def test_good_as_one_stream_in_odd_chunks():
    data = b"".join(bytes.fromhex(v["frame_hex"]) for v in GOOD["vectors"])
    dec = StreamDecoder()
    out = []
    for i in range(0, len(data), 7):
        out += dec.feed(data[i:i + 7])
    assert [m.name for m in out] == [v["message"] for v in GOOD["vectors"]]
    assert dec.stats.frames == len(GOOD["vectors"]) and dec.stats.errors == 0


@pytest.mark.parametrize("v", BAD["vectors"], ids=lambda v: v["name"])
def test_bad_stream(v):
    got = StreamDecoder().feed(bytes.fromhex(v["stream_hex"]))
    assert [r.code if isinstance(r, ProtocolError) else r.name for r in got] == v["results"]
    for r in got:
        if isinstance(r, ProtocolError):
            assert str(r)  # a message that says what and where
            assert r.offset is not None


@pytest.mark.parametrize("v", [v for v in BAD["vectors"] if "frame_hex" in v],
                         ids=lambda v: v["name"])
def test_bad_whole_frame(v):
    with pytest.raises(ProtocolError) as exc:
        decode_frame(bytes.fromhex(v["frame_hex"]))
    assert exc.value.code == v["error"]
    if "peer_version" in v:
        assert isinstance(exc.value, VersionMismatch)
        assert [exc.value.peer_major, exc.value.peer_minor] == v["peer_version"]
        assert exc.value.info == v.get("peer_info")


def test_vectors_match_generator():
    """The committed vectors are what gen_vectors.py produces (regenerate when not)."""
    import subprocess
    import sys
    r = subprocess.run([sys.executable, str(VECTORS / "gen_vectors.py"), "--check"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


SIGNED = json.loads((VECTORS / "signed.json").read_text(encoding="utf-8"))


def test_signed_vectors_cover_accept_and_refuse():
    assert {v["valid"] for v in SIGNED["vectors"]} == {True, False}
    assert {v["link_id"] for v in SIGNED["vectors"]} == {0, 1}


@pytest.mark.parametrize("v", SIGNED["vectors"], ids=lambda v: v["name"])
def test_signed_vector(v):
    from pipeless.protocol.signing import mac_input, signature_valid
    key = bytes.fromhex(SIGNED["key_hex"])
    m = decode_frame(bytes.fromhex(v["frame_hex"])[:-1])
    assert m.name == v["message"] and m.trailer.signed
    assert signature_valid(key, m, v["link_id"]) == v["valid"]
    if v["mac_input_hex"]:
        assert mac_input(m.raw, m.trailer).hex() == v["mac_input_hex"]
