"""serial:// transport: a local port or a pyserial URL (socket://, rfc2217://), non-blocking."""

from __future__ import annotations

import serial

from .base import LinkError, Transport
from .uri import LinkUri

_READ_CHUNK = 4096


class SerialTransport(Transport):
    """Bytes over pyserial. Reads return at once (timeout=0); writes go straight out."""

    def __init__(self, link: LinkUri) -> None:
        self.uri = link.uri
        self._link = link
        try:
            # exclusive: a second program on the same port corrupts both streams silently.
            kwargs = {"baudrate": link.baud, "timeout": 0}
            if not link.target.lower().startswith("rfc2217://"):
                kwargs["write_timeout"] = 2.0   # pyserial's rfc2217 client cannot do this
            if not link.is_pyserial_url:
                kwargs["exclusive"] = True
            self._port = serial.serial_for_url(link.target, **kwargs)
        except (serial.SerialException, ValueError, OSError) as exc:
            raise LinkError(f"{link.uri}: cannot open {link.target}: {_cause(exc)}") from None
        try:
            # Stale bytes from before we opened (a robot that kept talking) are not ours.
            self._port.reset_input_buffer()
        except (serial.SerialException, OSError, NotImplementedError):
            pass

    def write(self, data: bytes) -> None:
        port = self._require_open()
        try:
            port.write(data)
        except serial.SerialTimeoutException:
            raise LinkError(f"{self.uri}: write timed out (line blocked?)") from None
        except (serial.SerialException, OSError) as exc:
            raise LinkError(f"{self.uri}: write failed: {_cause(exc)}") from None

    def read(self) -> bytes:
        port = self._require_open()
        try:
            return bytes(port.read(_READ_CHUNK))
        except (serial.SerialException, OSError) as exc:
            raise LinkError(f"{self.uri}: read failed: {_cause(exc)}") from None

    def close(self) -> None:
        if self._port is not None:
            try:
                self._port.close()
            finally:
                self._port = None

    def _require_open(self):
        if self._port is None:
            raise LinkError(f"{self.uri}: transport is closed")
        return self._port


def _cause(exc: BaseException) -> str:
    # pyserial wraps OSError text as "[Errno 2] could not open port ...: [Errno 2] No such ..."
    text = str(exc) or exc.__class__.__name__
    if isinstance(exc, OSError) and exc.strerror:
        text = exc.strerror
    return text
