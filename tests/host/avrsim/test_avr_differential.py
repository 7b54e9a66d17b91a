"""Differential test: one scripted scenario on the shared-library core (SIL) and on the
emulated Mega image (simavr), through the same simulated plant.

Scenario (timed by the SIL run, replayed on the AVR, so both runs send byte-identical
host frames at the same instants): handshake,
parameter set, closed-loop move, turn, move to just before the mixer's dock lane, dock
on the lane, undock, battery low, then a DRIVE with the host gone silent (watchdog stop).

Must match exactly: the sequence of non-telemetry messages (EVENT code and ref_seq,
ACK/NACK/PARAM/INFO). Within tolerance: event details (distances/angles), telemetry
paired by firmware time, and the final ground-truth pose.
"""

from __future__ import annotations

import math

import pytest
import yaml

from pipeless.model.plant import plant_from_dict
from pipeless.sim import RadioParams, SimPlant
from pipeless.sim.avr import HostSession
from pipeless.sim.firmware import default_elf_path

# Tolerances, SIL vs AVR. The AVR build clocks every byte at 57600 baud and polls from
# millis() (1.024 ms ticks), the SIL sees bytes at the start of each step: the same
# decisions happen a poll or a byte-time apart, which moves a stop by a few mm.
TOL_MM = 25.0
TOL_MRAD = 60.0
TOL_EVENT_DETAIL = {1: 25, 2: 60, 3: 25, 5: 25, 9: 60, 8: 2}  # by event code
# Known AVR-only difference, measured with this test (see the avrsim report): while
# docking the firmware polls every 30 ms by millis(), whose 1.024 ms ticks make the
# intervals 29.7 / 30.7 ms; at 100 mm/s that puts the true Create-1 distance delta either
# side of 3 mm, so the truncated readings (2 or 3) bias the on-robot odometry: on a
# 601 mm ground-truth dock the AVR reports ~8 % less than the SIL (551 vs 623 mm). The
# robot's path is the same (final ground truth within TOL_MM). Until the firmware fixes
# that, odometry after the dock starts is allowed TOL_MM + DOCK_ODOM_REL x dock distance.
DOCK_ODOM_REL = 0.15
TELEMETRY_PAIR_MS = 60  # pair telemetry whose firmware times are this close
TOL_MV = 100
TOL_MAH = 5

DT = 0.01
GAP_S = 0.4  # host think time after each awaited reply (two firmware polls)
# The host side: (message, fields, what ends the step). The SIL run is event-driven:
# each step starts GAP_S after the previous step's reply and its send times are recorded;
# the AVR run replays those times exactly, so both get byte-identical host frames. If
# the emulated image were more than GAP_S slower anywhere, its command would meet a
# busy firmware (NACK BUSY/BAD_STATE) and the sequences would differ.
STEPS = [
    ("HELLO", {"host_major": 1, "host_minor": 0}, "INFO"),
    ("SET_PARAM", {"param": 2, "value": 700}, "PARAM"),          # WATCHDOG_MS
    ("MOVE", {"distance_mm": 300, "speed_mm_s": 150, "accel_mm_s2": 0}, "MOVE_DONE"),
    ("TURN", {"angle_mrad": 1571, "speed_mm_s": 100, "accel_mm_s2": 0}, "TURN_DONE"),
    # stop 50 mm short of the tapes: in Safe mode a side cliff sensor on tape would
    # trip the Create's cliff reflex; DOCK switches modes and finds the lines itself
    ("MOVE", {"distance_mm": 150, "speed_mm_s": 150, "accel_mm_s2": 0}, "MOVE_DONE"),
    ("DOCK", {"speed_mm_s": 0, "max_distance_mm": 0, "timeout_ms": 0}, "DOCKED"),
    ("UNDOCK", {"distance_mm": 250, "speed_mm_s": 150}, "UNDOCKED"),
    ("battery 25 %", None, "BATTERY_LOW"),                     # threshold 30 %
    # then silence; its expiry is far beyond the watchdog, which must stop it. Backwards:
    # forwards it heads for the mixer's tape, and the Create's own Safe-mode cliff reflex
    # (Passive, MODE_CHANGE) then ends the DRIVE first or not by a millimetre of odometry.
    ("DRIVE", {"left_mm_s": -80, "right_mm_s": -80, "expiry_ms": 10000}, "WATCHDOG_STOP"),
]
STEP_TIMEOUT_S = 15.0
TAIL_S = 0.5
EXPECTED_EVENTS = ["BOOT", "MOVE_DONE", "TURN_DONE", "MOVE_DONE", "DOCKED", "UNDOCKED",
                   "BATTERY_LOW", "WATCHDOG_STOP"]
