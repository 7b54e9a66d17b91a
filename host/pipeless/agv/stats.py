"""Link statistics of one AGV client: frames, bytes, errors, retries, round-trip times."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field


@dataclass
class LinkStats:
    started_at: float | None = None   # host time of the first step
    frames_in: int = 0
    frames_out: int = 0
    bytes_in: int = 0
    bytes_out: int = 0
    crc_errors: int = 0
    decode_errors: int = 0            # any other ProtocolError (COBS, length, unknown id...)
    version_errors: int = 0           # well-formed frames of another major version
    telemetry: int = 0
    events: int = 0
    commands: int = 0                 # commands sent (first attempts)
    retries: int = 0                  # re-sends of a command with its same seq
    ack_timeouts: int = 0             # times an ACK did not come within the ack timeout
    nacks: int = 0
    failures: int = 0                 # commands given up after the retry budget
    ping_timeouts: int = 0            # keep-alives never answered (not errors by themselves)
    events_inferred: int = 0          # motions whose end event was lost; ended from telemetry
    foreign_session: int = 0          # frames of another session, dropped
    late_acks: int = 0                # ACKs for something already answered or given up
    bad_signature: int = 0            # keyed link: robot frames unsigned, forged or replayed
    ack_wait_max: float | None = None   # longest first-send -> ACK of any command, retries
                                        # included (RTT samples skip retried ones: Karn)
    rtt_samples: int = 0
    rtt_min: float | None = None
    rtt_max: float | None = None
    _rtt_sum: float = field(default=0.0, repr=False)

    def add_rtt(self, rtt: float) -> None:
        self.rtt_samples += 1
        self._rtt_sum += rtt
        self.rtt_min = rtt if self.rtt_min is None else min(self.rtt_min, rtt)
        self.rtt_max = rtt if self.rtt_max is None else max(self.rtt_max, rtt)

    @property
    def rtt_mean(self) -> float | None:
        return self._rtt_sum / self.rtt_samples if self.rtt_samples else None

    def rates(self, now: float) -> tuple[float, float]:
        """(bytes/s in, bytes/s out) since the first step."""
        span = (now - self.started_at) if self.started_at is not None else 0.0
        if span <= 0:
            return 0.0, 0.0
        return self.bytes_in / span, self.bytes_out / span

    def as_dict(self, now: float | None = None) -> dict:
        d = {k: v for k, v in asdict(self).items() if not k.startswith("_")}
        d["rtt_mean"] = self.rtt_mean
        if now is not None:
            d["bytes_in_per_s"], d["bytes_out_per_s"] = (round(r, 1) for r in self.rates(now))
        return d
