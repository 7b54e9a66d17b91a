"""The real Mega image under simavr: the Python side of build/libpipeless_avrsim.so.

The library implements the firmware-in-the-loop ABI (firmware/sil/pipeless_fw_abi.h), so
the simulator loads it like the SIL build. This module adds what only the emulated image
can tell: cycle timestamps of every UART byte, stack high-water mark, main-loop time and
lost bytes (firmware/avrsim/pipeless_avrsim.h), and the analysis that turns those into
the figures of `pipeless bench firmware`.

Time: the ATmega2560 runs at 16 MHz; simulated microseconds = cycles / 16.
"""

from __future__ import annotations

import ctypes
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

AVR_HZ = 16_000_000
UART_RADIO = 0
UART_OI = 1
DIR_IN = 0
DIR_OUT = 1

from ..model.resources import NATIVE_DIR
from .firmware import _Config  # the ABI's pl_fw_config, defined once

DEFAULT_LIB = NATIVE_DIR / "libpipeless_avrsim.so"


class AvrSimError(RuntimeError):
    """The harness library or the image could not be loaded or stopped running."""


class _Stats(ctypes.Structure):
    _fields_ = [
        ("cycle", ctypes.c_uint64),
        ("frequency", ctypes.c_uint32),
        ("state", ctypes.c_int32),
        ("stack_free_bytes", ctypes.c_int32),
        ("stack_free_sp", ctypes.c_int32),
        ("heap_start", ctypes.c_uint16),
        ("ramend", ctypes.c_uint16),
        ("loop_count", ctypes.c_uint64),
        ("loop_cycles_max", ctypes.c_uint64),
        ("loop_cycles_last", ctypes.c_uint64),
        ("loop_symbol_found", ctypes.c_int32),
        ("bytes_in", ctypes.c_uint64 * 2),
        ("bytes_out", ctypes.c_uint64 * 2),
        ("bytes_held", ctypes.c_uint64 * 2),
        ("xoff_events", ctypes.c_uint64 * 2),
        ("hw_overruns", ctypes.c_uint64 * 2),
        ("ring_drops", ctypes.c_int64 * 2),
    ]


class _FnStats(ctypes.Structure):
    _fields_ = [("calls", ctypes.c_uint64), ("cycles_total", ctypes.c_uint64),
                ("cycles_min", ctypes.c_uint64), ("cycles_max", ctypes.c_uint64)]


class _Event(ctypes.Structure):
    _fields_ = [
        ("cycle", ctypes.c_uint64),
        ("uart", ctypes.c_uint8),
        ("dir", ctypes.c_uint8),
        ("byte", ctypes.c_uint8),
        ("pad", ctypes.c_uint8),
    ]


@dataclass(frozen=True)
class AvrStats:
    """A snapshot of the emulated image's health counters."""

    cycle: int
    state: int  # 0 running, 1 stopped, 2 crashed
    stack_free_bytes: int  # painted bytes never touched, above the heap
    stack_free_sp: int  # the same from the lowest stack pointer seen
    loop_count: int
    loop_cycles_max: int
    loop_symbol_found: bool
    bytes_in: tuple[int, int]
    bytes_out: tuple[int, int]
    bytes_held: tuple[int, int]
    xoff_events: tuple[int, int]
    hw_overruns: tuple[int, int]
    ring_drops: tuple[int, int]  # -1 = the image has no Arduino Serial object to inspect

    @property
    def loop_ms_max(self) -> float:
        return self.loop_cycles_max * 1000.0 / AVR_HZ

    @property
    def uart_drops(self) -> int:
        """Bytes real hardware would have lost on either UART (overrun + full ring)."""
        return sum(self.hw_overruns) + sum(max(0, d) for d in self.ring_drops)


@dataclass(frozen=True)
class ByteEvent:
    cycle: int
    uart: int
    dir: int
    byte: int

    @property
    def t_ms(self) -> float:
        return self.cycle * 1000.0 / AVR_HZ


