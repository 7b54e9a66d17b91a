"""The plant file: stations, dock lanes, AGVs, limits. Loaded into plain dataclasses.

Units inside: mm, mm/s, radians, seconds (the file uses degrees for headings).
The dock lane geometry here is the one the simulator, router and executor all use:
`docked_pose` is where the AGV centre is when its bumper touches the end stop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Sequence

from .keyfile import KeyFileError, read_key_file
from .plant_check import validate_plant_doc
from .pose import Pose
from .resources import default_plant
from .yamlcheck import Problems, YamlSyntaxError, parse_yaml

DEFAULT_PLANT = default_plant()
CREATE_RADIUS_MM = 165.0


class PlantError(ValueError):
    """A plant file is invalid; the message names the file, line and column."""


@dataclass(frozen=True)
class Station:
    name: str
    type: str  # storage | mixing | filling | charging
    approach: Pose
    lane_mm: float
    tape_offset_mm: float
    tape_width_mm: float
    colours: tuple[str, ...] = ()
    capacity: int = 0
    times: dict[str, float] = field(default_factory=dict)

    @property
    def docked_pose(self) -> Pose:
        return self.approach.offset(self.lane_mm)

    @property
    def end_stop(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """The end-stop face as a segment across the lane, where the bumper touches."""
        face = self.approach.offset(self.lane_mm + CREATE_RADIUS_MM)
        a, b = face.offset(0, -200), face.offset(0, 200)
        return (a.x, a.y), (b.x, b.y)

    def tape_lines(self) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        """Centre lines of the two tapes, from 100 mm before the approach pose to the end stop."""
        lines = []
        for side in (+1, -1):
            a = self.approach.offset(-100, side * self.tape_offset_mm)
            b = self.approach.offset(self.lane_mm + CREATE_RADIUS_MM, side * self.tape_offset_mm)
            lines.append(((a.x, a.y), (b.x, b.y)))
        return lines


@dataclass(frozen=True)
class AgvSpec:
    name: str
    robot_id: int
    model: str  # create1 | create2
    uri: str
    start: Pose
    start_docked: str | None = None
    spare: bool = False
    battery_pct: float = 100.0  # charge at the start of a plan (planning estimate)
    park: Pose | None = None  # where the AGV waits between layers (default: its start)
    # False: the robot may not be moved (under repair, no battery). Planning never gives it
    # work or a move; it is a standing obstacle that every route goes around.
    movable: bool = True
    # The robot's signing key file (model/keyfile.py), absolute; None = unsigned link.
    key_file: Path | None = None

    def signing_key(self) -> bytes | None:
        """The key from key_file (checked readable when the plant was loaded)."""
        return read_key_file(self.key_file) if self.key_file is not None else None


@dataclass(frozen=True)
class Limits:
    speed_mm_s: float = 200.0
    accel_mm_s2: float = 200.0
    turn_rate_rad_s: float = math.radians(90)
    footprint_mm: float = 330.0
    safety_margin_mm: float = 130.0


@dataclass
class Plant:
    name: str
    floor: tuple[float, float, float, float]  # x_min, x_max, y_min, y_max
    limits: Limits
    stations: dict[str, Station]
    agvs: list[AgvSpec]
    hardening_s: float = 60.0
    battery_capacity_mah: float = 3500.0
    exchange_below_pct: float = 30.0
    obstacles: list[tuple[float, float, float, float]] = field(default_factory=list)
    camera: str = "sim"
    stations_driver: object = "sim"
    travel_times: dict | None = None
    source: Path | None = None
    # Planning parameters (file section `planning:`): travel_slack, travel_extra_s,
    # dock_speed_mm_s, dock_s, exchange_s, grid_mm. See planning/travel.py for defaults.
    planning: dict = field(default_factory=dict)
    battery_moving_ma: float = 1500.0
    battery_idle_ma: float = 400.0

    def of_type(self, kind: str) -> list[Station]:
        return [s for s in self.stations.values() if s.type == kind]

    def agv(self, name: str) -> AgvSpec:
        for a in self.agvs:
            if a.name == name:
                return a
        raise KeyError(f"no AGV named {name!r} in plant {self.name!r}")

    def start_pose(self, agv: AgvSpec) -> Pose:
        return self.stations[agv.start_docked].docked_pose if agv.start_docked else agv.start

    @property
    def is_simulated(self) -> bool:
        return all(a.uri.startswith("sim://") for a in self.agvs)


@dataclass
class PlanningView(Plant):
    """The plant as the planner sees it (planning/view.py builds one): every approach pose
    moved `mouth_mm` out of its lane, tape guards among the obstacles. A type of its own,
    so the router, the executor and the run tell a view from a plant by isinstance."""

    mouth_mm: float = 0.0


def _pose(v) -> Pose:
    x, y, deg = (float(t) for t in v)
    return Pose(x, y, math.radians(deg))


PlantCheck = Callable[["Plant"], Iterable[tuple[tuple, str]]]


def load_plant(path: str | Path | None = None, checks: Sequence[PlantCheck] = ()) -> Plant:
    """Load and validate a plant file (default: the packaged default plant).

    Raises PlantError listing every mistake as "file:line:col: what was expected". Each of
    `checks` (a higher layer's test of the valid plant, e.g. planning's reachability) adds
    its problems as (document path, message) to the same located list."""
    p = Path(path) if path else DEFAULT_PLANT
    try:
        doc, locs, dups = parse_yaml(p)
    except OSError as exc:
        raise PlantError(f"{p}: cannot read plant file: {exc.strerror}") from None
    except YamlSyntaxError as exc:
        raise PlantError(str(exc)) from None
    pr = Problems(str(p), locs)
    pr.items.extend(dups)
    validate_plant_doc(doc, pr)
    if not pr:
        plant = plant_from_dict(doc, source=p)
        for where, message in _crowded_agvs(plant):
            pr.add(where, message)
        for i, a in enumerate(plant.agvs):   # a key file that cannot be used is the plant's error
            if a.key_file is not None:
                try:
                    read_key_file(a.key_file)
                except KeyFileError as exc:
                    pr.add(("agvs", i, "key_file"), f"AGV {a.name!r}: {exc}")
        for check in checks:   # they need the whole, valid plant
            for where, message in check(plant):
                pr.add(where, message)
    if pr:
        err = PlantError(pr.text())
        err.errors = pr.messages()
        raise err
    return plant


def _crowded_agvs(plant: Plant) -> Iterable[tuple[tuple, str]]:
    """Two AGVs that start, or park, closer than the distance every plan keeps between AGVs
    (footprint_mm + safety_margin_mm): no plan could ever pass the check, so the plant file
    is wrong, and saying so beats routing for a minute and rejecting the result."""
    need = plant.limits.footprint_mm + plant.limits.safety_margin_mm
    places = [("start", lambda a: plant.start_pose(a)), ("park", lambda a: a.park)]
    for what, pose_of in places:
        seen: list = []
        for i, a in enumerate(plant.agvs):
            pose = pose_of(a)
            if pose is None:
                continue
            key = what if what == "park" or a.start_docked is None else "start_docked"
            for b in seen:
                d = math.hypot(pose.x - pose_of(b).x, pose.y - pose_of(b).y)
                if what == "start" and a.start_docked is not None and a.start_docked == b.start_docked:
                    yield (("agvs", i, key), f"AGV {a.name!r} starts docked at {a.start_docked}, where AGV "
                           f"{b.name!r} starts; a lane holds one AGV")
                    break
                if d < need:
                    verb = "starts" if what == "start" else "parks"
                    yield (("agvs", i, key), f"AGV {a.name!r} {verb} {d:.0f} mm from AGV {b.name!r}; AGVs "
                           f"need {need:.0f} mm between them (limits.footprint_mm + safety_margin_mm)")
                    break
            seen.append(a)


def _relative_to(plant_file: Path | None, path: str) -> Path:
    """A path named in the plant file: relative to the file's folder."""
    base = plant_file.resolve().parent if plant_file is not None else Path.cwd()
    return (base / Path(path).expanduser()).resolve()


