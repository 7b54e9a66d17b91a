"""The run journal: one JSON object per line, and the resume state it implies.

This docstring is the journal format's reference (users parse journals; `pipeless run
--help` and the README point here). Every line is one JSON object with ``type`` (the record
type) and ``t`` (plant time in s, continuing across resumes). The other keys of each type are
the fields of its record dataclass below (`RunRecord`, `TaskEndRecord`, …); keys marked ``*``
are required, the rest optional; a record may carry further keys (a command's arguments, an
event's details), which readers must ignore when they do not know them.

=============  ================================================================================
type           keys
=============  ================================================================================
run            recipe*, recipe_sha256*, plant, plant_sha256*, strategy, seed, firmware, agvs,
               faults_spec, faults, pieces, layers — the first line; the two SHA-256 digests
               bind the journal to the files' contents (checked on resume)
resume         from_t* (plant time the journal had reached), torn_tail, layers_done
hardware       wall_epoch*, agvs, camera, stations (hardware runs: what was opened),
               time_scale (plant seconds per wall second as the run started: 1 on the real
               clock, more on a time-scaled world's clock, `--clock`)
plan           makespan*, tasks*, agvs, route_failures (the plan in force)
cmd            agv*, cmd*, then the command's arguments
event          code* (an `EventCode`), agv, station, then the event's details
task_start     task*, kind, piece, layer, op, station, agv, role
task_end       task*, ok*, same keys as task_start, error, skipped (done before a resume)
vessel         piece*, at* ("storage" or "agv:NAME"), slot, admitted, recovered_from
layer_done     piece*, layer* (that layer's vessel is back in storage, hardening), recovered
pose           agv*, x*, y*, th* (estimate, mm/rad), gx, gy, gth (ground truth), docked,
               battery
agv            agv*, role, state, at (an AGV's role changed: battery exchange)
handover       agv*, station*, pos_mm, head_deg, est_pos_mm, est_head_deg, within, attempt
end            status* (completed | stopped | failed | interrupted), message
=============  ================================================================================

Durability: every line is flushed when written; the file is fsynced after every task_end,
layer_done and end record and before every PLC command (`DurableStations`), so a command the
plant carried out is never missing from the journal. A power cut can still tear the last line;
`read_journal` skips that line (and only that one) and says so, and `Journal.append_to` cuts
it off before appending.

Reading is strict: a line that is not a JSON object, a record of unknown type, a missing key or
a key of the wrong type, and records that contradict the ones before them (a layer finished
while its vessel is on an AGV, a layer finished twice or before the previous one, a run that
says "completed" with layers missing) each raise a `JournalError` naming FILE:LINE.
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import io
import json
import numbers
import os
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, ClassVar


class JournalError(ValueError):
    """The journal cannot be read or does not describe a resumable run; names FILE:LINE."""


# --------------------------------------------------------------------------- event codes
class EventCode(str, enum.Enum):
    """Every ``code`` an event record can carry: the firmware's EVENT codes
    (protocol/messages.yaml, enum ``event``) and the host's own."""

    # firmware (the AGV reports them)
    MOVE_DONE = "MOVE_DONE"
    TURN_DONE = "TURN_DONE"
    DOCKED = "DOCKED"                    # also host: docked in an exchange
    DOCK_FAILED = "DOCK_FAILED"
    UNDOCKED = "UNDOCKED"
    BUMP = "BUMP"
    WHEEL_DROP = "WHEEL_DROP"
    BATTERY_LOW = "BATTERY_LOW"
    WATCHDOG_STOP = "WATCHDOG_STOP"
    OI_FAULT = "OI_FAULT"
    MODE_CHANGE = "MODE_CHANGE"
    STOPPED = "STOPPED"
    BOOT = "BOOT"
    DRIVE_EXPIRED = "DRIVE_EXPIRED"
    # host: motion and docking
    UNDOCK_RETRY = "UNDOCK_RETRY"
    DRIVE_DROPPED = "DRIVE_DROPPED"
    APPROACH_OUT_OF_TOLERANCE = "APPROACH_OUT_OF_TOLERANCE"
    MOVE_ALONE = "MOVE_ALONE"
    WAIT_CYCLE_BROKEN = "WAIT_CYCLE_BROKEN"
    COLLISION = "COLLISION"
    PROTECTIVE_STOP = "PROTECTIVE_STOP"  # a motion would have closed on another AGV: held
    UNEXPECTED_CONTACT = "UNEXPECTED_CONTACT"  # a bumper outside a dock lane: every AGV stopped
    PLANT_PAUSE = "PLANT_PAUSE"
    # host: stations, links, the loop
    STATION_FAILED = "STATION_FAILED"
    LINK_LOST = "LINK_LOST"
    LINK_DEATH_STOP = "LINK_DEATH_STOP"
    FAULT_KILL_LINK = "FAULT_KILL_LINK"
    OPERATOR_PAUSE = "OPERATOR_PAUSE"    # the dashboard's hold
    OPERATOR_RESUME = "OPERATOR_RESUME"
    LOOP_OVERRUN = "LOOP_OVERRUN"        # a tick took too long; every AGV was sent STOP
    VEHICLE_OFFLINE = "VEHICLE_OFFLINE"  # a VDA 5050 vehicle offline or stale: given nothing new
    VEHICLE_ONLINE = "VEHICLE_ONLINE"    # … and back (it takes the rest of its leg)
    VEHICLE_LEG_RETRY = "VEHICLE_LEG_RETRY"  # a VDA 5050 vehicle gave its leg up: sent again
    # host: battery exchange and resume
    EXCHANGE_START = "EXCHANGE_START"
    EXCHANGE_MOVE = "EXCHANGE_MOVE"
    EXCHANGE_DONE = "EXCHANGE_DONE"
    EXCHANGE_IMPOSSIBLE = "EXCHANGE_IMPOSSIBLE"
    RECOVERY_START = "RECOVERY_START"
    RECOVERY_CLEAR = "RECOVERY_CLEAR"
    # host: what each AGV does from here on (activity.py; the run's time budget)
    ACTIVITY = "ACTIVITY"