_lib_cache: dict[str, ctypes.CDLL] = {}


def load_library(path: str | os.PathLike | None = None) -> ctypes.CDLL:
    """Load (once) the avrsim harness library and declare its functions."""
    p = str(path or os.environ.get("PIPELESS_AVRSIM_LIB", DEFAULT_LIB))
    if p in _lib_cache:
        return _lib_cache[p]
    if not Path(p).is_file():
        raise AvrSimError(f"avrsim library not found: {p} (a developer build: run `make avrsim` "
                          f"in a checkout, or set PIPELESS_AVRSIM_LIB)")
    try:
        lib = ctypes.CDLL(p)
    except OSError as exc:
        raise AvrSimError(f"cannot load avrsim library {p}: {exc}") from None
    _declare_abi(lib)
    declare(lib)
    _lib_cache[p] = lib
    return lib


def _declare_abi(lib: ctypes.CDLL) -> None:
    vp, sz, u8p = ctypes.c_void_p, ctypes.c_size_t, ctypes.POINTER(ctypes.c_uint8)
    lib.pl_fw_abi_version.restype = ctypes.c_int
    lib.pl_fw_create.argtypes = [ctypes.POINTER(_Config)]
    lib.pl_fw_create.restype = vp
    lib.pl_fw_destroy.argtypes = [vp]
    lib.pl_fw_last_error.restype = ctypes.c_char_p
    for name in ("pl_fw_radio_rx", "pl_fw_oi_rx"):
        getattr(lib, name).argtypes = [vp, u8p, sz]
    for name in ("pl_fw_radio_tx", "pl_fw_oi_tx"):
        getattr(lib, name).argtypes = [vp, u8p, sz]
        getattr(lib, name).restype = sz
    lib.pl_fw_advance.argtypes = [vp, ctypes.c_uint64]


def declare(lib: ctypes.CDLL) -> ctypes.CDLL:
    """Declare the measurement functions on a loaded avrsim library (also a private copy
    the simulator's loader opened; its ABI declarations are left as they are)."""
    vp, sz, u8p = ctypes.c_void_p, ctypes.c_size_t, ctypes.POINTER(ctypes.c_uint8)
    try:
        lib.pl_fw_avr_stats_get.argtypes = [vp, ctypes.POINTER(_Stats)]
    except AttributeError:
        raise AvrSimError("this firmware library is not the avrsim harness "
                          "(no pl_fw_avr_stats_get); measurements need --firmware avr") from None
    lib.pl_fw_avr_stats_get.restype = ctypes.c_int
    lib.pl_fw_avr_reset_loop_max.argtypes = [vp]
    lib.pl_fw_avr_set_logging.argtypes = [vp, ctypes.c_int]
    lib.pl_fw_avr_log_read.argtypes = [vp, ctypes.POINTER(_Event), sz]
    lib.pl_fw_avr_log_read.restype = sz
    lib.pl_fw_avr_set_loop_symbol.argtypes = [vp, ctypes.c_char_p]
    lib.pl_fw_avr_set_loop_symbol.restype = ctypes.c_int
    lib.pl_fw_avr_symbol.argtypes = [vp, ctypes.c_char_p, ctypes.POINTER(ctypes.c_uint32)]
    lib.pl_fw_avr_symbol.restype = ctypes.c_long
    lib.pl_fw_avr_read_ram.argtypes = [vp, ctypes.c_uint32, u8p, sz]
    lib.pl_fw_avr_read_ram.restype = ctypes.c_int
    lib.pl_fw_avr_time_function.argtypes = [vp, ctypes.c_char_p]
    lib.pl_fw_avr_time_function.restype = ctypes.c_int
    lib.pl_fw_avr_function_stats.argtypes = [vp, ctypes.POINTER(_FnStats)]
    lib.pl_fw_avr_function_stats.restype = ctypes.c_int
    return lib


