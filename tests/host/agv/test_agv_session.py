"""pipeless.session: the loop, its errors, determinism, and stopping robots on close."""

import pytest

from pipeless.link import LinkError
from pipeless.session import Session, SessionTimeout, make_sim, open_session


def _trace(seed):
    with open_session(["sim://agv1", "sim://agv2"], seed=seed) as s:
        a, b = s.client("agv1"), s.client("agv2")
        s.sim.faults.radio_loss("agv1", 0.1)
        ca, cb = a.move(150, 150), b.turn(1.0, 120)
        s.run_until(lambda: ca.finished and cb.finished, 15, "both")
        s.run_for(0.6)
        return (a.telemetry.fields, b.telemetry.fields, a.stats.as_dict(), b.stats.as_dict(),
                s.sim.robots["agv1"].pose, s.now)


def test_same_seed_same_run():
    assert _trace(11) == _trace(11)


def test_two_agvs_run_in_one_loop():
    with open_session(["sim://agv1", "sim://agv3"]) as s:
        assert set(s.clients) == {"agv1", "agv3"} and set(s.sim.robots) == {"agv1", "agv3"}
        assert s.client("sim://agv3") is s.clients["agv3"]
        with pytest.raises(KeyError, match="name one of"):
            s.client()
        with pytest.raises(KeyError, match="no AGV 'agv2'"):
            s.client("agv2")


def test_session_errors():
    with pytest.raises(LinkError, match="cannot mix"):
        Session(["sim://agv1", "serial:///dev/ttyUSB0"])
    with pytest.raises(LinkError, match="listed twice"):
        Session(["sim://agv1", "sim://agv1"])
    with pytest.raises(LinkError, match="no AGV named 'agv7'.*agv1"):
        Session(["sim://agv7"])
    with pytest.raises(ValueError, match="at least one"):
        Session([])


def test_run_until_times_out_in_session_time():
    with open_session(["sim://agv1"]) as s:
        t0 = s.now
        with pytest.raises(SessionTimeout, match="never did not happen within 2 s"):
            s.run_until(lambda: False, 2.0, "never")
        assert s.now - t0 == pytest.approx(2.0, abs=0.01)


def test_hooks_are_called_every_tick():
    with open_session(["sim://agv1"]) as s:
        seen = []
        s.add_hook(seen.append)
        s.run_for(0.1)
        assert len(seen) == pytest.approx(0.1 / s.dt, abs=2) and seen == sorted(seen)


def test_close_stops_a_moving_robot():
    sim = make_sim(["agv1"])
    s = Session(["sim://agv1"], sim=sim, close_sim=False)
    s.connect()
    c = s.client()
    s.execute(c.drive(150, 150), 2)
    s.run_for(0.5)
    assert sim.robots["agv1"].wheel_speeds != (0, 0)
    speed_at_close = max(abs(v) for v in sim.robots["agv1"].wheel_speeds)
    s.close()
    assert c.dead
    # the session sent STOP: the firmware ended the drive (not the watchdog, later) ...
    assert [e.name for e in c.events if e.name in ("STOPPED", "WATCHDOG_STOP")] == ["STOPPED"]
    sim.advance_to(sim.now + 0.2)    # well inside the 500 ms watchdog
    # ... and the wheels are spinning down
    assert max(abs(v) for v in sim.robots["agv1"].wheel_speeds) < 0.5 * speed_at_close
    sim.close()
