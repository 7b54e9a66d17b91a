"""Signed frames end to end on simulated robots (SIL firmware, keys in the emulated
EEPROM from the plant file's key_file entries), judged on the simulator's ground truth:
with a key, forged, replayed and unsigned frames move nothing, a signed session works,
timestamps survive a reboot of the Mega, and the host drops unsigned robot frames."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from pipeless.agv.errors import KeyMismatchError
from pipeless.model.keyfile import new_key, write_key_file
from pipeless.model.plant import PlantError, load_plant
from pipeless.model.resources import default_plant
from pipeless.protocol import Trailer, encode_frame, enum_value
from pipeless.protocol.eeprom import read_mark
from pipeless.protocol.signing import LINK_HOST, LinkSigner, wall_timestamp
from pipeless.protocol import default_codec
from pipeless.session import Session

DT = 0.005


def keyed_plant(tmp_path: Path, names=("agv1",)) -> Path:
    """The default plant with key files for `names` (in a keys/ folder beside it)."""
    doc = yaml.safe_load(Path(default_plant()).read_text(encoding="utf-8"))
    (tmp_path / "keys").mkdir()
    for a in doc["agvs"]:
        if a["name"] in names:
            a["key_file"] = f"keys/{a['name']}.key"
            write_key_file(tmp_path / a["key_file"], new_key())
    path = tmp_path / "plant.yaml"
    path.write_text(yaml.safe_dump(doc), encoding="utf-8")
    return path


def travelled(robot, since) -> float:
    p = robot.pose
    return math.hypot(p.x - since.x, p.y - since.y)


class Recorder:
    """Wraps the client's transport: keeps every frame the host wrote."""

    def __init__(self, tr):
        self.tr = tr
        self.uri = tr.uri
        self.frames: list[bytes] = []

    def write(self, data):
        self.frames.append(bytes(data))
        self.tr.write(data)

    def read(self):
        return self.tr.read()

    def close(self):
        self.tr.close()


@pytest.fixture
def keyed(tmp_path):
    plant = load_plant(keyed_plant(tmp_path))
    s = Session(["sim://agv1"], plant=plant, seed=0, dt=DT)
    c = s.client("agv1")
    c.transport = Recorder(c.transport)
    s.connect()
    yield s, c, s.sim.robots["agv1"]
    s.close()


def test_signed_session_moves_and_every_robot_frame_is_checked(keyed):
    s, c, robot = keyed
    assert c.info["keyed"] == 1 and c.signer is not None
    start = robot.pose
    cmd = s.execute(c.move(200, 150), timeout=20)
    assert cmd.status == "done"
    s.run_for(0.5)
    assert travelled(robot, start) == pytest.approx(200, abs=10)
    assert c.stats.bad_signature == 0 and c.stats.frames_in > 10
    # Every host frame but the HELLO went out signed.
    from pipeless.protocol import decode_frame
    sent = [decode_frame(f[:-1]) for f in c.transport.frames]
    assert all(m.trailer.signed and m.trailer.link_id == LINK_HOST
               for m in sent if m.name != "HELLO")


def _intruder_move(s, c, key: bytes | None, mm: int = 300) -> bytes:
    """A MOVE in the client's current session, unsigned (key None) or signed with key."""
    if key is None:
        return encode_frame("MOVE", 77, trailer=Trailer(c.session), distance_mm=mm,
                            speed_mm_s=150)
    return LinkSigner(key, default_codec()).encode("MOVE", 77, c.session, distance_mm=mm,
                                                    speed_mm_s=150)


def moved_by(s, robot, frames, gap: float) -> float:
    """Write frames onto the robot's radio link `gap` s apart, wait 2 s: mm it moved."""
    here = robot.pose
    for f in frames:
        s.sim.transport("agv1").write(f)
        s.run_for(gap)
    s.run_for(2.0)
    return travelled(robot, here)


@pytest.mark.parametrize("kind", ["unsigned", "forged"])
def test_unsigned_and_forged_frames_move_nothing(keyed, kind):
    s, c, robot = keyed
    frame = _intruder_move(s, c, None if kind == "unsigned" else new_key())
    assert moved_by(s, robot, [frame] * 3, 0.3) < 1.0


def test_replayed_frames_move_nothing(keyed):
    s, c, robot = keyed
    cmd = s.execute(c.move(200, 150), timeout=20)
    assert cmd.status == "done"
    long_frames = [f for f in c.transport.frames if len(f) > 25]   # the MOVE (31 B), the HELLO
    assert long_frames
    s.run_for(0.5)
    assert moved_by(s, robot, long_frames, 0.2) < 1.0