class AvrFirmware:
    """One emulated Mega: the ABI calls plus the measurement extensions.

    `handle` may also be a pl_fw* that another loader created from the same library
    (e.g. the simulator's firmware target), to read stats of an instance it owns.
    """

    def __init__(
        self,
        elf_path: str | os.PathLike,
        *,
        robot_id: int = 1,
        oi_model: int = 1,
        radio_baud: int = 57600,
        oi_baud: int = 57600,
        lib_path: str | os.PathLike | None = None,
        log_bytes: bool = False,
    ) -> None:
        self._owned = True
        self._lib = load_library(lib_path)
        if not Path(elf_path).is_file():
            raise AvrSimError(f"firmware image not found: {elf_path}")
        self._cfg = _Config(robot_id, oi_model, radio_baud, oi_baud, str(elf_path).encode())
        h = self._lib.pl_fw_create(ctypes.byref(self._cfg))
        if not h:
            raise AvrSimError(self.last_error() or "pl_fw_create failed")
        self._h = ctypes.c_void_p(h)
        self.now_us = 0
        self.log: list[ByteEvent] = []
        if log_bytes:
            self._lib.pl_fw_avr_set_logging(self._h, 1)
        self._logging = log_bytes

    @classmethod
    def attach(cls, lib: ctypes.CDLL, handle: int | ctypes.c_void_p, *, log_bytes: bool = False
               ) -> "AvrFirmware":
        """Measurement view of an instance another loader created (not owned: closing
        this view leaves the instance alone). The owner keeps calling advance; call
        drain() after each of its advances to collect the byte log."""
        self = cls.__new__(cls)
        self._owned = False
        self._lib = declare(lib)
        self._h = handle if isinstance(handle, ctypes.c_void_p) else ctypes.c_void_p(handle)
        self.now_us = 0
        self.log = []
        self._logging = log_bytes
        self._lib.pl_fw_avr_set_logging(self._h, 1 if log_bytes else 0)
        return self

    def drain(self) -> None:
        """Collect the byte log accumulated so far (attached views)."""
        if self._logging:
            self._drain_log()

    # -- the ABI ------------------------------------------------------------------
    def last_error(self) -> str:
        msg = self._lib.pl_fw_last_error()
        return msg.decode(errors="replace") if msg else ""

    def radio_rx(self, data: bytes) -> None:
        buf = (ctypes.c_uint8 * len(data)).from_buffer_copy(data)
        self._lib.pl_fw_radio_rx(self._h, buf, len(data))

    def oi_rx(self, data: bytes) -> None:
        buf = (ctypes.c_uint8 * len(data)).from_buffer_copy(data)
        self._lib.pl_fw_oi_rx(self._h, buf, len(data))

    def _tx(self, fn) -> bytes:
        out = bytearray()
        buf = (ctypes.c_uint8 * 4096)()
        while True:
            n = fn(self._h, buf, 4096)
            out += bytes(buf[:n])
            if n < 4096:
                return bytes(out)

    def radio_tx(self) -> bytes:
        return self._tx(self._lib.pl_fw_radio_tx)

    def oi_tx(self) -> bytes:
        return self._tx(self._lib.pl_fw_oi_tx)

    def advance(self, until_us: int) -> None:
        """Run the image up to simulated time until_us; raises if it stopped or crashed."""
        self._lib.pl_fw_advance(self._h, int(until_us))
        self.now_us = max(self.now_us, int(until_us))
        if self._logging:
            self._drain_log()
        st = _Stats()
        if self._lib.pl_fw_avr_stats_get(self._h, ctypes.byref(st)) == 0 and st.state:
            raise AvrSimError(self.last_error())

    # -- measurements -------------------------------------------------------------
    def stats(self) -> AvrStats:
        st = _Stats()
        self._lib.pl_fw_avr_stats_get(self._h, ctypes.byref(st))
        two = lambda a: (int(a[0]), int(a[1]))  # noqa: E731
        return AvrStats(
            cycle=st.cycle,
            state=st.state,
            stack_free_bytes=st.stack_free_bytes,
            stack_free_sp=st.stack_free_sp,
            loop_count=st.loop_count,
            loop_cycles_max=st.loop_cycles_max,
            loop_symbol_found=bool(st.loop_symbol_found),
            bytes_in=two(st.bytes_in),
            bytes_out=two(st.bytes_out),
            bytes_held=two(st.bytes_held),
            xoff_events=two(st.xoff_events),
            hw_overruns=two(st.hw_overruns),
            ring_drops=two(st.ring_drops),
        )

    def reset_loop_max(self) -> None:
        self._lib.pl_fw_avr_reset_loop_max(self._h)

    def time_function(self, name: str) -> bool:
        """Count the cycles of every call of this function from now on (False: no symbol)."""
        return self._lib.pl_fw_avr_time_function(self._h, name.encode()) == 0

    def function_stats(self) -> dict:
        """calls, cycles_total, cycles_min, cycles_max of the timed function."""
        st = _FnStats()
        self._lib.pl_fw_avr_function_stats(self._h, ctypes.byref(st))
        return {k: int(getattr(st, k)) for k, _ in _FnStats._fields_}

    def set_loop_symbol(self, name: str) -> bool:
        return self._lib.pl_fw_avr_set_loop_symbol(self._h, name.encode()) == 0

    def read_symbol(self, name: str) -> bytes:
        """The current RAM contents of a data symbol of the image (e.g. a counter)."""
        size = ctypes.c_uint32()
        addr = self._lib.pl_fw_avr_symbol(self._h, name.encode(), ctypes.byref(size))
        if addr < 0:
            raise AvrSimError(f"symbol {name!r} is not a RAM symbol of the image")
        buf = (ctypes.c_uint8 * max(1, size.value))()
        if self._lib.pl_fw_avr_read_ram(self._h, addr, buf, size.value) != 0:
            raise AvrSimError(f"symbol {name!r} lies outside RAM")
        return bytes(buf[: size.value])

    def _drain_log(self) -> None:
        buf = (_Event * 8192)()
        while True:
            n = self._lib.pl_fw_avr_log_read(self._h, buf, 8192)
            self.log.extend(ByteEvent(e.cycle, e.uart, e.dir, e.byte) for e in buf[:n])
            if n < 8192:
                return

    def close(self) -> None:
        if getattr(self, "_h", None):
            if self._owned:
                self._lib.pl_fw_destroy(self._h)
            else:
                self._lib.pl_fw_avr_set_logging(self._h, 0)
            self._h = None

    def __enter__(self) -> "AvrFirmware":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass


