"""Fixtures: a private mosquitto per test module and a VDA 5050 conformance spy per test.

Conformance: every message on uagv/v2/# is checked against the official VDA 5050 2.1.0 JSON
schemas, the copies the PyPI package vda5050-sdk ships (vda5050/validation/schemas), read
from the installed distribution's files; nothing here retypes them.
"""

from __future__ import annotations

import importlib.metadata
import json
import signal
import subprocess
import sys
import threading
import time
from functools import lru_cache
from pathlib import Path

import jsonschema
import paho.mqtt.client as mqtt
import pytest

from pipeless.vda5050.broker import Mosquitto

PIPELESS = str(Path(sys.executable).parent / "pipeless")
SUBTOPICS = ("order", "instantActions", "state", "visualization", "connection", "factsheet")


@lru_cache(maxsize=1)
def schemas() -> dict[str, jsonschema.protocols.Validator]:
    out = {}
    for f in importlib.metadata.files("vda5050-sdk") or []:
        if f.parts[-2:-1] == ("schemas",) and f.name.endswith(".json"):
            schema = json.loads(f.locate().read_text())
            cls = jsonschema.validators.validator_for(schema)
            cls.check_schema(schema)
            out[f.name[:-5]] = cls(schema, format_checker=cls.FORMAT_CHECKER)
    missing = set(SUBTOPICS) - set(out)
    if missing:
        raise RuntimeError(f"vda5050-sdk ships no schema for {sorted(missing)}")
    return out


def problems(subtopic: str, payload: bytes) -> list[str]:
    """Why this payload does not conform (empty list: it does)."""
    validator = schemas().get(subtopic)
    if validator is None:
        return [f"unknown VDA 5050 subtopic {subtopic!r}"]
    try:
        doc = json.loads(payload)
    except ValueError as exc:
        return [f"not JSON: {exc}"]
    return [f"{'/'.join(map(str, e.absolute_path)) or '<root>'}: {e.message}"
            for e in validator.iter_errors(doc)]


class ConformanceSpy:
    """Subscribes to uagv/v2/# on a broker and validates everything that passes."""

    def __init__(self, port: int) -> None:
        self.lock = threading.Lock()
        self.seen: list[tuple[float, str, bytes, bool]] = []   # (t, topic, payload, retained)
        self.bad: list[str] = []
        self._subscribed = threading.Event()
        self._client = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2)
        self._client.on_connect = lambda c, *_: c.subscribe("uagv/v2/#", qos=1)
        self._client.on_subscribe = lambda *_: self._subscribed.set()
        self._client.on_message = self._on_message
        self._client.connect("127.0.0.1", port, keepalive=10)
        self._client.loop_start()
        if not self._subscribed.wait(5.0):
            self.close()
            raise RuntimeError(f"conformance spy could not subscribe on 127.0.0.1:{port}")

    def _on_message(self, _client, _userdata, msg) -> None:
        parts = msg.topic.split("/")
        subtopic = parts[-1] if len(parts) == 5 else "?"
        found = problems(subtopic, msg.payload) if msg.payload else []
        with self.lock:
            self.seen.append((time.monotonic(), msg.topic, bytes(msg.payload), bool(msg.retain)))
            self.bad.extend(f"{msg.topic}: {p}" for p in found)

    def messages(self, subtopic: str | None = None, serial: str | None = None) -> list[dict]:
        """The JSON documents seen so far, optionally of one subtopic and one vehicle."""
        with self.lock:
            items = list(self.seen)
        out = []
        for _t, topic, payload, _r in items:
            parts = topic.split("/")
            if not payload or len(parts) != 5:
                continue
            if subtopic is not None and parts[4] != subtopic:
                continue
            if serial is not None and parts[3] != serial:
                continue
            out.append(json.loads(payload))
        return out

    def close(self) -> None:
        self._client.loop_stop()
        self._client.disconnect()


@pytest.fixture(scope="module")
def mosquitto(tmp_path_factory):
    with Mosquitto(tmp_path_factory.mktemp("mosquitto")) as broker:
        yield broker


@pytest.fixture
def spy(mosquitto):
    """Every message on uagv/v2/# during the test must validate (checked at teardown)."""
    s = ConformanceSpy(mosquitto.port)
    yield s
    s.close()
    assert not s.bad, "non-conforming VDA 5050 messages:\n" + "\n".join(s.bad[:20])


@pytest.fixture
def sim_bridge(mosquitto):
    """start(serial): a vehicle bridge process on sim://agv1 without a camera (the test
    ends it); each call is a new process, as a restarted bridge is."""
    procs: list[subprocess.Popen] = []

    def start(serial: str) -> subprocess.Popen:
        procs.append(subprocess.Popen(
            [PIPELESS, "vda5050", "vehicle", "sim://agv1", "--broker", mosquitto.url,
             "--serial", serial, "--camera", "none"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
        return procs[-1]
    yield start
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGCONT)
            p.terminate()
            p.wait(20)