def test_timestamps_survive_a_reboot(keyed):
    s, c, robot = keyed
    cmd = s.execute(c.move(150, 150), timeout=20)
    assert cmd.status == "done"
    recorded = list(c.transport.frames)
    opened = c.sessions_opened
    mark = read_mark(robot.fw.eeprom())
    assert mark is not None and mark > wall_timestamp() + 1e8   # a block (~45 min) ahead
    s.sim.faults.fw_reboot("agv1")
    # The client sees BOOT and opens a new session (a HELLO behind the robot's restored
    # clock is NACKed REPLAYED, the NACK's timestamp moves the client's clock on) ...
    s.run_until(lambda: c.sessions_opened > opened and c.state == "ready", 5.0, "new session")
    assert c.signer.ts > mark      # it follows the robot's clock, not only its own
    s.run_for(0.5)
    here = robot.pose
    # ... while everything recorded before the reboot is refused (the timestamp mark
    # restored from the emulated EEPROM is above all of it).
    assert moved_by(s, robot, recorded, 0.05) < 1.0
    cmd = s.execute(c.move(100, 150), timeout=20)
    assert cmd.status == "done"
    s.run_for(0.5)
    assert travelled(robot, here) == pytest.approx(100, abs=10)


def test_host_drops_unsigned_robot_frames(keyed):
    s, c, robot = keyed
    turn = c.turn(math.radians(170), 80)
    s.run_until(lambda: turn.status == "acked", 3.0, "turn acked")
    before = c.stats.bad_signature
    # A spoofed TURN_DONE from the robot's side of the radio, unsigned.
    spoof = encode_frame("EVENT", 200, trailer=Trailer(c.session),
                         code=enum_value("event", "TURN_DONE"), ref_seq=turn.seq, detail=0)
    robot.up.send(spoof, s.sim.now)
    s.run_for(0.2)
    assert c.stats.bad_signature == before + 1
    assert not turn.finished
    s.wait(turn, timeout=20)
    assert turn.status == "done"


def test_signed_session_on_the_avr_image_under_simavr(tmp_path):
    """The real Mega image reads its key from the emulated EEPROM, signs what it sends and
    runs only signed frames."""
    plant = load_plant(keyed_plant(tmp_path))
    s = Session(["sim://agv1"], plant=plant, seed=0, dt=DT, firmware="avr")
    try:
        s.connect()
        c, robot = s.client("agv1"), s.sim.robots["agv1"]
        assert c.info["keyed"] == 1
        start = robot.pose
        s.sim.transport("agv1").write(_intruder_move(s, c, None))
        s.run_for(1.0)
        assert travelled(robot, start) < 1.0
        cmd = s.execute(c.move(200, 150), timeout=30)
        assert cmd.status == "done"
        s.run_for(0.5)
        assert travelled(robot, start) == pytest.approx(200, abs=10)
        assert c.stats.bad_signature == 0
    finally:
        s.close()


def test_a_keyed_robot_refuses_a_host_without_its_key(tmp_path):
    plant = load_plant(keyed_plant(tmp_path))
    s = Session(["sim://agv1"], plant=plant, seed=0, dt=DT, keys={"sim://agv1": None})
    try:
        with pytest.raises(KeyMismatchError, match="key_file"):
            s.connect()
    finally:
        s.close()


def test_a_missing_key_file_is_a_located_plant_error(tmp_path):
    path = keyed_plant(tmp_path)
    (tmp_path / "keys" / "agv1.key").unlink()
    with pytest.raises(PlantError) as exc:
        load_plant(path)
    text = str(exc.value)
    assert f"{path}:" in text and "agv1.key" in text and "no such key file" in text


def test_a_key_in_the_plant_file_is_refused(tmp_path):
    doc = yaml.safe_load(Path(default_plant()).read_text(encoding="utf-8"))
    doc["agvs"][0]["key"] = "00" * 32
    path = tmp_path / "plant.yaml"
    path.write_text(yaml.safe_dump(doc), encoding="utf-8")
    with pytest.raises(PlantError, match="never keys"):
        load_plant(path)


def test_unsigned_links_are_announced_once(capsys, monkeypatch):
    import pipeless.session as session_mod
    monkeypatch.setattr(session_mod, "_unsigned_said", False)
    for _ in range(2):
        session_mod.warn_unsigned(["udp://10.0.0.7:5000"])
    err = capsys.readouterr().err
    assert err.count("warning: unsigned link to udp://10.0.0.7:5000") == 1


