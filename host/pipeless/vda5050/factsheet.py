"""The factsheet: what a pipeless Create is and can do, told to a master as it is.

Speeds and accelerations are the plant's limits (the Create could drive 500 mm/s, but the
vessel spills above 200 mm/s, so the bridge never commands more). The footprint is the
Create's 330 mm disc. Localisation is the robot's own odometry corrected by camera fixes the
master sends as initPosition; edges are driven as straight virtual lines and docking follows
the two tape lines of a station lane to the bumper.
"""

from __future__ import annotations

import math
from typing import Any

from ..model.create import wheelbase_mm
from ..model.plant import CREATE_RADIUS_MM, Limits
from .messages import Headers

WHEEL_DIAMETER_MM = 72.0
# The Roomba-family body is under 9 cm high; the vessel on top is not included.
BODY_HEIGHT_M = 0.09
# A plaster vessel; the Create carries far more, the plant's limit is spilling, not mass.
MAX_LOAD_KG = 1.0

# actionType -> (scopes, parameters (key, type, description), blocking types, what it does)
ACTIONS: dict[str, tuple[list[str], list[tuple[str, str, str]], list[str], str]] = {
    "finePositioning": (["NODE"], [("stationName", "STRING", "the station whose lane to dock in")],
                        ["HARD"], "Dock: follow the lane's tape lines until the bumper touches "
                        "the end stop (firmware line-following dock)."),
    "pick": (["NODE"], [("loadId", "STRING", "id of the vessel"),
                        ("stationName", "STRING", "the station handing it over")],
             ["HARD"], "The station puts a vessel on the AGV; the AGV holds still and records "
             "the load."),
    "drop": (["NODE"], [("loadId", "STRING", "id of the vessel"),
                        ("stationName", "STRING", "the station taking it")],
             ["HARD"], "The station takes the vessel; the AGV holds still and clears the load."),
    "waitForTrigger": (["NODE"], [("triggerType", "STRING", "what the AGV waits for")],
                       ["HARD"], "Hold still while a station works, until the master sends the "
                       "instant action 'trigger' naming this actionId."),
    "trigger": (["INSTANT"], [("actionId", "STRING", "the waitForTrigger action to end")],
                ["NONE"], "End a running waitForTrigger (the station finished)."),
    "startCharging": (["NODE", "INSTANT"], [], ["HARD"],
                      "FINISHED once the Create reports charging (it must be docked on a "
                      "charger); FAILED if no charging source appears within 5 s."),
    "stopCharging": (["NODE", "INSTANT"], [], ["HARD"],
                     "The Create charges whenever it sits on a charger: stopping undocks it."),
    "initPosition": (["NODE", "INSTANT"],
                     [("x", "FLOAT", "m"), ("y", "FLOAT", "m"), ("theta", "FLOAT", "rad"),
                      ("mapId", "STRING", "the plant"), ("lastNodeId", "STRING", "node id")],
                     ["HARD"], "Set the robot's odometry pose (e.g. from a camera fix)."),
    "cancelOrder": (["INSTANT"], [], ["HARD"], "Stop, fail what is left of the order."),
    "startPause": (["INSTANT"], [], ["HARD"], "Stop and hold; the order stays."),
    "stopPause": (["INSTANT"], [], ["HARD"], "Resume the order from where the AGV stands."),
    "stateRequest": (["INSTANT"], [], ["NONE"], "Publish a state now."),
    "factsheetRequest": (["INSTANT"], [], ["NONE"], "Publish this factsheet now."),
}
NODE_ACTIONS = frozenset(k for k, v in ACTIONS.items() if "NODE" in v[0])
INSTANT_ACTIONS = frozenset(k for k, v in ACTIONS.items() if "INSTANT" in v[0])


def _disc(radius_m: float, n: int = 16) -> list[dict[str, float]]:
    return [{"x": round(radius_m * math.cos(2 * math.pi * i / n), 4),
             "y": round(radius_m * math.sin(2 * math.pi * i / n), 4)} for i in range(n)]


def factsheet(headers: Headers, wall_s: float, model: str, limits: Limits,
              firmware: str | None = None, state_period_s: float = 1.0) -> dict[str, Any]:
    wb = wheelbase_mm(model) / 1000.0
    header = headers.make("factsheet", wall_s)
    wheel = {"isActiveDriven": True, "isActiveSteered": False,
             "diameter": WHEEL_DIAMETER_MM / 1000.0, "width": 0.02}
    out: dict[str, Any] = {
        **header,
        "typeSpecification": {
            "seriesName": f"pipeless {model}",
            "seriesDescription": "iRobot Create with an ATmega2560 running the pipeless "
                                 "firmware; carries one vessel between plant stations",
            "agvKinematic": "DIFF", "agvClass": "CARRIER", "maxLoadMass": MAX_LOAD_KG,
            "localizationTypes": ["NATURAL"],
            "navigationTypes": ["VIRTUAL_LINE_GUIDED", "PHYSICAL_LINE_GUIDED"]},
        "physicalParameters": {
            "speedMin": 0.01, "speedMax": limits.speed_mm_s / 1000.0,
            "angularSpeedMax": limits.turn_rate_rad_s,
            "accelerationMax": limits.accel_mm_s2 / 1000.0,
            "decelerationMax": limits.accel_mm_s2 / 1000.0,
            "heightMax": BODY_HEIGHT_M,
            "width": 2 * CREATE_RADIUS_MM / 1000.0, "length": 2 * CREATE_RADIUS_MM / 1000.0},
        "protocolLimits": {
            "maxStringLens": {}, "maxArrayLens": {},
            "timing": {"minOrderInterval": 0.05, "minStateInterval": 0.05,
                       "defaultStateInterval": state_period_s, "visualizationInterval": 0.2}},
        "protocolFeatures": {
            "optionalParameters": [
                {"parameter": "order.nodes.nodePosition.theta", "support": "SUPPORTED"},
                {"parameter": "order.nodes.nodePosition.allowedDeviationXY",
                 "support": "SUPPORTED"},
                {"parameter": "order.edges.maxSpeed", "support": "SUPPORTED"}],
            "agvActions": [
                # blockingTypes goes into the description: the official 2.1.0 schema puts a
                # string enum on that array, so no blockingTypes array validates against it.
                {"actionType": name, "actionDescription": f"{what} Blocking: {'/'.join(blocking)}.",
                 "actionScopes": scopes,
                 "actionParameters": [{"key": k, "valueDataType": t, "description": d,
                                       "isOptional": name != "initPosition"}
                                      for k, t, d in params]}
                for name, (scopes, params, blocking, what) in ACTIONS.items()]},
        "agvGeometry": {
            "wheelDefinitions": [
                {"type": "DRIVE", "position": {"x": 0.0, "y": wb / 2}, **wheel},
                {"type": "DRIVE", "position": {"x": 0.0, "y": -wb / 2}, **wheel},
                {"type": "CASTER", "isActiveDriven": False, "isActiveSteered": False,
                 "position": {"x": 0.13, "y": 0.0}, "diameter": 0.03, "width": 0.02}],
            "envelopes2d": [{"set": "body", "polygonPoints": _disc(CREATE_RADIUS_MM / 1000.0),
                             "description": "the Create's disc"}]},
        "loadSpecification": {
            "loadPositions": ["top"],
            "loadSets": [{"setName": "vessel", "loadType": "vessel",
                          "loadPositions": ["top"], "maxLoadMass": MAX_LOAD_KG,
                          "description": "one plaster vessel on the AGV's top plate"}]},
    }
    if firmware:
        out["vehicleConfig"] = {"versions": [{"key": "firmware", "value": firmware}]}
    return out
