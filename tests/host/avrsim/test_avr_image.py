"""The real Mega image (build/firmware/pipeless.elf) under the harness, without a plant:
what the harness configures (EEPROM robot id / OI model) and what the UARTs really do."""

from __future__ import annotations

import pytest

from pipeless.protocol import StreamDecoder, encode_frame
from pipeless.sim.avr import AVR_HZ, DIR_OUT, UART_OI, UART_RADIO, AvrFirmware
from pipeless.sim.firmware import default_elf_path


@pytest.fixture(scope="module")
def elf():
    path = default_elf_path()
    if path is None:
        pytest.fail("the Mega image is missing: run `make firmware` (build/firmware/pipeless.elf)")
    return path


@pytest.mark.parametrize("model,oi_baud", [(1, 57600), (2, 115200)])
def test_robot_id_and_model_reach_the_image(elf, model, oi_baud):
    with AvrFirmware(elf, robot_id=7, oi_model=model, oi_baud=oi_baud, log_bytes=True) as fw:
        fw.radio_rx(encode_frame("HELLO", 1, host_major=1, host_minor=0))
        fw.advance(300_000)
        info = [m for m in StreamDecoder().feed(fw.radio_tx()) if getattr(m, "name", "") == "INFO"]
        assert info and info[0]["robot_id"] == 7 and info[0]["oi_model"] == model
        # the OI UART runs at the model's rate: back-to-back bytes are one 8N1 frame apart
        outs = [e.cycle for e in fw.log if e.uart == UART_OI and e.dir == DIR_OUT]
        frame_s = min(b - a for a, b in zip(outs, outs[1:])) / AVR_HZ
        baud = 10 / frame_s
        # the ATmega's divider at 16 MHz is 2.1 % fast at both rates (58824 / 117647 baud);
        # an 8N1 receiver tolerates a few percent, so this is the figure to watch
        assert 1.0 <= baud / oi_baud < 1.025
        radio = [e.cycle for e in fw.log if e.uart == UART_RADIO and e.dir == DIR_OUT]
        assert 1.0 <= 10 * AVR_HZ / min(b - a for a, b in zip(radio, radio[1:])) / 57600 < 1.025