# A firmware newer than this host may send codes it does not know (agv/client.py names them so).
_UNKNOWN_FIRMWARE_EVENT = re.compile(r"EVENT_\d+")


def is_event_code(code: str) -> bool:
    return code in EventCode._value2member_map_ or bool(_UNKNOWN_FIRMWARE_EVENT.fullmatch(code))


# --------------------------------------------------------------------------- records
@dataclass(kw_only=True)
class Record:
    """Base of every record: its type (class constant), plant time, unknown extra keys, and
    the line it was read from (0 when not read from a file)."""

    TYPE: ClassVar[str] = ""
    t: float
    extra: dict = field(default_factory=dict, repr=False)
    line: int = field(default=0, compare=False, repr=False)
    keys: frozenset = field(default=frozenset(), compare=False, repr=False)  # declared keys given

    def as_dict(self) -> dict:
        out: dict[str, Any] = {"type": self.TYPE, "t": self.t}
        for name in _declared(type(self)):
            if not self.keys or name in self.keys:
                out[name] = getattr(self, name)
        out.update(self.extra)
        return out

    def get(self, key: str, default: Any = None) -> Any:
        """A declared field or an extra key (records also read like the JSON they came from)."""
        if key in _declared(type(self)):
            return getattr(self, key)
        return self.extra.get(key, default)


@dataclass(kw_only=True)
class RunRecord(Record):
    TYPE: ClassVar[str] = "run"
    recipe: str
    recipe_sha256: str
    plant_sha256: str
    plant: str | None = None
    strategy: str = "event"
    seed: int = 0
    firmware: str = "sil"
    agvs: int | list | None = None   # --agvs: how many, or which, AGVs the plan may use
    faults_spec: str | None = None
    faults: dict = field(default_factory=dict)
    pieces: list = field(default_factory=list)
    layers: list = field(default_factory=list)


@dataclass(kw_only=True)
class ResumeRecord(Record):
    TYPE: ClassVar[str] = "resume"
    from_t: float
    torn_tail: bool = False
    layers_done: int = 0


@dataclass(kw_only=True)
class HardwareRecord(Record):
    TYPE: ClassVar[str] = "hardware"
    wall_epoch: float
    agvs: dict = field(default_factory=dict)
    camera: str | None = None
    stations: Any = None
    time_scale: float = 1.0


@dataclass(kw_only=True)
class PlanRecord(Record):
    TYPE: ClassVar[str] = "plan"
    makespan: float
    tasks: list
    agvs: list = field(default_factory=list)
    route_failures: list = field(default_factory=list)


