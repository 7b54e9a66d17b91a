"""Schema check of a plant file, run by load_plant before anything is built from it.

Every mistake is collected with its file, line and column (see yamlcheck.Problems); the
keys and their meaning are documented in examples/plants/default.yaml.
"""

from __future__ import annotations

from .create import MARKED_ROBOT_IDS
from .link_uri import UriSyntaxError, parse_uri
from .yamlcheck import (Problems, check_keys, is_number, need_list, need_mapping, need_number,
                        need_text, type_name)

# Camera streams OpenCV's FFmpeg back end opens by URL.
CAMERA_URL_SCHEMES = ("rtsp", "rtsps", "http", "https", "rtmp", "udp", "tcp")
STATION_TYPES = ("storage", "mixing", "filling", "charging")
TOP_REQUIRED = {"floor", "stations", "agvs"}
TOP_OPTIONAL = {"name", "limits", "lane_defaults", "hardening_s", "battery", "obstacles", "camera",
                "stations_driver", "travel_times", "planning", "description"}
LIMIT_KEYS = {"speed_mm_s", "accel_mm_s2", "turn_rate_deg_s", "footprint_mm", "safety_margin_mm"}
LANE_KEYS = {"lane_mm", "tape_offset_mm", "tape_width_mm"}
STATION_KEYS = {"name", "type", "approach", "colours", "capacity", "times"} | LANE_KEYS
TIMES_REQUIRED = {"storage": {"pickup", "pickup_docked", "dropoff"}, "mixing": {"mix"},
                  "filling": {"per_100ml"}, "charging": set()}
PLANNING_KEYS = {"travel_slack", "travel_extra_s", "dock_speed_mm_s", "dock_s", "exchange_s", "clear_s", "grid_mm"}
BATTERY_KEYS = {"capacity_mah", "exchange_below_pct", "moving_ma", "idle_ma"}
AGV_KEYS = {"name", "robot_id", "model", "uri", "start", "start_docked", "spare", "battery_pct", "park", "movable",
            "key_file"}
# Hardware sections (used by `pipeless run` on a hardware plant): the camera block is model
# (model/camera.py); a stations driver's block beyond its type is checked by that driver.
CAMERA_KEYS = {"source", "calibration", "latency_s", "rate_hz"}
STATION_DRIVERS = ("sim", "plc-tcp")
HOME = "home"  # travel_times place meaning "an AGV's start/parking pose"


def validate_plant_doc(doc, pr: Problems) -> None:
    """Add every problem of a parsed plant document to `pr`."""
    if not need_mapping(pr, doc, (), "a plant file"):
        return
    check_keys(pr, doc, (), TOP_REQUIRED, TOP_OPTIONAL, "the plant")
    if "name" in doc:
        need_text(pr, doc["name"], ("name",), "the plant name")
    floor = _floor(pr, doc.get("floor")) if "floor" in doc else None
    _numbers_section(pr, doc, "limits", LIMIT_KEYS, positive=True)
    _numbers_section(pr, doc, "lane_defaults", LANE_KEYS | {"dock_speed_mm_s"}, positive=True)
    _numbers_section(pr, doc, "planning", PLANNING_KEYS, positive=False)
    _numbers_section(pr, doc, "battery", BATTERY_KEYS, positive=False)
    bat = doc.get("battery")
    if isinstance(bat, dict) and is_number(bat.get("exchange_below_pct")):
        need_number(pr, bat["exchange_below_pct"], ("battery", "exchange_below_pct"), "battery.exchange_below_pct", 0, maximum=100)
    if "hardening_s" in doc:
        need_number(pr, doc["hardening_s"], ("hardening_s",), "hardening_s", minimum=0)
    names = _stations(pr, doc.get("stations"), floor) if "stations" in doc else {}
    _agvs(pr, doc.get("agvs"), floor, names) if "agvs" in doc else None
    if doc.get("obstacles") is not None:
        _obstacles(pr, doc["obstacles"])
    if doc.get("travel_times") is not None:
        _travel_times(pr, doc["travel_times"], names)
    if "camera" in doc:
        _camera(pr, doc["camera"])
    if "stations_driver" in doc:
        _stations_driver(pr, doc["stations_driver"])


