"""The simavr harness (build/libpipeless_avrsim.so) on its own test image.

firmware/avrsim/testfw/testfw.c: UART0 echo with commands S/W/X, UART1 answers b+1,
and a 0x8E 0x07 "poll" on UART1 every 200 ms off a 1 kHz timer interrupt.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from pipeless.sim.avr import (
    AVR_HZ,
    DIR_IN,
    DIR_OUT,
    UART_RADIO,
    AvrFirmware,
    AvrSimError,
    load_library,
    poll_periods_ms,
)

# The harness test images are developer builds of `make avrsim` (build/avrsim-test/).
AVRSIM_TEST = Path(__file__).resolve().parents[3] / "build" / "avrsim-test"
TEST_IMAGE = AVRSIM_TEST / "testfw.elf"  # firmware/avrsim/testfw

BYTE_MS = 10 * (34 + 1) * 8 * 1000 / AVR_HZ  # one 8N1 byte at UBRR 34, U2X: 0.175 ms


@pytest.fixture
def fw():
    f = AvrFirmware(TEST_IMAGE, log_bytes=True)
    f.advance(50_000)  # past reset and UART setup
    yield f
    f.close()


def test_abi_version_and_clear_errors(tmp_path):
    lib = load_library()
    from pipeless.sim.firmware import ABI_VERSION
    assert lib.pl_fw_abi_version() == ABI_VERSION
    with pytest.raises(AvrSimError, match="not found"):
        AvrFirmware(tmp_path / "missing.elf")
    junk = tmp_path / "junk.elf"
    junk.write_bytes(b"not an elf at all")
    with pytest.raises(AvrSimError, match="not a loadable AVR ELF"):
        AvrFirmware(junk)
    # the C entry point itself: NULL with a reason, never a crash
    assert not lib.pl_fw_create(None)
    assert b"NULL" in lib.pl_fw_last_error()


def test_simulated_time_is_cycles_at_16mhz(fw):
    fw.advance(1_000_000)
    assert abs(fw.stats().cycle - 16_000_000) <= 8  # at most one instruction over


def test_echo_is_clocked_at_the_line_rate(fw):
    data = b"hello, mega"
    fw.radio_rx(data)
    fw.advance(60_000)
    assert fw.radio_tx() == data
    ins = [e for e in fw.log if e.uart == UART_RADIO and e.dir == DIR_IN]
    outs = [e for e in fw.log if e.uart == UART_RADIO and e.dir == DIR_OUT]
    assert [e.byte for e in ins] == list(data)
    gaps = [(b.cycle - a.cycle) * 1000 / AVR_HZ for a, b in zip(ins, ins[1:])]
    assert all(abs(g - BYTE_MS) < 1e-6 for g in gaps)  # back to back, 10 bits each
    assert ins[0].t_ms == pytest.approx(50 + BYTE_MS, abs=1e-3)  # stop bit of byte 1
    # echo starts within a few microseconds of the byte being complete
    assert 0 < outs[0].cycle - ins[0].cycle < 16 * 20


def test_oi_uart_and_periodic_poll(fw):
    fw.oi_rx(bytes([1, 2, 3]))
    fw.advance(1_050_000)
    out = fw.oi_tx()
    assert out.startswith(bytes([2, 3, 4]))
    assert out.count(bytes([0x8E, 0x07])) == 5
    periods = poll_periods_ms(fw.log)
    assert len(periods) == 4
    assert all(abs(p - 200.0) < 0.01 for p in periods)  # timer-interrupt driven, exact


def test_nothing_lost_through_xoff(fw):
    # 'X' keeps interrupts off for 20 ms: simavr's 64-byte receive FIFO fills, says
    # XOFF, and the harness holds the rest instead of dropping it.
    data = b"X" + bytes(range(1, 101))
    fw.radio_rx(data)
    fw.advance(300_000)
    assert fw.radio_tx() == data
    st = fw.stats()
    assert st.xoff_events[UART_RADIO] >= 1
    assert st.bytes_in[UART_RADIO] == len(data) and st.bytes_held[UART_RADIO] == 0
    # ...but a real ATmega (2-byte buffer) would have lost bytes: that is reported
    assert st.hw_overruns[UART_RADIO] > 0
    assert fw.read_symbol("rx0")[-2:] == b"\x00\x00"  # the image's own ring dropped none


def test_no_overrun_reported_for_a_firmware_that_keeps_up(fw):
    plain = bytes(b for b in range(256) if b not in b"SWX") * 2  # no command bytes
    fw.radio_rx(plain)
    fw.oi_rx(bytes(range(200)))
    fw.advance(200_000)
    st = fw.stats()
    assert st.hw_overruns == (0, 0)
    assert st.bytes_in == (len(plain), 200)
    # (the echo itself cannot keep up with a 500-byte burst: its transmitter runs at
    # the same rate as the receiver, so the image's own ring overflows; not our concern)


def test_stack_paint_and_high_water_mark(fw):
    before = fw.stats()
    assert before.stack_free_bytes > 7500  # tiny image: nearly all of the 8 KB
    fw.radio_rx(b"S")  # one 2 KB stack frame
    fw.advance(80_000)
    after = fw.stats()
    used = before.stack_free_bytes - after.stack_free_bytes
    assert 2048 <= used < 2048 + 64
    assert abs(after.stack_free_sp - after.stack_free_bytes) <= 4  # SP watch agrees


def test_worst_case_loop_time(fw):
    fw.reset_loop_max()
    fw.advance(100_000)
    assert fw.stats().loop_ms_max < 0.5
    fw.radio_rx(b"W")  # 50 ms busy wait inside loop()
    fw.advance(200_000)
    st = fw.stats()
    assert st.loop_symbol_found
    assert 50.0 <= st.loop_ms_max < 50.5


def test_bytes_before_the_receiver_is_enabled_are_held():
    with AvrFirmware(TEST_IMAGE) as f:
        f.radio_rx(b"early")  # handed in at t=0, before main() sets RXEN0
        f.advance(20_000)
        assert f.radio_tx() == b"early"


def test_two_instances_are_independent():
    with AvrFirmware(TEST_IMAGE) as a, AvrFirmware(TEST_IMAGE) as b:
        a.radio_rx(b"aa")
        b.radio_rx(b"bbb")
        a.advance(20_000)
        b.advance(20_000)
        assert a.radio_tx() == b"aa" and b.radio_tx() == b"bbb"


def test_advance_never_goes_back(fw):
    c = fw.stats().cycle
    fw.advance(10_000)  # earlier than now: no-op
    assert fw.stats().cycle == c