# -- analysis of byte logs ------------------------------------------------------------

# Open Interface commands the firmware sends: opcode -> total length in bytes (opcode
# included); 149 (query list) and 148 (stream) carry their count in the next byte.
OI_CMD_LEN = {128: 1, 129: 2, 130: 1, 131: 1, 132: 1, 133: 1, 134: 1, 135: 1, 136: 1,
              137: 5, 138: 2, 139: 4, 140: None, 141: 2, 142: 2, 143: 1, 144: 4, 145: 5,
              146: 5, 147: 2, 148: None, 149: None, 150: 2, 7: 1}
OI_POLL_OPCODES = (142, 149)
OI_DRIVE_OPCODES = (137, 145, 146)


def oi_commands(events: Sequence[ByteEvent]) -> list[tuple[int, bytes]]:
    """Split the firmware->Create byte stream into (start cycle, command bytes)."""
    out_bytes = [e for e in events if e.uart == UART_OI and e.dir == DIR_OUT]
    cmds: list[tuple[int, bytes]] = []
    i = 0
    while i < len(out_bytes):
        op = out_bytes[i].byte
        if op not in OI_CMD_LEN:
            i += 1  # not a command start: skip it rather than guess
            continue
        n = OI_CMD_LEN[op]
        if n is None:
            if i + 1 >= len(out_bytes):
                break
            cnt = out_bytes[i + 1].byte
            n = 2 + cnt if op in (148, 149) else 3 + 2 * cnt  # 140: song number, length, notes
        chunk = out_bytes[i : i + n]
        cmds.append((out_bytes[i].cycle, bytes(e.byte for e in chunk)))
        i += n
    return cmds