def _camera(pr, cam) -> None:
    """camera: sim | CALIBRATION.yaml | {source, calibration, latency_s, rate_hz}."""
    if isinstance(cam, str):
        if not cam.strip():
            pr.add(("camera",), "camera must be 'sim', a calibration file or {source: …, calibration: …}")
        return
    if not isinstance(cam, dict):
        pr.add(("camera",), f"camera must be 'sim', a calibration file or {{source: …, calibration: …}}, got {type_name(cam)}")
        return
    check_keys(pr, cam, ("camera",), {"source"}, CAMERA_KEYS - {"source"}, "camera")
    src = cam.get("source")
    if "source" in cam and not ((isinstance(src, int) and not isinstance(src, bool) and src >= 0)
                                or (isinstance(src, str) and src.strip())):
        pr.add(("camera", "source"), f"camera.source must be a device index, /dev/videoN, a URL or a file, got {type_name(src)} {src!r}")
    elif isinstance(src, str) and "://" in src:
        scheme = src.split("://", 1)[0].lower()
        if scheme not in CAMERA_URL_SCHEMES:
            pr.add(("camera", "source"), f"camera.source {src!r}: unknown URL scheme {scheme!r}; use one of "
                   f"{', '.join(s + '://' for s in CAMERA_URL_SCHEMES)}, a device or a file")
    if "calibration" in cam:
        need_text(pr, cam["calibration"], ("camera", "calibration"), "camera.calibration (a camera model file)")
    if "latency_s" in cam:
        need_number(pr, cam["latency_s"], ("camera", "latency_s"), "camera.latency_s", minimum=0, maximum=5)
    if "rate_hz" in cam:
        need_number(pr, cam["rate_hz"], ("camera", "rate_hz"), "camera.rate_hz", minimum=0, strict=True, maximum=120)


def _stations_driver(pr, drv) -> None:
    """stations_driver: sim, or a mapping whose `type` names the driver. The driver checks the
    rest of its own block when it is built from the plant (pipeless.stations.config)."""
    path = ("stations_driver",)
    if drv == "sim":
        return
    if not isinstance(drv, dict):
        pr.add(path, f"stations_driver must be 'sim' or {{type: plc-tcp, host: …, port: …}}, got {type_name(drv)} {drv!r}")
        return
    if drv.get("type") not in STATION_DRIVERS:
        pr.add(path + ("type",) if "type" in drv else path,
               f"stations_driver.type must be sim or plc-tcp, got {drv.get('type')!r}")


def _numbers_section(pr, doc, key, allowed, positive):
    if key not in doc:
        return
    sec = doc[key]
    if not need_mapping(pr, sec, (key,), key):
        return
    check_keys(pr, sec, (key,), set(), allowed, key)
    for k, v in sec.items():
        if k in allowed:
            need_number(pr, v, (key, k), f"{key}.{k}", minimum=0, strict=positive)


def _floor(pr, f):
    if not need_mapping(pr, f, ("floor",), "floor"):
        return None
    keys = {"x_min", "x_max", "y_min", "y_max"}
    check_keys(pr, f, ("floor",), keys, set(), "floor")
    if not all(k in f and need_number(pr, f[k], ("floor", k), f"floor.{k}") for k in sorted(keys)):
        return None
    if f["x_min"] >= f["x_max"]:
        pr.add(("floor", "x_max"), f"floor.x_max ({f['x_max']:g}) must be greater than x_min ({f['x_min']:g})")
        return None
    if f["y_min"] >= f["y_max"]:
        pr.add(("floor", "y_max"), f"floor.y_max ({f['y_max']:g}) must be greater than y_min ({f['y_min']:g})")
        return None
    return (f["x_min"], f["x_max"], f["y_min"], f["y_max"])


def _pose(pr, v, path, what, floor) -> bool:
    if not isinstance(v, list) or len(v) != 3:
        pr.add(path, f"{what} must be [x_mm, y_mm, heading_deg], got {type_name(v)} {v!r}")
        return False
    if not all(need_number(pr, c, path + (i,), f"{what}[{i}]") for i, c in enumerate(v)):
        return False
    if floor and not (floor[0] <= v[0] <= floor[1] and floor[2] <= v[1] <= floor[3]):
        pr.add(path, f"{what} ({v[0]:g}, {v[1]:g}) lies outside the floor x {floor[0]:g}…{floor[1]:g}, y {floor[2]:g}…{floor[3]:g}")
        return False
    return True


