"""StreamDecoder: split a byte stream at 0x00 delimiters and decode each frame.

Errors are returned in the result list, never raised, so a link survives garbage, boot
text and truncated frames; after a bad frame decoding resumes at the next delimiter.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

from .codec import Codec, Message
from .errors import ProtocolError


@dataclass
class StreamStats:
    bytes: int = 0
    frames: int = 0  # good frames decoded
    errors: int = 0  # bad frames (any code)
    by_code: Counter = field(default_factory=Counter)  # error code -> count


class StreamDecoder:
    def __init__(self, codec: Codec | None = None) -> None:
        if codec is None:
            from . import default_codec
            codec = default_codec()
        self.codec = codec
        self.stats = StreamStats()
        self._pending = b""  # bytes since the last delimiter
        self._start = 0  # stream offset of _pending[0]
        self._discarding = False  # an over-long frame is being skipped

    def _error(self, out: list, err: ProtocolError) -> None:
        self.stats.errors += 1
        self.stats.by_code[err.code] += 1
        out.append(err)

    def feed(self, data: bytes) -> list[Message | ProtocolError]:
        """Decode every frame completed by `data`; returns messages and errors in order."""
        out: list[Message | ProtocolError] = []
        self.stats.bytes += len(data)
        codec = self.codec
        limit = codec.max_encoded
        parts = (self._pending + bytes(data)).split(b"\x00")
        pos = self._start
        for chunk in parts[:-1]:
            start, pos = pos, pos + len(chunk) + 1
            if self._discarding:
                self._discarding = False  # the over-long frame was reported already
                continue
            if not chunk:
                continue  # empty frame: idle line or sync byte
            try:
                msg = codec.decode_frame(chunk, offset=start)
            except ProtocolError as e:
                self._error(out, e)
                continue
            except Exception as e:  # never let a codec bug kill a link
                self._error(out, ProtocolError("cobs", f"undecodable frame at stream byte "
                                                       f"{start}: {e!r}", offset=start))
                continue
            self.stats.frames += 1
            out.append(msg)
        rest = parts[-1]
        if self._discarding:
            pos += len(rest)
            rest = b""
        elif len(rest) > limit:
            self._error(out, ProtocolError(
                "too_long", f"frame at stream byte {pos} exceeds {limit} bytes without a "
                            f"delimiter; skipping to the next 0x00", offset=pos))
            self._discarding = True
            pos += len(rest)
            rest = b""
        self._pending = rest
        self._start = pos
        return out