def plant_from_dict(doc: dict, source: Path | None = None) -> Plant:
    lane = doc.get("lane_defaults", {})
    stations = {}
    for s in doc["stations"]:
        stations[s["name"]] = Station(
            name=s["name"],
            type=s["type"],
            approach=_pose(s["approach"]),
            lane_mm=float(s.get("lane_mm", lane.get("lane_mm", 450))),
            tape_offset_mm=float(s.get("tape_offset_mm", lane.get("tape_offset_mm", 160))),
            tape_width_mm=float(s.get("tape_width_mm", lane.get("tape_width_mm", 19))),
            colours=tuple(s.get("colours", ())),
            capacity=int(s.get("capacity", 0)),
            times={k: float(v) for k, v in (s.get("times") or {}).items()},
        )
    agvs = [
        AgvSpec(
            name=a["name"],
            robot_id=int(a["robot_id"]),
            model=a.get("model", "create1"),
            uri=a.get("uri", f"sim://{a['name']}"),
            start=_pose(a.get("start", [0, 0, 0])),
            start_docked=a.get("start_docked"),
            spare=bool(a.get("spare", False)),
            battery_pct=float(a.get("battery_pct", 100)),
            park=_pose(a["park"]) if a.get("park") is not None else None,
            movable=bool(a.get("movable", True)),
            key_file=(_relative_to(source, a["key_file"]) if a.get("key_file") else None),
        )
        for a in doc["agvs"]
    ]
    lim = doc.get("limits", {})
    limits = Limits(
        speed_mm_s=float(lim.get("speed_mm_s", 200)),
        accel_mm_s2=float(lim.get("accel_mm_s2", 200)),
        turn_rate_rad_s=math.radians(float(lim.get("turn_rate_deg_s", 90))),
        footprint_mm=float(lim.get("footprint_mm", 330)),
        safety_margin_mm=float(lim.get("safety_margin_mm", 130)),
    )
    f = doc["floor"]
    bat = doc.get("battery", {})
    return Plant(
        name=doc.get("name", "plant"),
        floor=(float(f["x_min"]), float(f["x_max"]), float(f["y_min"]), float(f["y_max"])),
        limits=limits,
        stations=stations,
        agvs=agvs,
        hardening_s=float(doc.get("hardening_s", 60)),
        battery_capacity_mah=float(bat.get("capacity_mah", 3500)),
        exchange_below_pct=float(bat.get("exchange_below_pct", 30)),
        obstacles=[(o["x_min"], o["x_max"], o["y_min"], o["y_max"]) for o in doc.get("obstacles") or []],
        camera=doc.get("camera", "sim"),
        stations_driver=doc.get("stations_driver", "sim"),
        travel_times=doc.get("travel_times"),
        source=source,
        planning=dict(doc.get("planning") or {}),
        battery_moving_ma=float(bat.get("moving_ma", 1500)),
        battery_idle_ma=float(bat.get("idle_ma", 400)),
    )


def plant_line(plant: Plant, path: tuple, label: str | None = None) -> str:
    """'FILE:LINE (label)' for a value of the plant file, e.g. ('agvs', 0, 'uri')."""
    label = label or _dotted(path)
    if plant.source is None:
        return f"plant {plant.name!r} ({label})"
    try:
        _doc, locs, _ = parse_yaml(plant.source)
        line, _col = Problems(str(plant.source), locs).loc(path)
        return f"{plant.source}:{line} ({label})"
    except Exception:  # the file was valid a moment ago; a location is a courtesy only
        return f"{plant.source} ({label})"


def _dotted(path: tuple) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (("." if out else "") + str(p))
    return out