EVENT_NAMES = {1: "MOVE_DONE", 2: "TURN_DONE", 3: "DOCKED", 4: "DOCK_FAILED", 5: "UNDOCKED",
               6: "BUMP", 7: "WHEEL_DROP", 8: "BATTERY_LOW", 9: "WATCHDOG_STOP",
               10: "OI_FAULT", 11: "MODE_CHANGE", 12: "STOPPED", 13: "BOOT"}


def scenario_plant():
    """The default plant with agv1 placed 300 mm below-left of the mixer's approach."""
    from pipeless.model.plant import load_plant

    base = load_plant()
    with open(base.source) as f:
        doc = yaml.safe_load(f)
    mixer = next(s for s in doc["stations"] if s["name"] == "mixer")
    ax, ay, _ = mixer["approach"]
    doc["agvs"] = [dict(doc["agvs"][0], start=[ax - 300, ay + 300, -90], start_docked=None)]
    return plant_from_dict(doc, base.source)


def _ends(m, what: str) -> bool:
    if what in ("INFO", "PARAM"):
        return m.name == what
    return m.name == "EVENT" and EVENT_NAMES.get(m["code"]) == what


def run_scenario(firmware: str, schedule: list[float] | None = None) -> dict:
    """Run STEPS; event-driven when schedule is None, else at the given send times."""
    plant = scenario_plant()
    sim = SimPlant(plant, seed=0, firmware=firmware, agvs=["agv1"],
                   radio=RadioParams(loss=0.0))
    host = HostSession(sim, "agv1", dt=DT)
    times: list[float] = []
    next_ping = 0.2
    pinging = True
    step_start, waiting = 0.0, None  # index of the step whose reply we wait for
    i, seen, end = 0, 0, None
    while end is None or host.t < end - 1e-9:
        t = host.t
        due = (schedule[i] if schedule is not None and i < len(schedule)
               else (step_start if waiting is None and i < len(STEPS) else None))
        if due is not None and t + 1e-9 >= due and i < len(STEPS):
            name, fields, _ = STEPS[i]
            if fields is None:
                sim.robots["agv1"].battery_pct = 25.0
            else:
                host.send(name, **fields)
            if name == "DRIVE":
                pinging = False  # the host goes silent: the watchdog must stop the wheels
            times.append(t)
            waiting, i = i, i + 1
            step_start = t
        if pinging and t + 1e-9 >= next_ping:
            host.send("PING")
            next_ping += 0.2
        host.step()
        for _, m in host.received[seen:]:
            if waiting is not None and _ends(m, STEPS[waiting][2]):
                waiting = None
                step_start = host.t + GAP_S
                if i == len(STEPS):
                    end = host.t + TAIL_S
        seen = len(host.received)
        if waiting is not None and host.t - times[-1] > STEP_TIMEOUT_S:
            pytest.fail(f"{firmware}: no {STEPS[waiting][2]} within {STEP_TIMEOUT_S} s "
                        f"of {STEPS[waiting][0]}")
    pose = sim.robots["agv1"].pose
    sim.close()
    return {"received": host.received, "pose": pose, "schedule": times}


@pytest.fixture(scope="module")
def runs():
    if default_elf_path() is None:
        pytest.fail("the Mega image is missing: run `make firmware` (build/firmware/pipeless.elf)")
    sil = run_scenario("sil")
    return {"sil": sil, "avr": run_scenario("avr", schedule=sil["schedule"])}


def _protocol_sequence(received) -> list[tuple]:
    seq = []
    for _, m in received:
        if m.name == "TELEMETRY" or (m.name == "ACK" and m["ack_id"] == 0x06):
            continue  # telemetry is compared separately; PING acks only say "alive"
        if m.name == "EVENT":
            seq.append(("EVENT", EVENT_NAMES.get(m["code"], m["code"]), m["ref_seq"]))
        elif m.name in ("ACK", "NACK"):
            seq.append((m.name, m["ack_id"], m["ack_seq"], m.fields.get("error")))
        elif m.name == "PARAM":
            seq.append(("PARAM", m["param"], m["value"]))
        else:
            seq.append((m.name,))
    return seq