def _stations(pr, sts, floor) -> dict[str, str]:
    names: dict[str, str] = {}
    types: list[str] = []   # one per station, also one whose name is a duplicate
    if not need_list(pr, sts, ("stations",), "stations"):
        return names
    for i, s in enumerate(sts):
        path = ("stations", i)
        if not need_mapping(pr, s, path, f"station {i + 1}"):
            continue
        check_keys(pr, s, path, {"name", "type", "approach"}, STATION_KEYS - {"name", "type", "approach"}, f"station {i + 1}")
        name = s.get("name")
        if "name" in s and need_text(pr, name, path + ("name",), "a station name"):
            if name in names:
                pr.add(path + ("name",), f"station name {name!r} is used twice; names must be unique")
        typ = s.get("type")
        if "type" in s and typ not in STATION_TYPES:
            pr.add(path + ("type",), f"station type must be one of {', '.join(STATION_TYPES)}, got {typ!r}")
            typ = None
        if typ:
            types.append(typ)
        if isinstance(name, str) and typ:
            names.setdefault(name, typ)
        if "approach" in s:
            _pose(pr, s["approach"], path + ("approach",), f"station {name!r} approach", floor)
        for k in sorted(LANE_KEYS):
            if k in s:
                need_number(pr, s[k], path + (k,), f"{k} of station {name!r}", minimum=0, strict=True)
        if typ == "filling":
            cols = s.get("colours")
            if cols is None:
                pr.add(path, f"filling station {name!r} needs 'colours' (a list of colour names)")
            elif need_list(pr, cols, path + ("colours",), f"colours of station {name!r}"):
                for k, c in enumerate(cols):
                    need_text(pr, c, path + ("colours", k), "a colour")
        elif "colours" in s:
            pr.add(path + ("colours",), f"only filling stations have colours; {name!r} is a {typ} station", key=True)
        if typ == "storage":
            if "capacity" not in s:
                pr.add(path, f"storage station {name!r} needs 'capacity' (how many vessels it holds)")
            else:
                need_number(pr, s["capacity"], path + ("capacity",), "storage capacity", minimum=1, integer=True)
        times = s.get("times")
        if typ in TIMES_REQUIRED:
            req = TIMES_REQUIRED[typ]
            if times is None:
                if req:
                    pr.add(path, f"{typ} station {name!r} needs 'times' with {', '.join(sorted(req))} (seconds)")
            elif need_mapping(pr, times, path + ("times",), f"times of station {name!r}"):
                for k in sorted(req - set(times)):
                    pr.add(path + ("times",), f"times of {typ} station {name!r} are missing {k!r} (seconds)")
                for k, v in times.items():
                    need_number(pr, v, path + ("times", k), f"time {k!r} of station {name!r}", minimum=0)
    for typ, lo in (("storage", 1), ("mixing", 1), ("filling", 1)):
        n = types.count(typ)
        if n < lo:
            pr.add(("stations",), f"the plant needs at least one {typ} station")
        if typ in ("storage", "mixing") and n > 1:
            pr.add(("stations",), f"the plant may have only one {typ} station, found {n}")
    return names


