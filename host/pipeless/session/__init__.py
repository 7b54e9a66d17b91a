"""The loop that drives a set of AGV clients, on a simulated plant or on hardware.

    with open_session(["sim://agv1"]) as s:          # or ["serial:///dev/ttyUSB0"]
        cmd = s.client("agv1").move(500, 100)
        s.wait(cmd, timeout=10).result()

On sim:// URIs the session builds a SimPlant and, each tick, steps every client at the
simulated time and then the simulator by `dt`: one single-threaded, deterministic loop
(ARCHITECTURE rule 4), as fast as the CPU allows (or paced to real time on request).
On serial:// and udp:// URIs it steps the clients on a WallClock and sleeps to the next
tick. Callers (the `pipeless agv` commands, the executor of `pipeless run`) only see
clients, `now`, `tick()` and `run_until()`; they never know which kind they have.
"""

from __future__ import annotations

import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

from ..agv import AgvClient, AgvError, Command
from ..link import LinkError, UriError, open_transport, parse_uri
from ..link.pty_bridge import PtyBridge, run_realtime
from ..model.clock import WallClock, plant_monotonic, plant_sleep
from ..model.plant import Plant, load_plant
from ..sim import FirmwareError, SimError, SimPlant

DEFAULT_DT = 0.005          # s; the simulator's step and the hardware loop's tick
# Opening a serial port resets an Arduino Mega (DTR); its bootloader waits ~1–2 s.
HARDWARE_HANDSHAKE_S = 5.0
SIM_HANDSHAKE_S = 3.0
_unsigned_said = False      # the unsigned-link warning goes out once per process (command)


def warn_unsigned(names: Sequence[str]) -> None:
    """Say once per command that these links are unsigned (anyone on the radio can drive)."""
    global _unsigned_said
    if _unsigned_said or not names:
        return
    _unsigned_said = True
    sys.stderr.write(f"warning: unsigned link to {', '.join(names)} (no key file: plant file "
                     f"agvs: key_file, or --key-file): anyone on the radio network can command "
                     f"{'it' if len(names) == 1 else 'them'}\n")


def link_keys(uris: Sequence[str], plant: Plant | None) -> dict[str, bytes | None]:
    """Each URI's signing key from the plant file's AGV with that link (sim://NAME: the AGV
    NAME); None where the plant names no key file or has no such AGV."""
    out: dict[str, bytes | None] = {}
    for uri in uris:
        lk = parse_uri(uri)
        spec = None
        if plant is not None:
            for a in plant.agvs:
                if (lk.scheme == "sim" and a.name == lk.target) or a.uri == uri:
                    spec = a
        out[uri] = spec.signing_key() if spec is not None else None
    return out


class SessionTimeout(AgvError):
    """What run_until waited for did not happen in time."""


