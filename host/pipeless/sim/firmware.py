"""Firmware in the loop: a ctypes binding of firmware/sil/pipeless_fw_abi.h.

Two libraries implement that ABI, both found in pipeless/native/ (model/resources.py):
libpipeless_sil.so (the portable C core built for the host; the package build and
`make sil` compile it) and libpipeless_avrsim.so (the real AVR image under simavr, a
developer build: `make avrsim`). `firmware=` picks one by target name or takes a path to any library with the ABI;
the environment variables PIPELESS_FW_SIL / PIPELESS_FW_AVR override a target's path.

Each instance loads its own private copy of the library, so firmware that keeps its
state in C globals (as code written for one microcontroller does) still gives one
independent robot per instance.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import tempfile
from pathlib import Path

from ..model.resources import NATIVE_DIR

ABI_VERSION = 2
TARGETS = {
    "sil": (NATIVE_DIR / "libpipeless_sil.so", "`pip install` the package, or `make sil` in a checkout"),
    "avr": (NATIVE_DIR / "libpipeless_avrsim.so", "`make avrsim` in a checkout (a developer build)"),
}


class FirmwareError(RuntimeError):
    """The firmware library is missing, has another ABI, or refused to start."""


class _Config(ctypes.Structure):
    _fields_ = [
        ("robot_id", ctypes.c_uint8),
        ("oi_model", ctypes.c_uint8),
        ("radio_baud", ctypes.c_uint32),
        ("oi_baud", ctypes.c_uint32),
        ("elf_path", ctypes.c_char_p),
        ("eeprom", ctypes.c_char_p),
        ("eeprom_len", ctypes.c_uint32),
    ]


def library_path(firmware: str) -> Path:
    """The shared library for a target name ("sil", "avr") or an explicit path."""
    if firmware in TARGETS:
        path, how = TARGETS[firmware]
        override = os.environ.get(f"PIPELESS_FW_{firmware.upper()}")
        if override:
            path = Path(override)
        if not path.exists():
            raise FirmwareError(f"firmware target {firmware!r}: {path} does not exist; build it with {how}")
        return path
    path = Path(firmware)
    if not path.exists():
        raise FirmwareError(f"firmware library {firmware!r} does not exist (targets: {', '.join(TARGETS)})")
    return path


def default_elf_path() -> str | None:
    """The AVR image for the simavr target (PIPELESS_AVR_ELF overrides)."""
    env = os.environ.get("PIPELESS_AVR_ELF")
    if env:
        return env
    cand = NATIVE_DIR / "pipeless.elf"   # `make firmware` copies the Mega image here
    return str(cand) if cand.exists() else None


def _load_private(path: Path) -> ctypes.CDLL:
    tmpdir = tempfile.mkdtemp(prefix="pipeless-fw-")
    copy = Path(tmpdir) / path.name
    try:
        shutil.copyfile(path, copy)
        lib = ctypes.CDLL(str(copy), mode=os.RTLD_LOCAL | os.RTLD_NOW)
    except OSError as exc:
        raise FirmwareError(f"cannot load firmware library {path}: {exc}") from None
    finally:
        # The mapping stays valid after the file is gone (Linux).
        shutil.rmtree(tmpdir, ignore_errors=True)
    return lib


class Firmware:
    """One firmware instance (one robot's Mega)."""

    def __init__(self, firmware: str, robot_id: int, oi_model: int, radio_baud: int = 57600,
                 oi_baud: int | None = None, elf_path: str | None = None,
                 eeprom: bytes | None = None, start_s: float = 0.0) -> None:
        """eeprom: the robot's EEPROM at power-on (pipeless.protocol.eeprom: key and
        timestamp mark); None = erased. A reboot passes the previous instance's eeprom().
        start_s: the simulated time this instance powers on (its own clock starts at 0)."""
        self.start_s = start_s
        path = library_path(firmware)
        lib = _load_private(path)
        try:
            lib.pl_fw_abi_version.restype = ctypes.c_int
            lib.pl_fw_create.restype = ctypes.c_void_p
            lib.pl_fw_create.argtypes = [ctypes.POINTER(_Config)]
            lib.pl_fw_destroy.argtypes = [ctypes.c_void_p]
            lib.pl_fw_last_error.restype = ctypes.c_char_p
            for name in ("pl_fw_radio_rx", "pl_fw_oi_rx"):
                getattr(lib, name).argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_size_t]
                getattr(lib, name).restype = None
            lib.pl_fw_advance.argtypes = [ctypes.c_void_p, ctypes.c_uint64]
            lib.pl_fw_advance.restype = None
            for name in ("pl_fw_radio_tx", "pl_fw_oi_tx", "pl_fw_eeprom"):
                getattr(lib, name).argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_size_t]
                getattr(lib, name).restype = ctypes.c_size_t
        except AttributeError as exc:
            raise FirmwareError(f"{path} does not implement the pipeless firmware ABI: {exc}") from None
        version = lib.pl_fw_abi_version()
        if version != ABI_VERSION:
            raise FirmwareError(f"{path} implements firmware ABI {version}, the simulator needs {ABI_VERSION}")
        if elf_path is None and firmware == "avr":
            elf_path = default_elf_path()
        self._eeprom_in = bytes(eeprom) if eeprom else None   # alive while pl_fw_create reads it
        self._cfg = _Config(robot_id, oi_model, radio_baud,
                            oi_baud or (115200 if oi_model == 2 else 57600),
                            elf_path.encode() if elf_path else None,
                            self._eeprom_in, len(self._eeprom_in) if self._eeprom_in else 0)
        handle = lib.pl_fw_create(ctypes.byref(self._cfg))
        if not handle:
            err = lib.pl_fw_last_error()
            raise FirmwareError(f"{path}: pl_fw_create failed: {err.decode(errors='replace') if err else 'no reason given'}")
        self._lib = lib
        self._h = ctypes.c_void_p(handle)
        self._buf = ctypes.create_string_buffer(4096)
        self.path = path
        # Bound functions, looked up once: this is the simulator's hot loop.
        self._advance = lib.pl_fw_advance
        self._radio_rx = lib.pl_fw_radio_rx
        self._oi_rx = lib.pl_fw_oi_rx
        self._radio_tx = lib.pl_fw_radio_tx
        self._oi_tx = lib.pl_fw_oi_tx

    def radio_rx(self, data: bytes) -> None:
        if data:
            self._radio_rx(self._h, data, len(data))

    def oi_rx(self, data: bytes) -> None:
        if data:
            self._oi_rx(self._h, data, len(data))

    def advance(self, until_s: float) -> None:
        self._advance(self._h, int(round((until_s - self.start_s) * 1e6)))

    def _drain(self, fn) -> bytes:
        buf, cap = self._buf, len(self._buf)
        n = fn(self._h, buf, cap)
        if n == 0:
            return b""
        out = buf.raw[:n]
        while n == cap:
            n = fn(self._h, buf, cap)
            out += buf.raw[:n]
        return out

    def radio_tx(self) -> bytes:
        return self._drain(self._radio_tx)

    def oi_tx(self) -> bytes:
        return self._drain(self._oi_tx)

    def eeprom(self) -> bytes:
        """The emulated EEPROM now (4 KB), as a reboot would find it."""
        buf = ctypes.create_string_buffer(4096)
        n = self._lib.pl_fw_eeprom(self._h, buf, len(buf))
        return buf.raw[:n]

    def close(self) -> None:
        if self._h:
            self._lib.pl_fw_destroy(self._h)
            self._h = None

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass
