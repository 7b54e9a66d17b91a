"""COBS and CRC-16/CCITT-FALSE, the byte-level layer under the codec."""

from __future__ import annotations

import binascii

from .errors import ProtocolError


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF); crc16(b"123456789") == 0x29B1."""
    return binascii.crc_hqx(data, 0xFFFF)


def cobs_encode(data: bytes) -> bytes:
    """COBS-encode data; the result contains no 0x00 (the delimiter is not added)."""
    if len(data) < 254:
        # Every protocol frame: blocks are just the zero-separated parts.
        out = bytearray()
        for part in data.split(b"\x00"):
            out.append(len(part) + 1)
            out += part
        return bytes(out)
    out = bytearray([0])
    code_at, code = 0, 1
    for b in data:
        if code == 0xFF:  # close a full block only when more input follows (minimal form)
            out[code_at] = code
            code_at, code = len(out), 1
            out.append(0)
        if b:
            out.append(b)
            code += 1
        else:
            out[code_at] = code
            code_at, code = len(out), 1
            out.append(0)
    out[code_at] = code
    return bytes(out)


def cobs_decode(data: bytes) -> bytes:
    """Decode COBS bytes given without the delimiter; ProtocolError('cobs') if malformed."""
    if 0 in data:
        raise ProtocolError("cobs", f"COBS error: 0x00 inside a frame at byte {data.index(0)}")
    out = bytearray()
    i, n = 0, len(data)
    while i < n:
        code = data[i]
        end = i + code
        if end > n:
            raise ProtocolError(
                "cobs", f"COBS error: block at byte {i} needs {code - 1} bytes, "
                        f"only {n - i - 1} left")
        out += data[i + 1:end]
        if code != 0xFF and end < n:
            out.append(0)
        i = end
    return bytes(out)