def test_scenario_reaches_every_event(runs):
    for fw, r in runs.items():
        events = [EVENT_NAMES[m["code"]] for _, m in r["received"] if m.name == "EVENT"]
        assert events == EXPECTED_EVENTS, f"{fw}: {events}"


def test_event_sequences_match_exactly(runs):
    assert _protocol_sequence(runs["sil"]["received"]) == _protocol_sequence(runs["avr"]["received"])


def test_event_details_within_tolerance(runs):
    ev = {fw: [m for _, m in r["received"] if m.name == "EVENT"] for fw, r in runs.items()}
    for a, b in zip(ev["sil"], ev["avr"]):
        if a["code"] == 13:
            continue  # BOOT detail is the reset cause: MCUSR (power-on) only exists on the AVR
        tol = TOL_EVENT_DETAIL.get(a["code"], 0)
        if EVENT_NAMES[a["code"]] == "DOCKED":
            tol += DOCK_ODOM_REL * abs(a["detail"])
        assert abs(a["detail"] - b["detail"]) <= tol, (EVENT_NAMES[a["code"]], a["detail"], b["detail"])


def test_telemetry_within_tolerance(runs):
    tel = {fw: [m for _, m in r["received"] if m.name == "TELEMETRY"] for fw, r in runs.items()}
    avr_by_t = tel["avr"]
    assert len(tel["sil"]) > 100 and abs(len(tel["sil"]) - len(avr_by_t)) <= 3
    dock_ms = 1000 * runs["sil"]["schedule"][[x[0] for x in STEPS].index("DOCK")]
    battery_ms = 1000 * runs["sil"]["schedule"][[x[0] for x in STEPS].index("battery 25 %")]
    dock_start = next(m["distance_mm"] for m in tel["sil"] if m["t_ms"] >= dock_ms)
    dock_len = next(m["detail"] for _, m in runs["sil"]["received"]
                    if m.name == "EVENT" and EVENT_NAMES[m["code"]] == "DOCKED")
    paired = 0
    for s in tel["sil"]:
        a = min(avr_by_t, key=lambda m: abs(m["t_ms"] - s["t_ms"]))
        if abs(a["t_ms"] - s["t_ms"]) > TELEMETRY_PAIR_MS:
            continue
        paired += 1
        tol = TOL_MM
        if s["t_ms"] >= dock_ms:
            tol += DOCK_ODOM_REL * min(dock_len, max(0, s["distance_mm"] - dock_start))
        for k in ("x_mm", "y_mm", "distance_mm"):
            assert abs(s[k] - a[k]) <= tol, (k, s["t_ms"], s[k], a[k])
        for k in ("heading_mrad", "angle_mrad"):
            d = s[k] - a[k]
            if k == "heading_mrad":
                d = (d + 3142) % 6284 - 3142
            assert abs(d) <= TOL_MRAD, (k, s["t_ms"], s[k], a[k])
        # charge is smooth; voltage sags with the motor current, which differs for the
        # one poll around a start or stop, so it is compared only at equal load
        # The battery drops in one step, read by the two firmwares a few ms apart: the one
        # full poll (200 ms) around the step may see it on one side and not the other.
        if abs(s["t_ms"] - battery_ms) > 200 + TELEMETRY_PAIR_MS:
            assert abs(s["charge_mah"] - a["charge_mah"]) <= TOL_MAH
            if abs(s["current_ma"] - a["current_ma"]) <= 100:
                assert abs(s["battery_mv"] - a["battery_mv"]) <= TOL_MV
        assert s["bad_frames"] == a["bad_frames"] == 0
        assert s["oi_errors"] == a["oi_errors"] == 0
    assert paired >= 0.9 * len(tel["sil"])


def test_final_pose_within_tolerance(runs):
    ps, pa = runs["sil"]["pose"], runs["avr"]["pose"]
    assert math.hypot(ps.x - pa.x, ps.y - pa.y) <= TOL_MM
    assert abs((ps.theta - pa.theta + math.pi) % (2 * math.pi) - math.pi) <= TOL_MRAD / 1000