def poll_periods_ms(events: Sequence[ByteEvent]) -> list[float]:
    """Intervals between consecutive OI sensor queries (142/149), in ms."""
    starts = [c for c, cmd in oi_commands(events) if cmd[0] in OI_POLL_OPCODES]
    return [(b - a) * 1000.0 / AVR_HZ for a, b in zip(starts, starts[1:])]


def command_latencies_ms(
    events: Sequence[ByteEvent], frame_end_cycles: Sequence[int]
) -> list[float]:
    """For each host frame (the cycle its last byte was complete in the AVR), the time to
    the start of the first drive command that follows it on UART1."""
    drives = [c for c, cmd in oi_commands(events) if cmd[0] in OI_DRIVE_OPCODES]
    out = []
    j = 0
    for fe in frame_end_cycles:
        while j < len(drives) and drives[j] < fe:
            j += 1
        if j < len(drives):
            out.append((drives[j] - fe) * 1000.0 / AVR_HZ)
    return out


def frame_end_cycles(events: Sequence[ByteEvent], delimiter: int = 0) -> list[int]:
    """Completion cycles of the delimiter byte of each host frame on UART0 (COBS: 0x00)."""
    return [e.cycle for e in events if e.uart == UART_RADIO and e.dir == DIR_IN and e.byte == delimiter]


# -- driving a simulated plant from the host side -------------------------------------


class HostSession:
    """A scripted host on one AGV of a SimPlant: send frames, step the plant, collect
    the AGV's messages with the simulated time they arrived. Used by the firmware bench
    and the SIL/AVR differential test; it only speaks the wire protocol."""

    def __init__(self, sim, agv: str, dt: float = 0.01, key: bytes | None = None) -> None:
        """key: sign every frame with the robot's key (a keyed robot)."""
        from ..protocol import StreamDecoder

        self.sim = sim
        self.agv = agv
        self.transport = sim.transport(agv)
        self.dt = dt
        from ..protocol.scripted import ScriptedHost

        self.t = 0.0
        self.host = ScriptedHost(key=key)
        self._decoder = StreamDecoder()
        self.received: list[tuple[float, object]] = []  # (t, Message)
        self.on_step = None  # callback after every plant step
        self.keepalive_s: float | None = None  # send PING this often (feeds the watchdog)
        self._last_sent = 0.0

    def send(self, name: str, **fields) -> int:
        """Send a frame of the current session (HELLO opens one); returns its seq."""
        frame = self.host.hello() if name == "HELLO" else self.host.frame(name, **fields)
        self.transport.write(frame)
        self._last_sent = self.t
        return self.host.seq

    def step(self) -> None:
        if self.keepalive_s and self.t - self._last_sent >= self.keepalive_s - 1e-9:
            self.send("PING")
        self.sim.step(self.dt)
        self.t += self.dt
        data = self.transport.read()
        if data:
            for m in self._decoder.feed(data):
                if not isinstance(m, Exception):
                    self.host.observe(m)
                    self.received.append((self.t, m))
        if self.on_step:
            self.on_step()

    def run(self, seconds: float) -> None:
        end = self.t + seconds - 1e-9
        while self.t < end:
            self.step()

    def wait_for(self, pred, timeout: float, what: str):
        """Step until a received message satisfies pred; returns it (AvrSimError on timeout)."""
        start = len(self.received)
        end = self.t + timeout
        while True:
            for _, m in self.received[start:]:
                if pred(m):
                    return m
            start = len(self.received)
            if self.t >= end:
                raise AvrSimError(f"{self.agv}: no {what} within {timeout:.1f} s of simulated time")
            self.step()

    def messages(self, name: str) -> list[tuple[float, object]]:
        return [(t, m) for t, m in self.received if m.name == name]


