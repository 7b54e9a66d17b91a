"""Signed frames (protocol/SPEC.md, section 3 "Signed frames"): the MAC, the link ids, and the per-link
signer and checker the host uses.

    mac = HMAC-SHA256(key, header | payload | link_id | timestamp u48 | session u16 | flags)[:6]

i.e. every byte before the CRC except the MAC itself. LINK_HOST marks frames from the host
to an AGV, LINK_AGV frames from an AGV; a receiver refuses the other, so nobody can reflect
a robot's frame back as a command. Timestamps rise strictly per direction: the host counts
in 10 us since 2015-01-01 UTC (as MAVLink 2 does), never behind the last robot timestamp it
saw, so a robot that rebooted (and restarted its clock at its persisted high-water mark) is
caught up by the first INFO.
"""

from __future__ import annotations

import hashlib
import hmac
import struct
import time
from dataclasses import dataclass

from .codec import FLAG_SIGNED, Codec, Message, Trailer

KEY_LEN = 32
MAC_LEN = 6
LINK_HOST = 0
LINK_AGV = 1
TS_MAX = (1 << 48) - 1
_EPOCH_2015 = 1420070400  # 2015-01-01T00:00:00Z in Unix seconds


def mac_input(header_payload: bytes, trailer: Trailer) -> bytes:
    """The bytes a signature covers (header | payload | link_id | timestamp | session |
    flags)."""
    return (header_payload + bytes((trailer.link_id,)) + trailer.timestamp.to_bytes(6, "little")
            + struct.pack("<HB", trailer.session, FLAG_SIGNED))


def frame_mac(key: bytes, header_payload: bytes, trailer: Trailer) -> bytes:
    return hmac.new(key, mac_input(header_payload, trailer), hashlib.sha256).digest()[:MAC_LEN]


def signature_valid(key: bytes, msg: Message, link_id: int) -> bool:
    """True when msg is signed for link_id and its MAC verifies under key."""
    t = msg.trailer
    if not t.signed or t.link_id != link_id:
        return False
    return hmac.compare_digest(frame_mac(key, msg.raw, t), t.mac)


def wall_timestamp() -> int:
    """Now in 10 us units since 2015-01-01 UTC."""
    return max(0, int((time.time() - _EPOCH_2015) * 100_000))


@dataclass
class LinkSigner:
    """One host's signing state for one robot's link: signs its frames, checks the robot's.

    check() returns None for a frame to accept, else why it is refused ('unsigned',
    'bad signature', 'replayed'); an accepted robot timestamp moves this host's clock past it.
    """

    key: bytes
    codec: Codec
    ts: int = 0            # the last timestamp this host signed with
    robot_ts: int = 0      # the newest robot timestamp accepted

    def __post_init__(self) -> None:
        if len(self.key) != KEY_LEN:
            raise ValueError(f"a signing key is {KEY_LEN} bytes, got {len(self.key)}")

    def next_timestamp(self) -> int:
        self.ts = min(TS_MAX, max(self.ts + 1, self.robot_ts + 1, wall_timestamp()))
        return self.ts

    def encode(self, name: str, seq: int, session: int, **fields) -> bytes:
        """Wire bytes of a signed host frame."""
        lay = self.codec.by_name[name]
        payload = self.codec.pack_payload(name, **fields)
        return self.encode_raw(lay.spec.msg_id, seq, payload, session)

    def encode_raw(self, msg_id: int, seq: int, payload: bytes, session: int) -> bytes:
        head = self.codec.header(msg_id, seq) + payload
        t = Trailer(session, True, LINK_HOST, self.next_timestamp())
        t = Trailer(session, True, LINK_HOST, t.timestamp, frame_mac(self.key, head, t))
        return self.codec.encode_raw(msg_id, seq, payload, trailer=t)

    def check(self, msg: Message) -> str | None:
        t = msg.trailer
        if not t.signed:
            return "unsigned"
        if not signature_valid(self.key, msg, LINK_AGV):
            return "bad signature"
        if t.timestamp <= self.robot_ts:
            return "replayed"
        self.robot_ts = t.timestamp
        return None
