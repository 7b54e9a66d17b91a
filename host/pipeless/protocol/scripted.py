"""ScriptedHost: the session bookkeeping of a host that speaks frames directly (benches,
differential tests, tools) instead of through pipeless.agv.AgvClient.

    host = ScriptedHost()
    transport.write(host.hello())                 # opens a session
    for m in decoder.feed(transport.read()): host.observe(m)   # takes the id from INFO
    transport.write(host.frame("MOVE", distance_mm=500, speed_mm_s=100))
"""

from __future__ import annotations

from typing import Any

from . import PROTOCOL_VERSION, encode_frame
from .codec import Message, Trailer


class ScriptedHost:
    def __init__(self, nonce: int = 1, key: bytes | None = None) -> None:
        """key: sign every frame with it (a keyed robot); robot frames then move the
        signer's clock (observe)."""
        from .signing import LinkSigner
        from . import default_codec
        self.signer = LinkSigner(key, default_codec()) if key is not None else None
        self.nonce = nonce & 0xFFFFFFFF
        self.session = 0        # from the last INFO; 0 until then
        self.seq = 0

    def next_seq(self) -> int:
        self.seq = self.seq % 255 + 1
        return self.seq

    def hello(self) -> bytes:
        """A HELLO with this host's nonce (repeats get the same session)."""
        fields = dict(host_major=PROTOCOL_VERSION[0], host_minor=PROTOCOL_VERSION[1],
                      host_nonce=self.nonce)
        if self.signer is not None:
            return self.signer.encode("HELLO", self.next_seq(), 0, **fields)
        return encode_frame("HELLO", self.next_seq(), **fields)

    def frame(self, name: str, **fields: Any) -> bytes:
        """The next frame of this session; its seq is `self.seq` afterwards."""
        if self.signer is not None:
            return self.signer.encode(name, self.next_seq(), self.session, **fields)
        return encode_frame(name, self.next_seq(), trailer=Trailer(self.session), **fields)

    def observe(self, msg: Message) -> None:
        if self.signer is not None:
            self.signer.check(msg)
        if msg.name == "INFO" and msg.fields.get("session_id"):
            self.session = msg.fields["session_id"]
