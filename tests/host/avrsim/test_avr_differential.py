"""Differential test: one scripted scenario on the shared-library core (SIL) and on the
emulated Mega image (simavr), through the same simulated plant.

Scenario (a fixed time table, so both runs send byte-identical host frames): handshake,
parameter set, closed-loop move, turn, move to the mixer's dock approach, dock on the
lane, undock, battery low, then a DRIVE with the host gone silent (watchdog stop).

Must match exactly: the sequence of non-telemetry messages (EVENT code and ref_seq,
ACK/NACK/PARAM/INFO). Within tolerance: event details (distances/angles), telemetry
paired by firmware time, and the final ground-truth pose.
"""

from __future__ import annotations

import math

import pytest
import yaml

from pipeless.planning.plant import plant_from_dict
from pipeless.sim import RadioParams, SimPlant
from pipeless.sim.avr import HostSession
from pipeless.sim.firmware import default_elf_path

# Tolerances, SIL vs AVR. The AVR build clocks every byte at 57600 baud and polls from
# millis() (1.024 ms ticks), the SIL sees bytes at the start of each step: the same
# decisions happen a poll or a byte-time apart, which moves a stop by a few mm.
TOL_MM = 25.0
TOL_MRAD = 60.0
TOL_EVENT_DETAIL = {1: 25, 2: 60, 3: 25, 5: 25, 9: 60, 8: 2}  # by event code
TELEMETRY_PAIR_MS = 60  # pair telemetry whose firmware times are this close

DT = 0.01
PLAN = [  # (time s, message, fields) -- the whole host side of the scenario
    (0.0, "HELLO", {"host_major": 1, "host_minor": 0}),
    (0.5, "SET_PARAM", {"param": 2, "value": 700}),            # WATCHDOG_MS
    (1.0, "MOVE", {"distance_mm": 300, "speed_mm_s": 150, "accel_mm_s2": 0}),
    (4.5, "TURN", {"angle_mrad": 1571, "speed_mm_s": 100, "accel_mm_s2": 0}),
    (8.0, "MOVE", {"distance_mm": 300, "speed_mm_s": 150, "accel_mm_s2": 0}),
    (11.5, "DOCK", {"speed_mm_s": 0, "max_distance_mm": 0, "timeout_ms": 0}),
    (18.0, "UNDOCK", {"distance_mm": 250, "speed_mm_s": 150}),
    (21.5, "DRIVE", {"left_mm_s": 80, "right_mm_s": 80}),      # then silence
]
BATTERY_LOW_AT = 20.5  # the battery is set to 25 % (threshold 30 %)
PINGS_UNTIL = 21.4
END = 23.5
EXPECTED_EVENTS = ["BOOT", "MOVE_DONE", "TURN_DONE", "MOVE_DONE", "DOCKED", "UNDOCKED",
                   "BATTERY_LOW", "WATCHDOG_STOP"]
EVENT_NAMES = {1: "MOVE_DONE", 2: "TURN_DONE", 3: "DOCKED", 4: "DOCK_FAILED", 5: "UNDOCKED",
               6: "BUMP", 7: "WHEEL_DROP", 8: "BATTERY_LOW", 9: "WATCHDOG_STOP",
               10: "OI_FAULT", 11: "MODE_CHANGE", 12: "STOPPED", 13: "BOOT"}


def scenario_plant():
    """The default plant with agv1 placed 300 mm below-left of the mixer's approach."""
    from pipeless.planning.plant import load_plant

    base = load_plant()
    with open(base.source) as f:
        doc = yaml.safe_load(f)
    mixer = next(s for s in doc["stations"] if s["name"] == "mixer")
    ax, ay, _ = mixer["approach"]
    doc["agvs"] = [dict(doc["agvs"][0], start=[ax - 300, ay + 300, -90], start_docked=None)]
    return plant_from_dict(doc, base.source)


def run_scenario(firmware: str) -> dict:
    plant = scenario_plant()
    sim = SimPlant(plant, seed=0, firmware=firmware, agvs=["agv1"],
                   radio=RadioParams(loss=0.0))
    host = HostSession(sim, "agv1", dt=DT)
    plan = list(PLAN)
    next_ping = 0.2
    battery_done = False
    n_steps = int(round(END / DT))
    for i in range(n_steps):
        t = i * DT
        while plan and plan[0][0] <= t + 1e-9:
            _, name, fields = plan.pop(0)
            host.send(name, **fields)
        if t + 1e-9 >= next_ping and t <= PINGS_UNTIL:
            host.send("PING")
            next_ping += 0.2
        if not battery_done and t + 1e-9 >= BATTERY_LOW_AT:
            sim.robots["agv1"].battery_pct = 25.0
            battery_done = True
        host.step()
    pose = sim.robots["agv1"].pose
    sim.close()
    return {"received": host.received, "pose": pose}


@pytest.fixture(scope="module")
def runs():
    if default_elf_path() is None:
        pytest.fail("the Mega image is missing: run `make firmware` (build/firmware/pipeless.elf)")
    return {fw: run_scenario(fw) for fw in ("sil", "avr")}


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
        assert abs(a["detail"] - b["detail"]) <= tol, (EVENT_NAMES[a["code"]], a["detail"], b["detail"])


def test_telemetry_within_tolerance(runs):
    tel = {fw: [m for _, m in r["received"] if m.name == "TELEMETRY"] for fw, r in runs.items()}
    avr_by_t = tel["avr"]
    assert len(tel["sil"]) > 100 and abs(len(tel["sil"]) - len(avr_by_t)) <= 3
    paired = 0
    for s in tel["sil"]:
        a = min(avr_by_t, key=lambda m: abs(m["t_ms"] - s["t_ms"]))
        if abs(a["t_ms"] - s["t_ms"]) > TELEMETRY_PAIR_MS:
            continue
        paired += 1
        for k in ("x_mm", "y_mm", "distance_mm"):
            assert abs(s[k] - a[k]) <= TOL_MM, (k, s["t_ms"], s[k], a[k])
        for k in ("heading_mrad", "angle_mrad"):
            d = s[k] - a[k]
            if k == "heading_mrad":
                d = (d + 3142) % 6284 - 3142
            assert abs(d) <= TOL_MRAD, (k, s["t_ms"], s[k], a[k])
        assert abs(s["battery_mv"] - a["battery_mv"]) <= 50
        assert s["bad_frames"] == a["bad_frames"] == 0
        assert s["oi_errors"] == a["oi_errors"] == 0
    assert paired >= 0.9 * len(tel["sil"])


def test_final_pose_within_tolerance(runs):
    ps, pa = runs["sil"]["pose"], runs["avr"]["pose"]
    assert math.hypot(ps.x - pa.x, ps.y - pa.y) <= TOL_MM
    assert abs((ps.theta - pa.theta + math.pi) % (2 * math.pi) - math.pi) <= TOL_MRAD / 1000
