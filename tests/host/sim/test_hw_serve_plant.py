"""`sim serve --plant HW.yaml` (sim/serve_plant.py): every resource of a hardware plant file
is served where the file says, and the host's ordinary hardware code talks to it — the AGV
link (TCP serial bridge, pty symlink, UDP), the PLC, the MJPEG camera with the AGV in view."""

from __future__ import annotations

import math
import socket
import threading
import time
from pathlib import Path

import pytest

from pipeless.execute.hardware import camera_config, open_agvs, open_camera, open_stations
from pipeless.model.plant import load_plant
from pipeless.session.serve_plant import ServeError, serve_plant

REPO_ROOT = Path(__file__).resolve().parents[3]

LOOPBACK = REPO_ROOT / "examples" / "plants" / "loopback.yaml"
AGV_URI = "serial://socket://127.0.0.1:47311"


def _free_port(kind=socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _plant(tmp_path: Path, uri: str | None = None) -> Path:
    text = LOOPBACK.read_text()
    text = text.replace("47320", str(_free_port())).replace("47330", str(_free_port()))
    text = text.replace(AGV_URI, uri or f"serial://socket://127.0.0.1:{_free_port()}")
    p = tmp_path / "hw.yaml"
    p.write_text(text)
    return p


class _Server:
    def __init__(self, plant: Path):
        self.ready: dict | None = None
        self.error: Exception | None = None
        self.summary: dict | None = None
        self._stop = False
        self.thread = threading.Thread(target=self._run, args=(plant,), daemon=True)
        self.thread.start()
        end = time.monotonic() + 20
        while self.ready is None and self.error is None and time.monotonic() < end:
            time.sleep(0.02)
        if self.error is not None:
            raise self.error
        assert self.ready is not None, "serve_plant did not get ready"

    def _run(self, plant):
        try:
            self.summary = serve_plant(plant, on_ready=lambda r: setattr(self, "ready", r),
                                       should_stop=lambda: self._stop)
        except Exception as exc:  # handed to the test thread
            self.error = exc

    def stop(self):
        self._stop = True
        self.thread.join(timeout=10)


def test_whole_plant_is_served_and_the_host_talks_to_all_of_it(tmp_path):
    p = _plant(tmp_path)
    plant = load_plant(p)
    srv = _Server(p)
    try:
        assert set(srv.ready) == {"agv1", "plc", "camera"}
        driver = open_stations(plant)               # a status request answered
        driver.close()
        loop = open_camera(plant, camera_config(plant))
        session, agvs = open_agvs(plant, on_command=None, dt=0.01)
        try:
            assert agvs["agv1"].client.connected
            fixes = []
            end = time.monotonic() + 8
            while not fixes and time.monotonic() < end:
                session.tick()
                fixes = loop.step(session.now)
            assert fixes, "the camera stream never showed the AGV"
            x, y, _th = fixes[0].pose
            start = plant.agvs[0].start
            assert math.hypot(x - start.x, y - start.y) < 15.0, fixes[0]
        finally:
            session.close()
            loop.source.close()
    finally:
        srv.stop()
    assert srv.summary["agvs"]["agv1"]["bytes_to_agv"] > 0
    assert srv.summary["plc"]["connections"] >= 1
    assert srv.summary["camera"]["frames"] >= 1


@pytest.mark.parametrize("kind", ["pty", "udp"])
def test_other_link_kinds(tmp_path, kind):
    if kind == "pty":
        uri = f"serial://{tmp_path}/dev/agv1"
    else:
        uri = f"udp://127.0.0.1:{_free_port(socket.SOCK_DGRAM)}?local={_free_port(socket.SOCK_DGRAM)}"
    p = _plant(tmp_path, uri)
    srv = _Server(p)
    try:
        session, agvs = open_agvs(load_plant(p), on_command=None, dt=0.01)
        assert agvs["agv1"].client.connected
        session.close()
    finally:
        srv.stop()
    if kind == "pty":
        assert not (tmp_path / "dev" / "agv1").exists()   # the symlink is removed again


def test_busy_port_is_a_clear_error(tmp_path):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        port = busy.getsockname()[1]
        p = _plant(tmp_path, f"serial://socket://127.0.0.1:{port}")
        with pytest.raises(ServeError, match=f"AGV agv1: cannot listen on 127.0.0.1:{port}"):
            serve_plant(p, on_ready=lambda r: None, duration=0.1)


def test_simulated_plant_file_is_refused():
    with pytest.raises(ServeError, match="simulated already"):
        serve_plant(REPO_ROOT / "examples" / "plants" / "avr-test.yaml", on_ready=lambda r: None,
                    duration=0.1)


def test_no_fake_robots_under_dev():
    with pytest.raises(ServeError, match="under /dev"):
        serve_plant(REPO_ROOT / "examples" / "plants" / "lab-hardware.yaml", on_ready=lambda r: None,
                    duration=0.1)


def test_sim_serve_exit_codes_tell_a_wrong_plant_file_from_a_busy_port(tmp_path):
    """A plant file sim serve cannot serve is bad input (2), and so is a port someone else holds
    (the file chose it, as --bind does for the dashboard): each says which."""
    from click.testing import CliRunner

    from pipeless.cli import main

    def serve(plant):
        return CliRunner(mix_stderr=False).invoke(main, ["sim", "serve", "--plant", str(plant), "--duration", "0.1"])

    r = serve(REPO_ROOT / "examples" / "plants" / "avr-test.yaml")
    assert r.exit_code == 2 and "simulated already" in r.stderr, (r.exit_code, r.stderr)
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        port = busy.getsockname()[1]
        r = serve(_plant(tmp_path, f"serial://socket://127.0.0.1:{port}"))
    assert r.exit_code == 2 and f"cannot listen on 127.0.0.1:{port}: Address already in use" in r.stderr, \
        (r.exit_code, r.stderr)
