"""What the end-to-end tests share: the loopback plant served by `pipeless sim serve`, and
reading the JSON-lines files (journals, ground truth) a running process is still writing."""

from __future__ import annotations

import importlib.util
import json
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
CLI = Path(sys.executable).parent / "pipeless"
LOOPBACK_PLANT = REPO_ROOT / "examples" / "plants" / "loopback.yaml"
LOOPBACK_PORTS = ("47311", "47320", "47330")   # AGV bridge, PLC, camera in loopback.yaml


def read_jsonl(path: Path) -> list[dict]:
    """Every complete record of a JSON-lines file (none if it is not there yet); a line being
    written at this moment is left out."""
    out = []
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                pass
    return out


@pytest.fixture(name="read_jsonl")
def _read_jsonl():
    return read_jsonl


def load_test_module(relpath: str, name: str):
    """Another suite's test module, loaded by its path under the repository (the bad servers
    and the schema spy the host tests built are reused here, not written again)."""
    spec = importlib.util.spec_from_file_location(name, REPO_ROOT / relpath)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(name="load_test_module")
def _load_test_module():
    return load_test_module


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def loopback(request, tmp_path_factory):
    """loopback.yaml on free ports, written to a directory of the module's own (a plant file
    of its own: `pipeless stop` on it reaches only these runs), served by `pipeless sim serve
    --plant … --truth TMP/truth.jsonl` plus the module's LOOPBACK_SERVE_ARGS. Yields
    {"tmp", "plant", "truth", "server"}; stops the server afterwards."""
    tmp = tmp_path_factory.mktemp("loopback")
    extra_args = tuple(getattr(request.module, "LOOPBACK_SERVE_ARGS", ()))
    if not CLI.exists():
        pytest.fail(f"the pipeless CLI is missing at {CLI}: run `make venv`")
    text = LOOPBACK_PLANT.read_text()
    for port in LOOPBACK_PORTS:
        assert text.count(port) == 1, f"{LOOPBACK_PLANT} must name port {port} once"
        text = text.replace(port, str(_free_port()))
    plant = tmp / "loopback.yaml"
    plant.write_text(text)
    truth = tmp / "truth.jsonl"
    server = subprocess.Popen([str(CLI), "sim", "serve", "--plant", str(plant), "--truth", str(truth), *extra_args],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO_ROOT)
    try:
        line = server.stdout.readline()
        assert line.strip() == "ready", f"sim serve did not start: {line!r} {server.stderr.read()[-2000:]}"
        yield {"tmp": tmp, "plant": plant, "truth": truth, "server": server}
    finally:
        server.send_signal(signal.SIGTERM)
        try:
            server.wait(timeout=15)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()
