"""`pipeless stop --plant PLANT`: STOP to every AGV of a plant, now.

While a `pipeless run` of that plant is going it holds the robots' links, so the command
asks the run through its stop channel (pipeless/execute/stop_channel.py): the run sends
STOP to every AGV at its next tick and ends resumable (`pipeless run --resume JOURNAL`).
Without a run it opens each AGV's link itself, handshakes (a new session already stops the
firmware's motion) and sends STOP until the robot acknowledges it; a VDA 5050 vehicle
(`vda5050://` URI) gets the instant action cancelOrder over its broker and is stopped when
its state says it stands (pipeless/vda5050/stop.py).

Exit codes (the rule of every command): 0 every AGV was stopped (or a simulated plant has no
run, so nothing moves) · 1 a run did not end in time, or an AGV refused the STOP · 2 bad
input (the plant file) · 3 an AGV could not be reached.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import click

from .common import DEFAULT_PLANT_WORDS, EXIT_FAILED, EXIT_OK, EXIT_UNREACHABLE, emit_json, fail


@click.command("stop")
@click.option("--plant", type=click.Path(dir_okay=False), default=None,
              help="Plant file whose AGVs to stop (default: " + DEFAULT_PLANT_WORDS + ").")
@click.option("--timeout", type=click.FloatRange(min=0.5, max=600), default=30.0, show_default=True,
              help="Seconds to wait for a running run to end (it may be planning) or an AGV to answer.")
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
def stop_cmd(plant: str | None, timeout: float, as_json: bool) -> None:
    """STOP to every AGV of the plant, also while a `pipeless run` of it is going."""
    from ..execute.stop_channel import stop_runs
    from ..model.plant import load_plant

    p = load_plant(plant)
    runs = stop_runs(p.source, timeout_s=timeout)
    if runs:
        out = {"plant": str(p.source), "via": "run", "runs": runs, "agvs": [a.name for a in p.agvs]}
        code = EXIT_OK if all(r["state"] == "ended" for r in runs) else EXIT_FAILED
    elif p.is_simulated:
        out = {"plant": str(p.source), "via": "none", "runs": [], "agvs": [a.name for a in p.agvs],
               "message": f"no run of plant {p.name!r} is going; its simulated AGVs move only inside one"}
        code = EXIT_OK
    else:
        results = _stop_links(p, timeout)
        out = {"plant": str(p.source), "via": "links", "runs": [], "agvs": results}
        code = max((r["exit"] for r in results), default=EXIT_OK)
    if as_json:
        emit_json(out)
    else:
        _print(out)
    if code != EXIT_OK:
        fail(_failure(out), code)


def _stop_links(plant, timeout: float) -> list[dict]:
    """Every AGV's link at once (a robot that does not answer must not delay the others)."""
    with ThreadPoolExecutor(max_workers=max(1, len(plant.agvs))) as pool:
        return list(pool.map(lambda ia: _stop_one(plant, ia[0], ia[1], timeout), enumerate(plant.agvs)))


def _stop_one(plant, index: int, spec, timeout: float) -> dict:
    from ..agv.errors import CommandError, HandshakeError, VersionError
    from ..link import LinkError, UriError
    from ..model.plant import plant_line
    from ..session import SessionTimeout
    from ..session.ops import agv_stop

    where = plant_line(plant, ("agvs", index, "uri"), f"agvs[{index}].uri")
    if spec.uri.startswith("vda5050://"):
        return _stop_vehicle(spec, where, timeout)
    try:
        r = agv_stop(spec.uri, timeout=min(timeout, 5.0))
        out = {"agv": spec.name, "uri": spec.uri, "stopped": True, "exit": EXIT_OK,
               "robot_id": r["robot_id"], "state": r["state"], "rtt_s": r["rtt_s"]}
        if spec.robot_id is not None and r["robot_id"] != spec.robot_id:
            # Stopped all the same (a stop harms no robot), but the plant file is wrong.
            out["warning"] = (f"{where}: the robot at this URI is robot {r['robot_id']}, the plant file "
                              f"says {spec.robot_id}: are two URIs swapped?")
        return out
    except (HandshakeError, LinkError, VersionError, UriError) as exc:
        code, why = EXIT_UNREACHABLE, str(exc)
    except (CommandError, SessionTimeout) as exc:
        code, why = EXIT_FAILED, str(exc)
    return {"agv": spec.name, "uri": spec.uri, "stopped": False, "exit": code, "error": f"{where}: {why}"}


def _stop_vehicle(spec, where: str, timeout: float) -> dict:
    from ..vda5050 import BrokerUnreachable, VdaError
    from ..vda5050.stop import VehicleNotStopped, stop_vehicle

    try:
        r = stop_vehicle(spec.uri, timeout=min(timeout, 10.0))
        return {"agv": spec.name, "uri": spec.uri, "stopped": True, "exit": EXIT_OK,
                "robot_id": None, "state": f"order cancelled ({r['cancel']})", "rtt_s": r["rtt_s"]}
    except BrokerUnreachable as exc:
        code, why = EXIT_UNREACHABLE, str(exc)
    except (VehicleNotStopped, VdaError) as exc:
        code, why = EXIT_FAILED, str(exc)
    return {"agv": spec.name, "uri": spec.uri, "stopped": False, "exit": code, "error": f"{where}: {why}"}


def _print(out: dict) -> None:
    if out["via"] == "run":
        for r in out["runs"]:
            if r["state"] == "ended":
                click.echo(f"run {r['pid']}: every AGV stopped ({', '.join(out['agvs'])}); "
                           f"run {r.get('status')}: {r.get('message')}")
            else:
                click.echo(f"run {r['pid']}: {r['state']} ({r.get('message', 'no answer in time')})")
    elif out["via"] == "none":
        click.echo(out["message"])
    else:
        for a in out["agvs"]:
            if a["stopped"]:
                who = f"robot id {a['robot_id']}, " if a["robot_id"] is not None else ""
                click.echo(f"{a['agv']} ({a['uri']}): stopped, {who}state {a['state']}")
                if a.get("warning"):
                    click.echo(f"warning: {a['warning']}", err=True)
            else:
                click.echo(f"{a['agv']} ({a['uri']}): NOT stopped: {a['error']}")


def _failure(out: dict) -> str:
    if out["via"] == "run":
        late = [str(r["pid"]) for r in out["runs"] if r["state"] != "ended"]
        return (f"run {', '.join(late)} was asked to stop and did not end in time; its AGVs' "
                f"watchdogs stop them when its link goes quiet")
    bad = [a["agv"] for a in out["agvs"] if not a["stopped"]]
    return f"not stopped: {', '.join(bad)}"


COMMANDS = [stop_cmd]