@dataclass(kw_only=True)
class CmdRecord(Record):
    TYPE: ClassVar[str] = "cmd"
    agv: str
    cmd: str


@dataclass(kw_only=True)
class EventRecord(Record):
    TYPE: ClassVar[str] = "event"
    code: str
    agv: str | None = None
    station: str | None = None


@dataclass(kw_only=True)
class TaskStartRecord(Record):
    TYPE: ClassVar[str] = "task_start"
    task: str
    kind: str | None = None
    piece: str | None = None
    layer: int | None = None
    op: str | None = None
    station: str | None = None
    agv: str | None = None
    role: str | None = None


@dataclass(kw_only=True)
class TaskEndRecord(TaskStartRecord):
    TYPE: ClassVar[str] = "task_end"
    ok: bool
    error: str | None = None
    skipped: bool = False


@dataclass(kw_only=True)
class VesselRecord(Record):
    TYPE: ClassVar[str] = "vessel"
    piece: str
    at: str
    slot: int | None = None


@dataclass(kw_only=True)
class LayerDoneRecord(Record):
    TYPE: ClassVar[str] = "layer_done"
    piece: str
    layer: int
    recovered: bool = False


@dataclass(kw_only=True)
class PoseRecord(Record):
    TYPE: ClassVar[str] = "pose"
    agv: str
    x: float
    y: float
    th: float
    gx: float | None = None
    gy: float | None = None
    gth: float | None = None
    docked: str | None = None
    battery: float | None = None


@dataclass(kw_only=True)
class AgvRecord(Record):
    TYPE: ClassVar[str] = "agv"
    agv: str
    role: str | None = None
    state: str | None = None


@dataclass(kw_only=True)
class HandoverRecord(Record):
    TYPE: ClassVar[str] = "handover"
    agv: str
    station: str


@dataclass(kw_only=True)
class EndRecord(Record):
    TYPE: ClassVar[str] = "end"
    status: str
    message: str = ""


END_STATUSES = ("completed", "stopped", "failed", "interrupted")
RECORD_TYPES: dict[str, type[Record]] = {c.TYPE: c for c in (
    RunRecord, ResumeRecord, HardwareRecord, PlanRecord, CmdRecord, EventRecord, TaskStartRecord,
    TaskEndRecord, VesselRecord, LayerDoneRecord, PoseRecord, AgvRecord, HandoverRecord, EndRecord)}


def _declared(cls: type[Record]) -> dict[str, Any]:
    """{field: type hint} of a record class, without the bookkeeping fields."""
    hints = _HINTS.get(cls)
    if hints is None:
        all_hints = typing.get_type_hints(cls)
        hints = {f.name: all_hints[f.name] for f in dataclasses.fields(cls)
                 if f.name not in ("t", "extra", "line", "keys")}
        _HINTS[cls] = hints
    return hints


_HINTS: dict[type, dict[str, Any]] = {}


def _type_ok(value: Any, hint: Any) -> bool:
    if hint is Any:
        return True
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        return any(_type_ok(value, h) for h in typing.get_args(hint))
    if hint is type(None):
        return value is None
    if hint is bool:
        return isinstance(value, bool)
    if isinstance(value, bool):
        return False
    if hint is int:
        return isinstance(value, numbers.Integral)
    if hint is float:
        return isinstance(value, numbers.Real)
    origin = typing.get_origin(hint) or hint
    if origin is list:
        return isinstance(value, (list, tuple))
    return isinstance(value, origin)


def _type_name(hint: Any) -> str:
    return getattr(hint, "__name__", None) or str(hint).replace("NoneType", "null")


