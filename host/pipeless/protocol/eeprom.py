"""The AGV's EEPROM record (firmware/src/pl_eeprom.h): robot id, OI model, signing key and
the timestamp high-water mark, as `pipeless agv key` writes it for avrdude and the
simulators load it into their emulated EEPROM.

    0 0xA5 | 1 robot id | 2 OI model | 3 0x5A (key set) | 4..35 key | 36 CRC-16 of 3..35
    38 mark slot A (u48 + CRC-16) | 46 mark slot B
"""

from __future__ import annotations

from .framing import crc16

ID_MAGIC = 0xA5
KEY_MAGIC = 0x5A
KEY_AT, CRC_AT, MARK_AT, SLOT_LEN, RECORD_LEN = 4, 36, 38, 8, 54
KEY_LEN = 32


def _slot(mark: int) -> bytes:
    raw = mark.to_bytes(6, "little")
    c = crc16(raw)
    return raw + bytes((c & 0xFF, c >> 8))


def eeprom_image(robot_id: int, oi_model: int, key: bytes | None, mark: int = 0) -> bytes:
    """The record's RECORD_LEN bytes. mark: the first timestamp high-water mark (a fresh
    key gets the host's clock now, so no frame signed before the write is ever taken)."""
    if not 1 <= robot_id <= 254:
        raise ValueError(f"robot id {robot_id} outside 1..254")
    if oi_model not in (1, 2):
        raise ValueError(f"OI model {oi_model}: 1 (Create 1) or 2 (Create 2)")
    img = bytearray(b"\xff" * RECORD_LEN)
    img[0:3] = bytes((ID_MAGIC, robot_id, oi_model))
    if key is not None:
        if len(key) != KEY_LEN:
            raise ValueError(f"a signing key is {KEY_LEN} bytes, got {len(key)}")
        img[3] = KEY_MAGIC
        img[KEY_AT:KEY_AT + KEY_LEN] = key
        c = crc16(bytes(img[3:CRC_AT]))
        img[CRC_AT:CRC_AT + 2] = bytes((c & 0xFF, c >> 8))
        img[MARK_AT:MARK_AT + SLOT_LEN] = _slot(mark)
    return bytes(img)


def read_mark(img: bytes) -> int | None:
    """The newest valid timestamp mark in an EEPROM image, None when there is none."""
    best = None
    for at in (MARK_AT, MARK_AT + SLOT_LEN):
        raw = img[at:at + 6]
        if len(img) >= at + SLOT_LEN and crc16(raw) == img[at + 6] | (img[at + 7] << 8):
            v = int.from_bytes(raw, "little")
            best = v if best is None else max(best, v)
    return best


def intel_hex(data: bytes, line_len: int = 16) -> str:
    """Intel HEX text of data at address 0 (avrdude -U eeprom:w:FILE:i)."""
    lines = []
    for off in range(0, len(data), line_len):
        chunk = data[off:off + line_len]
        rec = bytes((len(chunk), off >> 8, off & 0xFF, 0)) + chunk
        lines.append(":" + rec.hex().upper() + f"{(-sum(rec)) & 0xFF:02X}")
    lines.append(":00000001FF")
    return "\n".join(lines) + "\n"
