"""A command handle: what the caller holds while the client gets it acknowledged (and, for
motions, finished). Plain data; the client moves it through its states."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .errors import CommandError

# Motions end with an EVENT whose ref_seq is the command's seq (protocol messages.yaml).
MOTION_END = {
    "MOVE": ("MOVE_DONE", "MOVE"),        # command: (success event, fw_state while running)
    "TURN": ("TURN_DONE", "TURN"),
    "DOCK": ("DOCKED", "DOCKING"),
    "UNDOCK": ("UNDOCKED", "UNDOCKING"),
}

QUEUED, SENT, ACKED, DONE, NACKED, FAILED = "queued", "sent", "acked", "done", "nacked", "failed"


@dataclass
class Command:
    name: str                    # protocol message name, e.g. "MOVE"
    fields: dict[str, Any]
    seq: int = 0
    msg_id: int = 0
    status: str = QUEUED
    attempts: int = 0            # frames sent for it, all with the same seq
    created_at: float = 0.0
    first_sent_at: float | None = None
    last_sent_at: float | None = None
    acked_at: float | None = None
    finished_at: float | None = None
    rtt: float | None = None     # only when answered on the first attempt (Karn's rule)
    error: str | None = None     # NACK error name or failure text
    event: str | None = None     # name of the EVENT that ended a motion
    detail: int | None = None    # that EVENT's detail (mm, mrad, reason...)
    inferred: bool = False       # end taken from telemetry because the EVENT was lost
    value: int | None = None     # PARAM value for GET_PARAM / SET_PARAM
    uri: str = ""
    _idle_since: float | None = field(default=None, repr=False)

    @property
    def is_motion(self) -> bool:
        return self.name in MOTION_END

    @property
    def wants_param(self) -> bool:
        return self.name == "GET_PARAM"

    @property
    def finished(self) -> bool:
        """Nothing more will happen to it: done, refused or given up."""
        return self.status in (DONE, NACKED, FAILED)

    @property
    def ok(self) -> bool:
        """Finished and successful (for motions: ended with their success event)."""
        if self.status != DONE:
            return False
        if self.is_motion:
            return self.event == MOTION_END[self.name][0] or (self.inferred and self.event is None)
        return True

    def describe(self) -> str:
        args = ", ".join(f"{k}={v}" for k, v in self.fields.items())
        return f"{self.name}({args}) seq {self.seq} to {self.uri}"

    def result(self) -> "Command":
        """Return self if it succeeded, else raise CommandError saying why."""
        if not self.finished:
            raise CommandError(f"{self.describe()}: not finished yet ({self.status})", self)
        if self.ok:
            return self
        if self.status == NACKED:
            raise CommandError(f"{self.describe()}: refused by the AGV: {self.error}", self)
        if self.status == FAILED:
            raise CommandError(f"{self.describe()}: {self.error}", self)
        why = self.error or ("" if self.detail is None else f"detail {self.detail}")
        raise CommandError(f"{self.describe()}: ended with {self.event}"
                           f"{f' ({why})' if why else ''}", self)

    def as_dict(self) -> dict[str, Any]:
        return {"command": self.name, "fields": dict(self.fields), "seq": self.seq,
                "status": self.status, "ok": self.ok, "attempts": self.attempts,
                "rtt_s": self.rtt, "error": self.error, "event": self.event,
                "detail": self.detail, "inferred": self.inferred, "value": self.value,
                "duration_s": (None if self.finished_at is None or self.first_sent_at is None
                               else round(self.finished_at - self.first_sent_at, 4))}
