"""Errors of the AGV client. Each message names the robot (its URI) and what to do."""

from __future__ import annotations


class AgvError(Exception):
    """Base class: something went wrong talking to one AGV."""


class HandshakeError(AgvError):
    """The AGV did not answer HELLO with INFO in time."""


class KeyMismatchError(AgvError):
    """One side of the link has a signing key, the other none: fix the plant file or the robot."""


class VersionError(AgvError):
    """The AGV's firmware speaks another major protocol version than this host.

    peer/host are (major, minor) tuples."""

    def __init__(self, message: str, peer: tuple[int, int], host: tuple[int, int]) -> None:
        super().__init__(message)
        self.peer = peer
        self.host = host


class CommandError(AgvError):
    """A command was refused (NACK), never acknowledged, or its motion ended in failure."""

    def __init__(self, message: str, command=None) -> None:
        super().__init__(message)
        self.command = command
