"""A broker that cannot be reached: refused is told at once, a silent one after the bound;
and a vehicle bridge on one that answers ends on Ctrl-C with 130."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pipeless.vda5050.messages import BrokerUnreachable
from pipeless.vda5050.mqtt import MqttEndpoint, parse_broker_uri

PIPELESS = str(Path(sys.executable).parent / "pipeless")


def _closed_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there now: a connection is refused
    return port


def test_a_refused_connection_is_exit_3_at_once_with_the_uri():
    uri = f"mqtt://127.0.0.1:{_closed_port()}"
    t0 = time.monotonic()
    r = subprocess.run([PIPELESS, "vda5050", "dock", "--broker", uri, "s1", "mixer"],
                       capture_output=True, text=True, timeout=60)
    took = time.monotonic() - t0
    assert r.returncode == 3, r.stderr
    assert uri in r.stderr and "refused" in r.stderr and "Traceback" not in r.stderr
    # The endpoint's own wait is 5 s; a refusal must not sit it out (start-up is the rest).
    ep = MqttEndpoint(parse_broker_uri(uri), "probe")
    t1 = time.monotonic()
    with pytest.raises(BrokerUnreachable, match="refused"):
        ep.start(timeout=5.0)
    assert time.monotonic() - t1 < 1.0, took


def test_a_broker_that_takes_the_connection_and_never_answers_is_waited_for_within_the_bound():
    silent = socket.socket()
    silent.bind(("127.0.0.1", 0))
    silent.listen(4)  # the kernel accepts; nobody ever sends a CONNACK
    try:
        uri = f"mqtt://127.0.0.1:{silent.getsockname()[1]}"
        ep = MqttEndpoint(parse_broker_uri(uri), "probe")
        t0 = time.monotonic()
        with pytest.raises(BrokerUnreachable, match=r"no MQTT broker answered within 1\.5 s") as e:
            ep.start(timeout=1.5)
        took = time.monotonic() - t0
        assert uri in str(e.value)
        assert 1.4 <= took < 3.0
    finally:
        silent.close()


def test_ctrl_c_ends_a_vehicle_bridge_with_130_and_offline(mosquitto):
    """The bridge on a broker that answers: Ctrl-C is exit 130, and the vehicle says OFFLINE
    (a clean end, not the last will)."""
    import json
    import signal

    import paho.mqtt.client as mqtt

    states: list[str] = []
    watcher = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id="watch-connection")
    watcher.on_message = lambda _c, _u, m: states.append(json.loads(m.payload).get("connectionState"))
    watcher.connect("127.0.0.1", mosquitto.port)
    watcher.subscribe("uagv/v2/pipeless/ctrlc1/connection")
    watcher.loop_start()
    p = subprocess.Popen([PIPELESS, "vda5050", "vehicle", "sim://agv1", "--broker", mosquitto.url,
                          "--serial", "ctrlc1", "--camera", "none"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while "ONLINE" not in states and time.monotonic() < deadline and p.poll() is None:
            time.sleep(0.1)
        assert "ONLINE" in states, p.poll()
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
        watcher.loop_stop()
        watcher.disconnect()
    assert p.returncode == 130, err
    assert states[-1] == "OFFLINE" and "Traceback" not in err, (states, err)