def test_a_simulated_robot_is_not_announced_as_an_open_radio(capsys, monkeypatch):
    import pipeless.session as session_mod
    monkeypatch.setattr(session_mod, "_unsigned_said", False)
    s = Session(["sim://agv1"], seed=0, dt=DT)
    s.close()
    assert "unsigned link" not in capsys.readouterr().err
    assert session_mod._unsigned_said is False


def test_a_host_with_a_key_refuses_a_robot_without_one():
    s = Session(["sim://agv1"], seed=0, dt=DT, keys={"sim://agv1": new_key()})
    try:
        # A simulated robot's key is the plant file's: the hint says so, not how to flash one.
        with pytest.raises(KeyMismatchError, match="takes its key from the plant file"):
            s.connect()
    finally:
        s.close()


def test_a_host_with_another_key_is_told_so(tmp_path):
    plant = load_plant(keyed_plant(tmp_path))
    s = Session(["sim://agv1"], plant=plant, seed=0, dt=DT, keys={"sim://agv1": new_key()})
    try:
        with pytest.raises(KeyMismatchError, match="not this robot's"):
            s.connect()
    finally:
        s.close()


def test_agv_key_command_writes_key_file_and_eeprom_image(tmp_path):
    import json
    import os
    from click.testing import CliRunner
    from pipeless.cli import main
    from pipeless.model.keyfile import read_key_file
    from pipeless.protocol.eeprom import RECORD_LEN, read_mark
    key_file, out = tmp_path / "agv3.key", tmp_path / "agv3.hex"
    r = CliRunner().invoke(main, ["agv", "key", "--new", "--key-file", str(key_file),
                                  "--robot-id", "3", "--model", "create2", "--out", str(out),
                                  "--json"])
    assert r.exit_code == 0, r.output
    res = json.loads(r.stdout)
    assert res["created"] and res["robot_id"] == 3 and res["bytes"] == RECORD_LEN
    assert os.stat(key_file).st_mode & 0o777 == 0o600
    key = read_key_file(key_file)
    image = b""
    for line in out.read_text().splitlines():
        rec = bytes.fromhex(line[1:])
        assert sum(rec) & 0xFF == 0           # Intel HEX checksum
        if rec[3] == 0:
            image += rec[4:-1]
    assert image[:4] == bytes((0xA5, 3, 2, 0x5A)) and image[4:36] == key
    assert read_mark(image) == res["timestamp_mark"] > 0
    # A key file is never overwritten, and a bad one is a located error (exit 2).
    r = CliRunner().invoke(main, ["agv", "key", "--new", "--key-file", str(key_file),
                                  "--robot-id", "3", "--out", str(out)])
    assert r.exit_code == 2 and "never overwritten" in r.output
    key_file.write_text("# comment\nnot-hex\n")
    r = CliRunner().invoke(main, ["agv", "key", "--key-file", str(key_file), "--robot-id", "3",
                                  "--out", str(out)])
    assert r.exit_code == 2 and f"{key_file}:2:" in r.output and "Traceback" not in r.output


def test_agv_move_with_the_plant_key_and_with_a_wrong_key_file(tmp_path):
    from click.testing import CliRunner
    from pipeless.cli import main
    plant = keyed_plant(tmp_path)
    r = CliRunner().invoke(main, ["agv", "move", "sim://agv1", "--plant", str(plant),
                                  "--distance", "200", "--speed", "150"])
    assert r.exit_code == 0, r.output
    assert "unsigned" not in r.output
    wrong = tmp_path / "wrong.key"
    write_key_file(wrong, new_key())
    r = CliRunner().invoke(main, ["agv", "move", "sim://agv1", "--plant", str(plant),
                                  "--key-file", str(wrong), "--distance", "200"])
    assert r.exit_code == 2 and "not this robot's" in r.output and "Traceback" not in r.output


def test_a_key_file_for_an_unkeyed_simulated_robot_says_where_its_key_comes_from(tmp_path):
    from click.testing import CliRunner
    from pipeless.cli import main
    key = tmp_path / "host.key"
    write_key_file(key, new_key())
    r = CliRunner(mix_stderr=False).invoke(main, ["agv", "info", "sim://agv1", "--key-file", str(key)])
    assert r.exit_code == 2 and "takes its key from the plant file" in r.stderr, r.stderr
    assert "--port PORT" not in r.stderr   # no robot to flash
