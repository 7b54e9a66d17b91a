"""The `--faults` option: radio-loss=0.05,latency=100ms,jitter=50ms,camera-drop=0.02,...

Keys:
  radio-loss=P        frame loss probability on every AGV link (both directions), 0..1
  latency=D           one-way radio latency added on every link (with its unit: 100ms, 0.1s)
  jitter=D            radio jitter (uniform ± jitter, as the radio model defines it)
  camera-drop=P       probability that a camera frame is lost, 0..1
  kill-link=AGV@T     the link of AGV dies at plant time T (s): the firmware watchdog must
                      stop it (within 0.6 s: "stopped" as execute/result.py defines it)
                      and the others must wait; the run then ends, resumable
  station-fail=DEV    the PLC device DEV (number) fails when commanded (sim stations)
  station-stuck=DEV   the PLC device never reports completion (host timeout)

The first four describe the radio and camera (they go on after a resume); the last three
are one-off events that stop a run, and `pipeless run --resume` is how a run continues once
they are fixed, so `resume_faults` drops them from the spec a journal recorded.
"""

from __future__ import annotations

from dataclasses import dataclass, field


class FaultSpecError(ValueError):
    pass


@dataclass
class FaultSpec:
    radio_loss: float = 0.0
    latency_s: float = 0.0
    jitter_s: float = 0.0
    camera_drop: float = 0.0
    kill_link: list[tuple[str, float]] = field(default_factory=list)
    station_faults: dict = field(default_factory=dict)
    dock_fail: dict[str, int] = field(default_factory=dict)

    @property
    def any(self) -> bool:
        return bool(self.radio_loss or self.latency_s or self.jitter_s or self.camera_drop
                    or self.kill_link or self.station_faults or self.dock_fail)

    def as_dict(self) -> dict:
        return {"radio_loss": self.radio_loss, "latency_s": self.latency_s,
                "jitter_s": self.jitter_s, "camera_drop": self.camera_drop,
                "kill_link": [list(k) for k in self.kill_link],
                "station_faults": {str(k): v for k, v in self.station_faults.items()},
                "dock_fail": dict(self.dock_fail)}


MAX_DELAY_S = 1.0   # latency and jitter; the simulated handshake waits 3 s for a robot


def _duration(key: str, text: str) -> float:
    # A unit is required: "latency=100" could mean 100 ms or 100 s, a factor of 1000 apart.
    t = text.strip().lower()
    for suffix, scale in (("ms", 1e-3), ("s", 1.0)):
        if t.endswith(suffix):
            try:
                value = float(t[:-len(suffix)])
            except ValueError:
                break
            if value != value:
                raise FaultSpecError(f"--faults {key}={text}: not a number")
            if not value >= 0.0:
                raise FaultSpecError(f"--faults {key}={text}: must not be negative")
            if value * scale > MAX_DELAY_S:
                # A radio that slow answers no handshake: the run would fail as "unreachable".
                raise FaultSpecError(f"--faults {key}={text}: must be at most {MAX_DELAY_S:g} s "
                                     "(for a link that never answers: kill-link=AGV@SECONDS)")
            return value * scale
    raise FaultSpecError(f"--faults {key}={text}: give a duration with its unit, e.g. {key}=100ms or {key}=0.1s")


def _prob(key: str, text: str) -> float:
    try:
        p = float(text)
    except ValueError:
        raise FaultSpecError(f"--faults {key}={text}: not a number") from None
    if not 0.0 <= p <= 1.0:
        raise FaultSpecError(f"--faults {key}={text}: must be between 0 and 1")
    return p


def _at(key: str, text: str) -> tuple[str, float]:
    name, sep, when = text.partition("@")
    if not sep or not name:
        raise FaultSpecError(f"--faults {key}={text}: expected AGV@SECONDS, e.g. agv2@120")
    try:
        t = float(when[:-1] if when.endswith("s") else when)
    except ValueError:
        raise FaultSpecError(f"--faults {key}={text}: {when!r} is not a time in seconds") from None
    if t != t or t == float("inf"):
        raise FaultSpecError(f"--faults {key}={text}: {when!r} is not a time in seconds")
    if not t >= 0.0:
        raise FaultSpecError(f"--faults {key}={text}: the time must not be negative")
    return name, t


def parse_faults(spec: str | None) -> FaultSpec:
    fs = FaultSpec()
    if not spec:
        return fs
    seen: dict[str, str] = {}
    for item in spec.split(","):
        item = item.strip()
        if not item:
            raise FaultSpecError(f"--faults {spec!r}: an empty item (two commas, or one at an end); "
                                 "expected KEY=VALUE[,KEY=VALUE...]")
        key, sep, value = item.partition("=")
        if not sep:
            raise FaultSpecError(f"--faults: {item!r} is not KEY=VALUE")
        key = key.strip().lower()
        # A fault named twice would silently keep only one value: say which two collide.
        # Links and stations are told apart by the AGV or device they name.
        what = key
        if key == "kill-link":
            what = f"{key}={value.partition('@')[0].strip()}"
        elif key in ("station-fail", "station-stuck"):
            what = f"station {value.strip()}"
        if what in seen:
            raise FaultSpecError(f"--faults: {item!r} repeats {seen[what]!r}; name each fault once")
        seen[what] = item
        if key == "radio-loss":
            fs.radio_loss = _prob(key, value)
        elif key == "latency":
            fs.latency_s = _duration(key, value)
        elif key == "jitter":
            fs.jitter_s = _duration(key, value)
        elif key == "camera-drop":
            fs.camera_drop = _prob(key, value)
        elif key == "kill-link":
            fs.kill_link.append(_at(key, value))
        elif key in ("station-fail", "station-stuck"):
            try:
                dev = int(value)
            except ValueError:
                raise FaultSpecError(f"--faults {key}={value}: expected a PLC device number") from None
            fs.station_faults[dev] = "fail" if key == "station-fail" else "stuck"
        else:
            raise FaultSpecError(
                f"--faults: unknown fault {key!r}; known: radio-loss, latency, jitter, camera-drop, "
                f"kill-link, station-fail, station-stuck")
    return fs


ONE_OFF_KEYS = ("kill-link", "station-fail", "station-stuck")


def resume_faults(spec: str | None) -> str | None:
    """The faults a resumed run keeps from the journal's spec: the radio and camera ones.

    The one-off faults (a link killed, a station failing) are what stopped the run; the
    operator fixed them before resuming, so replaying them would only stop it again."""
    if not spec:
        return spec
    parse_faults(spec)  # a bad spec is reported as such, not silently trimmed
    kept = [item.strip() for item in spec.split(",")
            if item.strip() and item.partition("=")[0].strip().lower() not in ONE_OFF_KEYS]
    return ",".join(kept) or None