class Session:
    """AGV clients plus the loop that steps them (and the simulator, if any)."""

    def __init__(self, uris: Sequence[str], *, plant: Any = None, seed: int = 0,
                 firmware: str = "sil", radio: Any = None, dt: float = DEFAULT_DT,
                 realtime: bool = False, sim: Any = None, close_sim: bool = True,
                 keys: dict[str, bytes | None] | None = None, allow_empty: bool = False,
                 **client_options: Any) -> None:
        """`sim`: an existing SimPlant to use for sim:// URIs (else one is built from
        plant/seed/firmware/radio); close() closes it unless close_sim=False.
        `keys`: each URI's signing key (else from the plant file's key_file entries).
        `allow_empty`: a wall-clock loop with no AGV of its own (a run whose vehicles are
        all VDA 5050)."""
        if not uris and not allow_empty:
            raise ValueError("a session needs at least one AGV URI")
        links = [parse_uri(u) for u in uris]
        sim_names = [lk.target for lk in links if lk.scheme == "sim"]
        if sim_names and len(sim_names) != len(links):
            raise UriError(f"{', '.join(uris)}: cannot mix sim:// robots with real ones in "
                            f"one session (simulated and wall time cannot both run)")
        if len(set(uris)) != len(uris):
            raise UriError(f"{', '.join(uris)}: the same robot is listed twice")
        self.dt = dt
        self.realtime = realtime
        self.sim = sim
        self.simulated = bool(sim_names)
        self._close_sim = close_sim
        if self.simulated and self.sim is None:
            self.sim = make_sim(sim_names, plant=plant, seed=seed, firmware=firmware,
                                radio=radio)
        self.clock = WallClock()
        self._wall_t0 = plant_monotonic()
        self._next_tick = 0.0
        self._hooks: list[Callable[[float], None]] = []
        client_options.setdefault("handshake_timeout",
                                  SIM_HANDSHAKE_S if self.simulated else HARDWARE_HANDSHAKE_S)
        self.clients: dict[str, AgvClient] = {}
        try:
            if keys is None:
                source = self.sim.plant if self.simulated else plant
                if source is not None and not isinstance(source, Plant):
                    source = load_plant(Path(source))
                keys = link_keys([lk.uri for lk in links], source)
            for lk in links:
                transport = open_transport(lk.uri, sim=self.sim)
                name = lk.target if lk.scheme == "sim" else lk.uri
                self.clients[name] = AgvClient(transport, name, key=keys.get(lk.uri),
                                               **client_options)
        except BaseException:
            self.close()
            raise
        # A simulated robot has no radio anyone else could reach: only real links are announced.
        warn_unsigned([n for n, c in self.clients.items() if c.signer is None and n not in sim_names])

    # ---------------------------------------------------------------- access
    @property
    def now(self) -> float:
        return float(self.sim.now) if self.simulated else self.clock.now()

    def client(self, key: str | None = None) -> AgvClient:
        """The client by AGV name or URI (or the only one when key is None)."""
        if key is None:
            if len(self.clients) != 1:
                raise KeyError(f"session has {len(self.clients)} AGVs; name one of "
                               f"{', '.join(self.clients)}")
            return next(iter(self.clients.values()))
        if key in self.clients:
            return self.clients[key]
        for c in self.clients.values():
            if c.uri == key:
                return c
        raise KeyError(f"no AGV {key!r} in this session (have {', '.join(self.clients)})")

    def restart_pacing(self) -> None:
        """Pace a realtime simulation from now on: set-up that took wall time while simulated
        time stood still (planning) must not be caught up at full speed afterwards."""
        if self.simulated:
            self._wall_t0 = plant_monotonic() - float(self.sim.now)

    def add_hook(self, fn: Callable[[float], None]) -> None:
        """Call fn(now) every tick after the clients (executors, camera, stations...)."""
        self._hooks.append(fn)

    # ------------------------------------------------------------------ loop
    def tick(self) -> None:
        """One step: every client, every hook, then advance simulated or wall time by dt."""
        now = self.now
        for c in self.clients.values():
            c.step(now)
        for hook in self._hooks:
            hook(now)
        if self.simulated:
            self.sim.step(self.dt)
            if self.realtime:
                plant_sleep(self.sim.now - (plant_monotonic() - self._wall_t0))
        else:
            self._next_tick = max(self._next_tick + self.dt, now)
            self.clock.sleep_until(self._next_tick)

    def run_until(self, predicate: Callable[[], bool], timeout: float, what: str = "",
                  fail_on_dead: bool = True) -> None:
        """Tick until predicate() is true; SessionTimeout after `timeout` seconds of session
        time, or the error of a client whose link died (unless fail_on_dead=False)."""
        deadline = self.now + timeout
        while True:
            if fail_on_dead:
                for c in self.clients.values():
                    c.check()
            if predicate():
                return
            if self.now >= deadline:
                raise SessionTimeout(f"{what or 'condition'} did not happen within "
                                     f"{timeout:g} s")
            self.tick()

    def run_for(self, seconds: float) -> None:
        end = self.now + seconds
        self.run_until(lambda: self.now >= end, seconds + 1.0, "run_for")

    def connect(self, timeout: float | None = None) -> None:
        """Handshake with every AGV (raises HandshakeError / VersionError / LinkError)."""
        if not self.clients:
            return
        limit = timeout if timeout is not None else max(
            c.handshake_timeout for c in self.clients.values()) + 2.0
        self.run_until(lambda: all(c.connected for c in self.clients.values()), limit,
                       "handshake with " + ", ".join(self.clients))

    def wait(self, cmd: Command, timeout: float = 30.0) -> Command:
        """Tick until the command is finished (acked, or for motions ended); returns it."""
        self.run_until(lambda: cmd.finished, timeout, cmd.describe())
        return cmd

    def execute(self, cmd: Command, timeout: float = 30.0) -> Command:
        """wait() then result(): returns the command or raises CommandError saying why."""
        return self.wait(cmd, timeout).result()

    def close(self) -> None:
        """Stop robots still moving (best effort), then close every transport."""
        moving = [c for c in self.clients.values() if c.connected and c.motion_active]
        if moving:
            stops = [c.stop() for c in moving]
            try:
                self.run_until(lambda: all(s.finished for s in stops), 1.0, "stop",
                               fail_on_dead=False)
            except (SessionTimeout, LinkError):
                pass
        for c in self.clients.values():
            c.close()
        if self._close_sim and self.sim is not None and hasattr(self.sim, "close"):
            self.sim.close()

    def stats(self) -> dict[str, dict]:
        """Link statistics per AGV, with byte rates over the session so far."""
        now = self.now
        return {n: c.stats.as_dict(now) for n, c in self.clients.items()}

    def __enter__(self) -> "Session":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def make_sim(agv_names: Sequence[str], *, plant: Any = None, seed: int = 0,
             firmware: str = "sil", radio: Any = None) -> Any:
    """Build a SimPlant holding just the named AGVs of a plant (default plant if None)."""
    if not isinstance(plant, Plant):
        plant = load_plant(plant if plant is None else Path(plant))
    known = [a.name for a in plant.agvs]
    for n in agv_names:
        if n not in known:
            raise UriError(f"sim://{n}: no AGV named {n!r} in plant {plant.name!r} "
                            f"(it has {', '.join(known)})")
    if firmware not in ("sil", "avr"):
        raise ValueError(f"unknown firmware target {firmware!r}; use sil or avr")
    try:
        return SimPlant(plant, seed=seed, firmware=firmware, radio=radio, agvs=list(agv_names))
    except (FirmwareError, SimError) as exc:   # a missing build, a wrong target: configuration
        raise type(exc)(f"sim://{','.join(agv_names)}: cannot start the simulated plant "
                        f"(firmware {firmware}): {exc}") from None
    except (RuntimeError, OSError, ValueError) as exc:
        raise LinkError(f"sim://{','.join(agv_names)}: cannot start the simulated plant "
                        f"(firmware {firmware}): {exc}") from None