def _agvs(pr, agvs, floor, stations: dict[str, str]) -> None:
    if not need_list(pr, agvs, ("agvs",), "agvs"):
        return
    names: set = set()
    ids: set = set()
    uris: dict = {}
    for i, a in enumerate(agvs):
        path = ("agvs", i)
        if not need_mapping(pr, a, path, f"AGV {i + 1}"):
            continue
        if "key" in a:
            pr.add(path + ("key",), "plant files name key files (key_file: PATH, relative to the "
                   "plant file), never keys", key=True)
            a = {k: v for k, v in a.items() if k != "key"}
        check_keys(pr, a, path, {"name", "robot_id"}, AGV_KEYS - {"name", "robot_id"}, f"AGV {i + 1}")
        if "key_file" in a:
            need_text(pr, a["key_file"], path + ("key_file",), "key_file (a path)")
        name = a.get("name")
        if "name" in a and need_text(pr, name, path + ("name",), "an AGV name"):
            if name in names:
                pr.add(path + ("name",), f"AGV name {name!r} is used twice; names must be unique")
            names.add(name)
        if "robot_id" in a and need_number(pr, a["robot_id"], path + ("robot_id",), "robot_id", minimum=0, maximum=255, integer=True):
            if a["robot_id"] not in MARKED_ROBOT_IDS:
                pr.add(path + ("robot_id",), f"robot_id {a['robot_id']} has no LED marker: the camera tells robots "
                       f"{', '.join(map(str, MARKED_ROBOT_IDS))} apart by the extra LEDs on their marker PCBs, "
                       "so a plant runs at most four robots, each with one of these ids")
            elif a["robot_id"] in ids:
                pr.add(path + ("robot_id",), f"robot_id {a['robot_id']} is used twice")
            ids.add(a["robot_id"])
        if "model" in a and a["model"] not in ("create1", "create2"):
            pr.add(path + ("model",), f"model must be create1 or create2, got {a['model']!r}")
        uri_problem = _uri_problem(a["uri"]) if "uri" in a else None
        if uri_problem:
            pr.add(path + ("uri",), f"AGV {name!r}: {uri_problem}")
        else:
            uri = a.get("uri", f"sim://{name}")
            if uri in uris:
                pr.add(path + ("uri",) if "uri" in a else path,
                       f"AGV {name!r} has the link {uri} of AGV {uris[uri]!r}; every AGV needs its own link "
                       "(a robot obeys only its own host)")
            uris.setdefault(uri, name)
        if "start" in a and "start_docked" in a:
            pr.add(path + ("start_docked",), "give either start or start_docked, not both", key=True)
        if "start" in a:
            _pose(pr, a["start"], path + ("start",), f"start of AGV {name!r}", floor)
        elif "start_docked" in a:
            sd = a["start_docked"]
            if not isinstance(sd, str) or sd not in stations:
                pr.add(path + ("start_docked",), f"start_docked names no station of this plant: {sd!r}; expected one of: {', '.join(sorted(stations))}")
        else:
            pr.add(path, f"AGV {name!r} needs 'start' [x, y, heading] or 'start_docked' (a station name)")
        if "park" in a:
            _pose(pr, a["park"], path + ("park",), f"park of AGV {name!r}", floor)
        for flag in ("spare", "movable"):
            if flag in a and not isinstance(a[flag], bool):
                pr.add(path + (flag,), f"{flag} must be true or false, got {a[flag]!r}")
        if "battery_pct" in a:
            need_number(pr, a["battery_pct"], path + ("battery_pct",), "battery_pct", minimum=0, maximum=100)


def _obstacles(pr, obs) -> None:
    if not need_list(pr, obs, ("obstacles",), "obstacles", nonempty=False):
        return
    keys = {"x_min", "x_max", "y_min", "y_max"}
    for i, o in enumerate(obs):
        path = ("obstacles", i)
        if not need_mapping(pr, o, path, f"obstacle {i + 1}"):
            continue
        check_keys(pr, o, path, keys, set(), f"obstacle {i + 1}")
        if all(k in o and need_number(pr, o[k], path + (k,), f"obstacle {i + 1} {k}") for k in sorted(keys)):
            if o["x_min"] >= o["x_max"] or o["y_min"] >= o["y_max"]:
                pr.add(path, f"obstacle {i + 1} must have x_min < x_max and y_min < y_max")


def _travel_times(pr, tt, stations: dict[str, str]) -> None:
    """travel_times: {from: {to: seconds}}; either direction may be given (symmetric)."""
    if not need_mapping(pr, tt, ("travel_times",), "travel_times"):
        return
    places = set(stations) | {HOME}
    for a, row in tt.items():
        if a not in places:
            pr.add(("travel_times", a), f"travel_times: unknown place {a!r}; expected a station name or {HOME!r}", key=True)
            continue
        if not need_mapping(pr, row, ("travel_times", a), f"travel_times.{a}"):
            continue
        for b, v in row.items():
            if b not in places:
                pr.add(("travel_times", a, b), f"travel_times.{a}: unknown place {b!r}; expected a station name or {HOME!r}", key=True)
            else:
                need_number(pr, v, ("travel_times", a, b), f"travel time {a} → {b}", minimum=0)
    work = [s for s, t in stations.items() if t in ("storage", "mixing", "filling")]
    for i, a in enumerate(work):
        for b in work[i + 1:]:
            if not (isinstance(tt.get(a), dict) and b in tt[a]) and not (isinstance(tt.get(b), dict) and a in tt[b]):
                pr.add(("travel_times",), f"travel_times gives no time between {a!r} and {b!r} (either direction)")


def _uri_problem(uri) -> str | None:
    """Why an AGV's link URI cannot be used (the scheme and the valid ones), or None."""
    if not isinstance(uri, str):
        return f"uri must be text such as sim://NAME, serial:///dev/… or udp://HOST:PORT, got {type_name(uri)} {uri!r}"
    try:
        parse_uri(uri)
    except UriSyntaxError as exc:
        return str(exc)
    return None