def make_record(type_: str, t: Any, fields: dict, where: str = "journal") -> Record:
    """The record of `type_` with `fields`, checked; JournalError naming `where` otherwise."""
    cls = RECORD_TYPES.get(type_)
    if cls is None:
        raise JournalError(f"{where}: unknown record type {type_!r} (known: {', '.join(RECORD_TYPES)})")
    if not _type_ok(t, float) or not (t >= 0.0):
        raise JournalError(f"{where}: {type_} record has no valid plant time 't' (got {t!r})")
    declared = _declared(cls)
    kw, extra = {}, {}
    for key, value in fields.items():
        if key in declared:
            if not _type_ok(value, declared[key]):
                raise JournalError(f"{where}: {type_} record: {key!r} must be {_type_name(declared[key])}, "
                                   f"not {value!r}")
            kw[key] = value
        elif key not in ("type", "t"):
            extra[key] = value
    required = [f.name for f in dataclasses.fields(cls)
                if f.name in declared and f.default is dataclasses.MISSING
                and f.default_factory is dataclasses.MISSING]
    missing = [k for k in required if k not in kw]
    if missing:
        raise JournalError(f"{where}: {type_} record has no {', '.join(repr(k) for k in missing)}")
    if cls is EventRecord and not is_event_code(kw["code"]):
        raise JournalError(f"{where}: event code {kw['code']!r} is not an EventCode")
    if cls is EndRecord and kw["status"] not in END_STATUSES:
        raise JournalError(f"{where}: end status {kw['status']!r} is not one of {', '.join(END_STATUSES)}")
    return cls(t=float(t), extra=extra, keys=frozenset(kw), **kw)


# --------------------------------------------------------------------------- writing
def file_sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


class Journal:
    """Append-only JSONL writer; each record is checked, written and flushed as one line."""

    SYNCED = ("task_end", "layer_done", "end")  # durable before the run goes on

    def __init__(self, fh: IO[str], path: Path | None = None) -> None:
        self._fh = fh
        self.path = path
        self.lines = 0
        self.t_offset = 0.0  # added to every record's t (a resumed run continues the time line)

    @classmethod
    def create(cls, path: str | Path, *, force: bool = False, flag: str = "--journal") -> "Journal":
        """A new journal at `path`; refuses to replace an unfinished run's journal unless
        `force` (`flag` is the option that named the path, for the message)."""
        p = Path(path)
        if not force:
            refuse_overwrite(p, flag)
        p.parent.mkdir(parents=True, exist_ok=True)
        return cls(open(p, "w", encoding="utf-8"), p)

    @classmethod
    def append_to(cls, path: str | Path) -> "Journal":
        """Open an existing journal for appending, first cutting off a torn last line."""
        p = Path(path)
        try:
            data = p.read_bytes()
        except OSError as exc:
            raise JournalError(f"{p}: cannot read journal: {exc.strerror}") from None
        if data and not data.endswith(b"\n"):
            cut = data.rfind(b"\n") + 1
            try:
                json.loads(data[cut:])
                complete_tail = True  # the record made it, only its newline did not
            except ValueError:
                complete_tail = False
            with open(p, "r+b") as fh:
                if complete_tail:
                    fh.seek(0, os.SEEK_END)
                    fh.write(b"\n")
                else:
                    fh.truncate(cut)
        return cls(open(p, "a", encoding="utf-8"), p)

    @classmethod
    def memory(cls) -> "Journal":
        return cls(io.StringIO())

    def write(self, type_: str, t: float, **fields: Any) -> None:
        t = round(float(t) + self.t_offset, 4)
        make_record(type_, t, fields, f"journal record {type_!r}")  # a wrong record is a bug: fail loudly
        rec = {"type": type_, "t": t, **fields}
        self._fh.write(json.dumps(rec, separators=(",", ":"), default=_plain) + "\n")
        self._fh.flush()
        self.lines += 1
        if type_ in self.SYNCED:
            self.sync()

    def sync(self) -> None:
        """Force what was written to disk."""
        self._fh.flush()
        try:
            os.fsync(self._fh.fileno())
        except (OSError, AttributeError, ValueError, io.UnsupportedOperation):
            pass  # memory journals

    def close(self) -> None:
        try:
            self._fh.close()
        except OSError:
            pass

    def discard(self) -> None:
        """Close and delete the file: a run that never started leaves nothing to resume."""
        self.close()
        if self.path is not None:
            self.path.unlink(missing_ok=True)

    def getvalue(self) -> str:
        return self._fh.getvalue()  # memory journals only


def _plain(o: Any) -> Any:
    if hasattr(o, "tolist"):
        return o.tolist()
    if hasattr(o, "__dict__"):
        return o.__dict__
    return str(o)


def refuse_overwrite(path: Path, flag: str) -> None:
    """JournalError when `path` holds anything but a completed run's journal."""
    if not path.exists() or path.stat().st_size == 0:
        return
    try:
        state = load_resume_state(path)
    except JournalError as exc:
        raise JournalError(f"{flag} {path}: the file exists and is not a finished run's journal "
                           f"({exc}); pass --force to overwrite it") from None
    if not state.completed:
        status = state.ended.status if state.ended else "no end record (killed or power cut)"
        raise JournalError(f"{flag} {path}: holds an unfinished run ({status}); continue it with "
                           f"`pipeless run --resume {path}`, or pass --force to overwrite it")


