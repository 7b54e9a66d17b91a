"""The simulator side of `pipeless run`: a SimPlant with the real firmware per AGV, a Session
over its sim:// links, the simulated stations and the camera rendered from ground truth and
read by the real localizer. Returns the same RunResources as the hardware set-up, plus the
simulator's ground truth as a TruthSource."""

from __future__ import annotations

import random
from typing import Callable

from ..model.camera import resolve_plant_path
from ..model.plant import Plant, plant_line
from ..session import Session
from ..sim import FirmwareError, RadioParams, SimError, SimPlant
from ..stations import driver_for_plant
from ..vision import CameraModel, Localizer
from ..vision.camera import CameraModelError
from ..vision.sources import open_source
from .agv_runtime import AgvRuntime
from .hardware import HardwareError, open_stations
from .faults import FaultSpec
from .resources import RunResources
from .vision_loop import VisionLoop

CAMERA_LATENCY_S = 0.08


class SimSetupError(RuntimeError):
    """The simulator or its links could not be started; exit_code says which kind."""

    def __init__(self, message: str, exit_code: int) -> None:
        super().__init__(message)
        self.exit_code = exit_code


class SimTruth:
    """The SimPlant's ground truth as a TruthSource."""

    def __init__(self, sim: SimPlant) -> None:
        self.sim = sim

    def poses(self):
        return self.sim.ground_truth()

    def wheels(self, agv: str) -> tuple[float, float]:
        return self.sim.robots[agv].wheel_speeds

    def commanded(self, agv: str) -> tuple[float, float]:
        body = self.sim.robots[agv].body
        return body.cmd_l, body.cmd_r


def open_simulation(plant: Plant, fs: FaultSpec, *, seed: int, firmware: str, dt: float,
                    battery: dict[str, float], on_command: Callable[[Session, str, str, dict], None],
                    vision: bool, camera_rate_hz: float, realtime: bool = False) -> RunResources:
    """Everything a run drives on a simulated `plant` (AGVs where it says, batteries from
    `battery` or the plant file, faults from `fs`)."""
    driver = _stations(plant, fs)  # a real PLC is reached before any robot is started
    base = RadioParams()
    radio = RadioParams(latency_s=base.latency_s + fs.latency_s, jitter_s=base.jitter_s + fs.jitter_s,
                        loss=fs.radio_loss, baud=base.baud, packet_timeout_s=base.packet_timeout_s)
    try:
        sim = SimPlant(plant, seed=seed, firmware=firmware, radio=radio)
    except Exception as exc:
        driver.close()
        # A missing firmware build or a wrong target is configuration (exit 2); the rest failed.
        raise SimSetupError(f"simulator: {exc}", 2 if isinstance(exc, (FirmwareError, SimError)) else 1) from None
    for spec in plant.agvs:
        pct = battery.get(spec.name) or spec.battery_pct
        sim.robots[spec.name].battery_pct = max(0.0, min(100.0, pct))
    session = Session([f"sim://{a.name}" for a in plant.agvs], sim=sim, dt=dt, realtime=realtime)
    try:
        session.connect()
    except Exception as exc:
        session.close()
        driver.close()
        raise SimSetupError(f"connecting to the AGVs failed: {exc}", 3) from None

    agvs: dict[str, AgvRuntime] = {}
    for spec in plant.agvs:
        start = plant.start_pose(spec)
        rt = AgvRuntime(spec.name, spec.robot_id, spec.model, session.client(spec.name),
                        plant.limits.speed_mm_s, plant.limits.accel_mm_s2,
                        lambda agv, name, fields: on_command(session, agv, name, fields),
                        initial_pose=start)
        rt.docked_at = spec.start_docked
        agvs[spec.name] = rt
    vision_loop = _sim_camera(plant, sim, fs, seed, camera_rate_hz) if vision else None
    return RunResources(session, agvs, driver, vision_loop, truth=SimTruth(sim),
                        kill_link=sim.faults.kill_link)


def _stations(plant: Plant, fs: FaultSpec):
    """The plant's stations driver: simulated (with the station faults of `fs`), or a PLC
    the plant names, proven reachable with one status request (exit 3 when it is not)."""
    spec = plant.stations_driver
    if isinstance(spec, dict) and spec.get("type") == "plc-tcp":
        try:
            return open_stations(plant)
        except HardwareError as exc:
            raise SimSetupError(f"the plant's PLC: {exc}; nothing was started (give stations_driver: sim "
                                "to run the stations on their nominal times)", 3) from None
    return driver_for_plant(plant, faults=fs.station_faults)


def sim_camera_model(plant: Plant) -> CameraModel:
    """The camera the simulated plant renders its frames through and reads them with: the
    calibration the plant file names, else the stand-in of the real plant's camera. A named
    file that is missing or damaged is bad input (exit 2), found before anything runs."""
    cam = plant.camera
    calib = cam if isinstance(cam, str) and cam != "sim" else cam.get("calibration") if isinstance(cam, dict) else None
    if not calib:
        return CameraModel.default_sim()
    where = plant_line(plant, ("camera", "calibration") if isinstance(cam, dict) else ("camera",))
    path = resolve_plant_path(plant, str(calib))
    if not path.is_file():
        raise SimSetupError(f"{where}: camera calibration {path} does not exist (the simulated camera "
                            "renders and reads its frames through it; give camera: sim for the "
                            "built-in one)", 2)
    try:
        model = CameraModel.load(path)
    except CameraModelError as exc:
        raise SimSetupError(f"{where}: {exc}", 2) from None
    if not model.has_pose:
        raise SimSetupError(f"{where}: {path} has no floor pose (intrinsics only): the simulated camera "
                            "needs to know where it hangs; run the floor-mapping step of `pipeless "
                            "calibrate`, or give camera: sim", 2)
    return model


def _sim_camera(plant: Plant, sim: SimPlant, fs: FaultSpec, seed: int, rate_hz: float) -> VisionLoop:
    """The plant camera rendered from ground truth, read by the real localizer."""
    camera = sim_camera_model(plant)
    id_of = {spec.name: spec.robot_id for spec in plant.agvs}

    def poses(t):
        return {id_of[n]: p for n, p in sim.ground_truth().items()}

    source = open_source("sim", poses=poses, plant=plant, camera=camera, rate_hz=rate_hz, seed=seed)
    localizer = Localizer(camera, known_ids=set(id_of.values()))
    return VisionLoop(source, localizer, {v: k for k, v in id_of.items()},
                      latency_s=CAMERA_LATENCY_S, drop=fs.camera_drop,
                      rng=random.Random(seed * 7919 + 1))