@contextmanager
def open_session(uris: Sequence[str] | str, *, plant: Any = None, seed: int = 0,
                 firmware: str = "sil", radio: Any = None, dt: float = DEFAULT_DT,
                 connect: bool = True, realtime: bool = False, **client_options: Any
                 ) -> Iterator[Session]:
    """A Session on these URIs, handshaken unless connect=False, closed on exit."""
    if isinstance(uris, str):
        uris = [uris]
    session = Session(uris, plant=plant, seed=seed, firmware=firmware, radio=radio, dt=dt,
                      realtime=realtime, **client_options)
    try:
        if connect:
            session.connect()
        yield session
    finally:
        session.close()


def serve_sim_pty(agv: str = "agv1", *, plant: Any = None, seed: int = 0,
                  firmware: str = "sil", duration: float | None = None,
                  on_ready: Callable[[str], None] = print,
                  should_stop: Callable[[], bool] = lambda: False) -> dict[str, Any]:
    """Run one simulated AGV (firmware + Create) in real time behind a pseudo-terminal.

    Calls on_ready(pty_path) once the device exists, then serves until `duration` seconds
    or should_stop(). Returns byte counts. Used by `pipeless sim serve --pty`.
    """
    sim = make_sim([agv], plant=plant, seed=seed, firmware=firmware)
    try:
        transport = open_transport(f"sim://{agv}", sim=sim)
        with PtyBridge() as bridge:
            on_ready(bridge.path)
            served = run_realtime(bridge, transport, sim.advance_to, duration=duration,
                                  should_stop=should_stop)
            return {"pty": bridge.path, "served_s": round(served, 3),
                    "bytes_to_agv": bridge.bytes_to_agv,
                    "bytes_from_agv": bridge.bytes_from_agv,
                    "dropped_from_agv": bridge.dropped_from_agv}
    finally:
        if hasattr(sim, "close"):
            sim.close()