# --------------------------------------------------------------------------- reading
@dataclass
class JournalRead:
    records: list[Record]
    torn_tail: bool = False  # the last line was incomplete and skipped
    where: str = "journal"


def read_journal(path: str | Path) -> JournalRead:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise JournalError(f"{p}: cannot read journal: {exc.strerror}") from None
    return parse_journal(text, str(p))


def parse_journal(text: str, where: str = "journal") -> JournalRead:
    lines = text.split("\n")
    complete = text.endswith("\n")
    if complete:
        lines = lines[:-1]
    records, torn = [], False
    for i, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            raw = json.loads(line)
        except ValueError as exc:
            if i == len(lines) and not complete:
                torn = True  # power cut mid-line: the only damage accepted
                break
            raise JournalError(f"{where}:{i}: not a JSON record ({exc}); only a torn last line "
                               f"is tolerated") from None
        if not isinstance(raw, dict) or "type" not in raw:
            raise JournalError(f"{where}:{i}: not a journal record (a JSON object with 'type')")
        rec = make_record(str(raw["type"]), raw.get("t"), raw, f"{where}:{i}")
        rec.line = i
        records.append(rec)  # (a last line missing only its newline is complete: kept)
    if not records or not isinstance(records[0], RunRecord):
        raise JournalError(f"{where}:1: does not start with a 'run' record; not a pipeless run journal")
    return JournalRead(records, torn, where)



@dataclass
class LayerProgress:
    ops_done: list[str] = field(default_factory=list)  # task ids of this layer that ended ok
    steps_done: set = field(default_factory=set)      # (op, station) that ended ok
    agv: str | None = None                               # AGV carrying the vessel, if any


@dataclass
class ResumeState:
    """What a journal says about the plant when it stopped."""

    run: RunRecord                               # the first record (recipe, plant, hashes, ...)
    t: float = 0.0                               # plant time reached
    finished_layers: set[tuple[str, int]] = field(default_factory=set)
    layer_done_t: dict[tuple[str, int], float] = field(default_factory=dict)
    in_progress: dict[tuple[str, int], LayerProgress] = field(default_factory=dict)
    tasks_done: set[str] = field(default_factory=set)
    vessels: dict[str, dict] = field(default_factory=dict)   # piece -> {"at": ..., "slot": ...}
    poses: dict[str, tuple[float, float, float]] = field(default_factory=dict)  # last estimate
    truth: dict[str, tuple[float, float, float]] = field(default_factory=dict)  # last ground truth
    docked_at: dict[str, str | None] = field(default_factory=dict)
    roles: dict[str, str] = field(default_factory=dict)      # role -> physical AGV
    battery: dict[str, float] = field(default_factory=dict)
    ended: EndRecord | None = None
    resumes: int = 0
    torn_tail: bool = False
    where: str = "journal"

    @property
    def completed(self) -> bool:
        return bool(self.ended and self.ended.status == "completed")

    def vessel_on(self, agv: str) -> str | None:
        for piece, v in self.vessels.items():
            if v.get("at") == f"agv:{agv}":
                return piece
        return None


