"""The control loop stays on time with every misbehaving device at once, on a loopback AGV.

`pipeless sim serve --plant loopback.yaml` serves the AGV's firmware (simulated Create) behind
a TCP serial bridge in real time. One wall-clock loop (the same Session `pipeless run` uses
on hardware) keeps that AGV turning with DRIVE while it also polls, every tick, one PLC of
each bad kind and reads one camera of each bad kind (tests/host/execute/test_bounded_loop.py
has the servers, in a process of their own). Every device call is timed by the loop's
DeviceMeter. Bars: no call takes more than 20 ms of the loop thread's CPU time, and the
firmware's 250 ms link watchdog never fires (no WATCHDOG_STOP). With six camera workers in
this process and the machine loaded, the loop's own time (wall − run-queue wait) also holds
waits for the interpreter lock while another thread is preempted, so here it is printed, not
asserted; test_bounded_loop.py asserts it per device, one device at a time. Then a device that blocks 150 ms trips the overrun guard, which sends
STOP to the AGV and names that device.
"""

from __future__ import annotations

import time

from pipeless.execute.loop_guard import DeviceMeter, Metered, OverrunGuard
from pipeless.model.plant import load_plant
from pipeless.session import Session
from pipeless.stations.base import DeviceOp, OpStatus
from pipeless.stations.framing import Framing
from pipeless.stations.plc_tcp import PlcTcpDriver
from pipeless.vision.mjpeg import MjpegStreamSource

DRIVE_S = 4.0


def test_no_device_stalls_the_loop_and_the_watchdog_never_fires(loopback, load_test_module):
    bad = load_test_module("tests/host/execute/test_bounded_loop.py", "bounded_loop_servers")
    servers = cams = None
    session = None
    try:
        meter = DeviceMeter()
        session = Session([load_plant(loopback["plant"]).agvs[0].uri], dt=0.01)
        session.connect()
        client = session.client()
        client.transport = Metered(client.transport, meter, "AGV link")

        servers = bad.BadServers([("plc", b) for b in bad.PLC_KINDS] +
                                 [("camera", b) for b in bad.CAMERA_KINDS])
        plcs = []
        for behaviour in bad.PLC_KINDS:
            drv = PlcTcpDriver(port=servers.ports[("plc", behaviour)], framing=Framing({"kind": "text"}),
                               io_timeout_s=0.3, retries=1)
            plcs.append([Metered(drv, meter, f"PLC {behaviour}"), None])
        cams = []
        for behaviour in bad.CAMERA_KINDS:
            src = MjpegStreamSource(servers.url(behaviour), expect_size=(1600, 1200)).start()
            cams.append(Metered(src, meter, f"camera {behaviour}"))

        def devices(now: float) -> None:
            for slot in plcs:
                drv, handle = slot
                if handle is None or drv.poll(handle, now).status is not OpStatus.RUNNING:
                    slot[1] = drv.start(DeviceOp(3, "open", 500, duration_s=0.1), now)  # again
            for cam in cams:
                cam.read(now)

        session.add_hook(devices)
        stops: list[str] = []
        guard = OverrunGuard(meter, lambda: (stops.append("STOP"), client.stop()), limit_s=0.1)
        session.execute(client.drive(60, -60), timeout=3)     # turning in place
        end = time.monotonic() + DRIVE_S
        while time.monotonic() < end:
            guard.begin()
            session.tick()
            guard.end()
        events = [e.name for e in client.pop_events()]
        figures = meter.figures()
        print("device calls:", figures, "worst tick ms:", round(1000 * guard.worst_tick_s, 2))
        assert "WATCHDOG_STOP" not in events, events
        assert not stops, f"the overrun guard tripped: {guard.trips}"
        for name, f in figures.items():
            assert f["worst_cpu_ms"] <= 20.0, (name, f)
        assert figures["AGV link"]["calls"] > 100

        # A device that blocks 150 ms: the guard sends STOP and names it.
        class Stuck:
            def poll(self):
                time.sleep(0.15)

        stuck = Metered(Stuck(), meter, "PLC stuck-in-read")
        guard.begin()
        session.tick()
        stuck.poll()
        over = guard.end()
        assert over is not None and over.device == "PLC stuck-in-read" and stops == ["STOP"]
        session.run_until(lambda: client.telemetry is not None and client.telemetry.state == "IDLE"
                          and not client.motion_active, 2.0, "the AGV stops")
    finally:
        for cam in cams or ():
            cam.close()
        if servers is not None:
            servers.close()
        if session is not None:
            session.close()
