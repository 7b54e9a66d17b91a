"""The byte-log analysis behind `pipeless bench firmware`, on hand-made logs."""

from __future__ import annotations

from click.testing import CliRunner

from pipeless.cli import main as cli_main
from pipeless.protocol import encode_frame
from pipeless.sim.avr import (
    DIR_IN,
    DIR_OUT,
    UART_OI,
    UART_RADIO,
    ByteEvent,
    command_latencies_ms,
    host_frames_in,
    oi_commands,
    poll_periods_ms,
)

MS = 16_000  # cycles per millisecond


def out_oi(cycle: int, data: bytes, spacing: int = 2800) -> list[ByteEvent]:
    return [ByteEvent(cycle + i * spacing, UART_OI, DIR_OUT, b) for i, b in enumerate(data)]


def test_oi_stream_is_split_into_commands():
    ev = out_oi(0, bytes([128, 131, 149, 3, 7, 19, 20, 145, 0, 100, 0, 100, 142, 7]))
    cmds = [c for _, c in oi_commands(ev)]
    assert cmds == [bytes([128]), bytes([131]), bytes([149, 3, 7, 19, 20]),
                    bytes([145, 0, 100, 0, 100]), bytes([142, 7])]


def test_drive_data_bytes_are_not_taken_for_opcodes():
    # 145 with velocity bytes 0x95 (=149) and 0x8E (=142) inside: one command, no poll
    ev = out_oi(0, bytes([145, 0x95, 0x8E, 0x95, 0x8E]))
    assert [c for _, c in oi_commands(ev)] == [bytes([145, 0x95, 0x8E, 0x95, 0x8E])]
    assert poll_periods_ms(ev) == []


def test_poll_periods():
    ev = out_oi(0, bytes([142, 7])) + out_oi(200 * MS, bytes([142, 7])) + out_oi(401 * MS, bytes([142, 7]))
    assert poll_periods_ms(ev) == [200.0, 201.0]


def test_latency_from_frame_end_to_next_drive():
    frame = encode_frame("DRIVE", 5, left_mm_s=100, right_mm_s=100)
    ev = [ByteEvent(1000 + i * 2800, UART_RADIO, DIR_IN, b) for i, b in enumerate(frame)]
    end = ev[-1].cycle
    ev += out_oi(end + 2 * MS, bytes([149, 1, 7]))  # a poll is not a drive command
    ev += out_oi(end + 3 * MS, bytes([145, 0, 100, 0, 100]))
    ev.sort(key=lambda e: e.cycle)
    frames = host_frames_in(ev)
    assert [(c, m.name, m.seq) for c, m in frames] == [(end, "DRIVE", 5)]
    assert command_latencies_ms(ev, [c for c, _ in frames]) == [3.0]


def test_corrupt_host_frames_are_skipped():
    good = encode_frame("PING", 1)
    bad = bytearray(encode_frame("PING", 2))
    bad[1] ^= 0xFF
    ev = [ByteEvent(i, UART_RADIO, DIR_IN, b) for i, b in enumerate(bytes(bad) + good)]
    assert [m.seq for _, m in host_frames_in(ev)] == [1]


def test_bench_command_reports_a_bad_plant_file_cleanly(tmp_path):
    bad = tmp_path / "plant.yaml"
    bad.write_text("stations: [1, 2\n")
    r = CliRunner().invoke(cli_main, ["bench", "firmware", "--plant", str(bad), "--json"])
    assert r.exit_code != 0
    assert "error:" in r.output and "Traceback" not in r.output


def test_bench_command_json_keys():
    import json

    r = CliRunner().invoke(cli_main, ["bench", "firmware", "--seconds", "1", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert list(d) == ["poll_ms_mean", "poll_jitter_ms", "cmd_latency_ms_p99", "loop_ms_max",
                       "stack_free_bytes", "uart_drops"]
    # one emulated second is enough to see the 200 ms poll and the image's health
    assert abs(d["poll_ms_mean"] - 200) < 2 and d["uart_drops"] == 0
    assert 0 < d["cmd_latency_ms_p99"] < 50 and d["stack_free_bytes"] > 1024


def test_bench_command_keyed_counts_the_signature_cycles():
    """A keyed robot under simavr: every frame in and out passes pl_sign_mac; two SHA-256
    blocks (three for the longest frames) at 16 MHz are tens of thousands of cycles."""
    import json

    r = CliRunner().invoke(cli_main, ["bench", "firmware", "--seconds", "1", "--keyed", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert list(d)[-3:] == ["sign_cycles_mean", "sign_cycles_max", "sign_calls"]
    assert d["sign_calls"] > 10          # 5 Hz telemetry, the DRIVEs and their ACKs
    assert 20_000 < d["sign_cycles_mean"] <= d["sign_cycles_max"] < 1_000_000
    assert d["uart_drops"] == 0 and d["stack_free_bytes"] > 1024