def resume_state(read: JournalRead) -> ResumeState:
    """Fold the records into the state a resumed run starts from; JournalError (FILE:LINE)
    for a record that contradicts the ones before it."""
    run = read.records[0]
    assert isinstance(run, RunRecord)
    st = ResumeState(run=run, torn_tail=read.torn_tail, where=read.where)
    layers = {(str(p), int(i)) for p, i in run.layers} if run.layers else None
    mixed: set[tuple[str, int]] = set()

    def bad(rec: Record, why: str) -> JournalError:
        return JournalError(f"{read.where}:{rec.line}: {rec.TYPE} record contradicts the journal: {why}")

    for rec in read.records:
        st.t = max(st.t, rec.t)
        if isinstance(rec, ResumeRecord):
            st.resumes += 1
            st.ended = None
        elif isinstance(rec, TaskStartRecord) and (rec.piece is None or rec.layer is None):
            continue  # moves: not a layer step
        elif isinstance(rec, TaskEndRecord):
            if not rec.ok:
                continue
            key = (rec.piece, rec.layer)
            st.tasks_done.add(rec.task)
            prog = st.in_progress.setdefault(key, LayerProgress())
            if rec.task not in prog.ops_done:
                prog.ops_done.append(rec.task)
            prog.steps_done.add((str(rec.op), str(rec.station)))
            if rec.op == "mix":
                mixed.add(key)
        elif isinstance(rec, TaskStartRecord):
            prog = st.in_progress.setdefault((rec.piece, rec.layer), LayerProgress())
            prog.agv = rec.agv or prog.agv
        elif isinstance(rec, LayerDoneRecord):
            # Records hold the layer's index (0 = the first); messages count as people do.
            key = (rec.piece, rec.layer)
            at = st.vessels.get(rec.piece, {}).get("at", "storage")
            if layers is not None and key not in layers:
                raise bad(rec, f"piece {rec.piece!r} has no layer {rec.layer + 1} in this run")
            if key in st.finished_layers:
                raise bad(rec, f"layer {rec.layer + 1} of {rec.piece} was already finished")
            if at != "storage":
                raise bad(rec, f"the vessel of {rec.piece} is on {at[4:] if at.startswith('agv:') else at}, "
                               f"not back in storage")
            if key not in mixed:
                raise bad(rec, f"layer {rec.layer + 1} of {rec.piece} was never mixed")
            if rec.layer > 0 and (rec.piece, rec.layer - 1) not in st.finished_layers:
                raise bad(rec, f"layer {rec.layer} of {rec.piece} is not finished yet")
            st.finished_layers.add(key)
            st.layer_done_t[key] = rec.t
            st.in_progress.pop(key, None)
        elif isinstance(rec, VesselRecord):
            if run.pieces and rec.piece not in run.pieces:
                raise bad(rec, f"there is no piece {rec.piece!r} in this run")
            st.vessels[rec.piece] = {"at": rec.at, "slot": rec.slot}
        elif isinstance(rec, PoseRecord):
            st.poses[rec.agv] = (rec.x, rec.y, rec.th)
            if rec.gx is not None and rec.gy is not None and rec.gth is not None:
                st.truth[rec.agv] = (rec.gx, rec.gy, rec.gth)
            if "docked" in rec.keys:  # null: not docked
                st.docked_at[rec.agv] = rec.docked
            if rec.battery is not None:
                st.battery[rec.agv] = rec.battery
        elif isinstance(rec, EventRecord) and rec.agv:
            if rec.code == EventCode.DOCKED:
                st.docked_at[rec.agv] = rec.station
            elif rec.code == EventCode.UNDOCKED:
                st.docked_at[rec.agv] = None
        elif isinstance(rec, AgvRecord) and rec.role:
            st.roles[rec.role] = rec.agv
        elif isinstance(rec, EndRecord):
            if rec.status == "completed" and layers is not None and not layers <= st.finished_layers:
                left = sorted(layers - st.finished_layers)
                raise bad(rec, f"says completed, but {len(left)} layer(s) are not finished "
                               f"(first: {left[0][0]} layer {left[0][1] + 1})")
            st.ended = rec
    return st


def load_resume_state(path: str | Path) -> ResumeState:
    return resume_state(read_journal(path))


def check_binding(state: ResumeState, recipe: Path, plant: Path, journal: str | Path) -> None:
    """The recipe and plant files a resume uses must be the ones the run started with (same
    contents); JournalError naming both files otherwise."""
    run = state.run
    for what, recorded, digest, now in (("recipe", run.recipe, run.recipe_sha256, recipe),
                                        ("plant", run.plant, run.plant_sha256, plant)):
        try:
            have = file_sha256(now)
        except OSError as exc:
            raise JournalError(f"{journal}:{run.line}: cannot read the {what} file {now}: {exc.strerror}") from None
        if have != digest:
            same = recorded is not None and Path(recorded).resolve() == Path(now).resolve()
            change = (f"{now} has changed since the run started" if same else
                      f"it was started with {recorded or 'the default ' + what}, not {now}")
            raise JournalError(f"{journal}:{run.line}: this journal belongs to another {what}: {change} "
                               f"(sha256 {digest[:12]}… in the journal, {have[:12]}… now); resume "
                               f"with the {what} the run was started with")