def find_firmware(sim, agv: str):
    """The pipeless.sim.firmware.Firmware object running one AGV of a SimPlant.

    Uses sim.firmware(agv) when the simulator offers it; otherwise looks through the
    plant's objects for the one instance (single-AGV plants only)."""
    from .firmware import Firmware

    robot = getattr(sim, "robots", {}).get(agv)
    if isinstance(getattr(robot, "fw", None), Firmware):
        return robot.fw
    found: list = []
    seen: set[int] = set()

    def walk(obj, depth: int) -> None:
        if id(obj) in seen or depth > 4:
            return
        seen.add(id(obj))
        if isinstance(obj, Firmware):
            found.append(obj)
            return
        if isinstance(obj, dict):
            for v in obj.values():
                walk(v, depth + 1)
        elif isinstance(obj, (list, tuple)):
            for v in obj:
                walk(v, depth + 1)
        elif hasattr(obj, "__dict__") and type(obj).__module__.startswith("pipeless"):
            for v in vars(obj).values():
                walk(v, depth + 1)

    walk(sim, 0)
    if len(found) != 1:
        raise AvrSimError(f"cannot find the firmware instance of {agv} in the simulator "
                          f"({len(found)} candidates)")
    return found[0]


def attach_measurements(sim, agv: str, log_bytes: bool = True) -> AvrFirmware:
    """Measurement view (stats, byte log) of the emulated image running one AGV."""
    fw = find_firmware(sim, agv)
    return AvrFirmware.attach(fw._lib, fw._h, log_bytes=log_bytes)


@dataclass
class FirmwareBench:
    """Figures of `pipeless bench firmware` (units in the names)."""

    poll_ms_mean: float
    poll_jitter_ms: float  # largest |period - mean|
    cmd_latency_ms_p99: float
    loop_ms_max: float
    stack_free_bytes: int
    uart_drops: int
    # context
    polls: int
    commands: int
    telemetry_hz: float
    sim_seconds: float
    wall_seconds: float
    wall_per_sim_second: float
    cpu_per_sim_second: float  # process CPU time: robust when the machine is shared
    stack_free_sp: int
    bad_frames: int
    oi_errors: int
    # a keyed robot (--keyed): the frame signature pl_sign_mac, every frame in and out
    keyed: bool = False
    sign_cycles_mean: float | None = None
    sign_cycles_max: int | None = None
    sign_calls: int = 0

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def _p99(values: Sequence[float]) -> float:
    if not values:
        return float("nan")
    v = sorted(values)
    return v[min(len(v) - 1, int(round(0.99 * (len(v) - 1))))]


def host_frames_in(events: Sequence[ByteEvent]) -> list[tuple[int, object]]:
    """Decode the host frames that reached UART0: (cycle of the delimiter, Message)."""
    from ..protocol import ProtocolError, decode_frame

    frames, buf = [], bytearray()
    for e in events:
        if e.uart != UART_RADIO or e.dir != DIR_IN:
            continue
        if e.byte:
            buf.append(e.byte)
            continue
        if buf:
            try:
                frames.append((e.cycle, decode_frame(bytes(buf))))
            except ProtocolError:
                pass
        buf.clear()
    return frames


