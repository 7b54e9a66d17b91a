"""Signing key files: one robot's 32-byte secret key as 64 hex digits on one line (lines
starting with # are comments). Plant files name these files (`key_file:`, relative to the
plant file), never the keys themselves; `pipeless agv key` writes them (mode 0600)."""

from __future__ import annotations

import os
import secrets
from pathlib import Path

KEY_LEN = 32


class KeyFileError(ValueError):
    """A key file is missing, unreadable or not a key; the message names the file (and line)."""


def read_key_file(path: str | Path) -> bytes:
    p = Path(path)
    try:
        text = p.read_text(encoding="ascii")
    except FileNotFoundError:
        raise KeyFileError(f"{p}: no such key file (create one with `pipeless agv key "
                           f"--new --key-file {p} --robot-id N`)") from None
    except (OSError, UnicodeDecodeError) as exc:
        why = exc.strerror if isinstance(exc, OSError) else "not ASCII text"
        raise KeyFileError(f"{p}: cannot read key file: {why}") from None
    found = []
    for lineno, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        if s and not s.startswith("#"):
            found.append((lineno, s))
    if len(found) != 1:
        raise KeyFileError(f"{p}: a key file holds one line of {2 * KEY_LEN} hex digits, found "
                           f"{len(found)} non-comment lines")
    lineno, s = found[0]
    try:
        key = bytes.fromhex(s)
    except ValueError:
        key = b""
    if len(key) != KEY_LEN:
        raise KeyFileError(f"{p}:{lineno}: expected {2 * KEY_LEN} hex digits (a {KEY_LEN}-byte "
                           f"key), got {len(s)} characters")
    return key


def new_key() -> bytes:
    return secrets.token_bytes(KEY_LEN)


def write_key_file(path: str | Path, key: bytes, comment: str = "") -> None:
    """Write key to path, readable by its owner only; refuses to overwrite a file."""
    p = Path(path)
    if len(key) != KEY_LEN:
        raise KeyFileError(f"{p}: a key is {KEY_LEN} bytes, got {len(key)}")
    body = (f"# {comment}\n" if comment else "") + key.hex() + "\n"
    try:
        fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        raise KeyFileError(f"{p}: exists already; a key file is never overwritten (use it, "
                           f"or remove it first)") from None
    except OSError as exc:
        raise KeyFileError(f"{p}: cannot create key file: {exc.strerror}") from None
    with os.fdopen(fd, "w", encoding="ascii") as f:
        f.write(body)
