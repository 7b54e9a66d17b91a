"""The AGV client: HELLO handshake, telemetry, commands with ACK/NACK and exactly-once
retries, keep-alives and link statistics, over any pipeless.link transport.

    client = AgvClient(open_transport("serial:///dev/ttyUSB0"))
    cmd = client.move(500, 100)
    while not cmd.finished: client.step(clock.now())     # pipeless.session does this loop
"""

from .client import AgvClient, Event
from .command import MOTION_END, Command
from .errors import AgvError, CommandError, HandshakeError, VersionError
from .stats import LinkStats
from .telemetry import MOVING_STATES, Telemetry

__all__ = ["AgvClient", "AgvError", "Command", "CommandError", "Event", "HandshakeError",
           "LinkStats", "MOTION_END", "MOVING_STATES", "Telemetry", "VersionError"]