def bench_firmware(seconds: float = 20.0, seed: int = 0, plant=None, progress=None,
                   keyed: bool = False) -> FirmwareBench:
    """Run the emulated image on a one-AGV simulated plant and measure it.

    Scenario: handshake, then DRIVE commands 100..198 ms apart (seeded random, on a 2 ms
    host step, so frames land at every phase of the firmware's 200 ms poll cycle) with
    alternating wheel speeds, so each one must produce a new drive command on UART1;
    they also feed the watchdog. Telemetry runs at the firmware's 5 Hz poll. Then a
    closed-loop MOVE and TURN, so the stack high-water mark covers those paths too.
    keyed: the robot has a signing key (seeded) and the host signs every frame; the cycles
    of each signature computation (verifying a host frame, signing one sent) are counted.
    """
    import random
    import time

    from ..model.plant import load_plant
    from . import SimPlant

    plant = plant or load_plant()
    agv = plant.agvs[0].name
    wall0, cpu0 = time.perf_counter(), time.process_time()
    key = random.Random(seed).randbytes(32) if keyed else None
    sim = SimPlant(plant, seed=seed, firmware="avr", agvs=[agv], keys={agv: key})
    view = attach_measurements(sim, agv)
    if keyed and not view.time_function("pl_sign_mac"):
        raise AvrSimError("the AVR image has no pl_sign_mac symbol to time: rebuild it (make firmware)")
    host = HostSession(sim, agv, dt=0.002, key=key)
    host.on_step = view.drain
    host.send("HELLO")
    host.wait_for(lambda m: m.name == "INFO", 3.0, "INFO after HELLO")
    host.wait_for(lambda m: m.name == "TELEMETRY" and m["fw_state"] == 1, 5.0, "IDLE telemetry")
    t_start = host.t
    rng = random.Random(seed)
    i = 0
    while host.t - t_start < seconds:
        v = 100 if i % 2 == 0 else 60
        host.send("DRIVE", left_mm_s=v, right_mm_s=v)
        host.run(0.1 + rng.randrange(50) * host.dt)
        i += 1
        if progress:
            progress(min(host.t - t_start, seconds), seconds)
    t_end = host.t
    host.send("STOP")
    host.keepalive_s = 0.2
    host.run(0.3)
    host.send("MOVE", distance_mm=200, speed_mm_s=150, accel_mm_s2=0)
    host.wait_for(lambda m: m.name == "EVENT" and m["code"] == 1, 10.0, "MOVE_DONE")
    host.send("TURN", angle_mrad=1571, speed_mm_s=100, accel_mm_s2=0)
    host.wait_for(lambda m: m.name == "EVENT" and m["code"] == 2, 10.0, "TURN_DONE")
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    view.drain()
    st = view.stats()
    fn = view.function_stats()
    view.close()
    sim.close()

    window = [e for e in view.log if t_start * AVR_HZ <= e.cycle <= t_end * AVR_HZ]
    periods = poll_periods_ms(window)
    mean = sum(periods) / len(periods) if periods else float("nan")
    jitter = max((abs(p - mean) for p in periods), default=float("nan"))
    drive_ends = [c for c, m in host_frames_in(window) if m.name == "DRIVE"]
    lat = command_latencies_ms(window, drive_ends)
    telem = [t for t, m in host.messages("TELEMETRY") if t_start <= t <= t_end]
    last = host.messages("TELEMETRY")[-1][1]
    return FirmwareBench(
        poll_ms_mean=round(mean, 4),
        poll_jitter_ms=round(jitter, 4),
        cmd_latency_ms_p99=round(_p99(lat), 4),
        loop_ms_max=round(st.loop_ms_max, 4),
        stack_free_bytes=st.stack_free_bytes,
        uart_drops=st.uart_drops,
        polls=len(periods) + 1 if periods else 0,
        commands=len(lat),
        telemetry_hz=round(len(telem) / max(1e-9, t_end - t_start), 3),
        sim_seconds=round(host.t, 3),
        wall_seconds=round(wall, 3),
        wall_per_sim_second=round(wall / max(1e-9, host.t), 4),
        cpu_per_sim_second=round(cpu / max(1e-9, host.t), 4),
        stack_free_sp=st.stack_free_sp,
        bad_frames=int(last["bad_frames"]),
        oi_errors=int(last["oi_errors"]),
        keyed=keyed,
        sign_cycles_mean=round(fn["cycles_total"] / fn["calls"], 1) if keyed and fn["calls"] else None,
        sign_cycles_max=fn["cycles_max"] if keyed and fn["calls"] else None,
        sign_calls=fn["calls"] if keyed else 0,
    )
