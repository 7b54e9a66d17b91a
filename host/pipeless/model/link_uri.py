"""Transport URIs: parsing and validation, before anything is opened.

    serial:///dev/ttyUSB0?baud=57600      a local serial port (default baud 57600)
    serial://COM3                          the same on Windows
    serial://socket://host:port            a pyserial URL: raw TCP serial bridge
    serial://rfc2217://host:port           a pyserial URL: RFC 2217 (telnet COM port) bridge
    udp://192.168.1.101:3202?local=3202    an XBee Wi-Fi module (local = port we listen on)
    sim://agv1                             the host end of a simulated AGV's radio
    vda5050://create-1@10.0.0.5:1883       a VDA 5050 vehicle (serial number create-1) on
                                           that MQTT broker (?manufacturer=pipeless)

Every problem is a UriSyntaxError naming the URI and what is wrong with it. The parser is
pure (nothing is opened), so that a plant file's AGV links are checked when it is loaded;
pipeless.link raises its own UriError (a LinkError) from it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from urllib.parse import parse_qsl



class UriSyntaxError(ValueError):
    """A transport URI is malformed: a mistake in the input."""


UriError = UriSyntaxError  # the name the parser below raises

SCHEMES = ("serial", "udp", "sim", "vda5050")
# VDA 5050 2.1: serial numbers and manufacturers are MQTT topic levels of these characters.
VDA_NAME_CHARS = frozenset("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_.:-")
VDA_DEFAULT_MANUFACTURER = "pipeless"
DEFAULT_BAUD = 57600
# pyserial URL handlers we pass through unchanged (serial.serial_for_url understands them).
PYSERIAL_URL_SCHEMES = ("socket", "rfc2217", "loop", "spy", "alt", "hwgrep", "cp2110")
STANDARD_BAUDS = (1200, 2400, 4800, 9600, 19200, 38400, 57600, 115200, 230400, 250000,
                  460800, 500000, 1000000)


@dataclass(frozen=True)
class LinkUri:
    """A parsed transport URI. `target` is the device path, pyserial URL, host or AGV name."""

    uri: str
    scheme: str
    target: str
    port: int | None = None          # udp, and the broker's for vda5050
    params: dict[str, str] = field(default_factory=dict)
    host: str | None = None          # vda5050: the broker's host

    @property
    def manufacturer(self) -> str:
        return self.params.get("manufacturer", VDA_DEFAULT_MANUFACTURER)

    @property
    def broker(self) -> str:
        """vda5050: the broker as an mqtt:// URI."""
        host = f"[{self.host}]" if self.host and ":" in self.host else self.host
        return f"mqtt://{host}:{self.port}"

    @property
    def baud(self) -> int:
        return _int_param(self, "baud", DEFAULT_BAUD, 50, 4_000_000)

    @property
    def is_pyserial_url(self) -> bool:
        return self.scheme == "serial" and "://" in self.target

    @property
    def device(self) -> str:
        """A short name for messages: the device path, URL, host:port or AGV name."""
        if self.scheme == "vda5050":
            return f"{self.manufacturer}/{self.target} on {self.broker}"
        return f"{self.target}:{self.port}" if self.scheme == "udp" else self.target


def _int_param(u: LinkUri, name: str, default: int, lo: int, hi: int) -> int:
    raw = u.params.get(name)
    if raw is None:
        return default
    try:
        value = int(raw)
    except ValueError:
        raise UriError(f"{u.uri}: parameter {name}={raw!r} is not an integer") from None
    if not lo <= value <= hi:
        raise UriError(f"{u.uri}: parameter {name}={value} is outside {lo}..{hi}")
    return value


def _split_query(uri: str, rest: str) -> tuple[str, dict[str, str]]:
    if "?" not in rest:
        return rest, {}
    body, query = rest.split("?", 1)
    try:
        pairs = parse_qsl(query, keep_blank_values=True, strict_parsing=True)
    except ValueError:
        raise UriError(f"{uri}: malformed query string {query!r} (expected key=value&...)") from None
    return body, dict(pairs)


_ALLOWED_PARAMS = {"serial": {"baud"}, "udp": {"local", "bind"}, "sim": set(),
                   "vda5050": {"manufacturer"}}


def parse_uri(uri: str) -> LinkUri:
    """Parse and validate a transport URI (see the module doc for the forms)."""
    if not isinstance(uri, str) or not uri.strip():
        raise UriError(f"{uri!r}: empty transport URI (expected serial://, udp:// or sim://)")
    uri = uri.strip()
    if "://" not in uri:
        hint = " (did you mean serial://" + uri + "?)" if uri.startswith("/") else ""
        raise UriError(f"{uri}: not a transport URI, expected serial://PATH, udp://HOST:PORT "
                        f"or sim://NAME{hint}")
    scheme, rest = uri.split("://", 1)
    scheme = scheme.lower()
    if scheme not in SCHEMES:
        raise UriError(f"{uri}: unknown transport scheme {scheme!r}; "
                        f"use one of {', '.join(s + '://' for s in SCHEMES)}")
    if scheme == "serial":
        return _parse_serial(uri, rest)
    if scheme == "udp":
        return _parse_udp(uri, rest)
    if scheme == "vda5050":
        return _parse_vda5050(uri, rest)
    return _parse_sim(uri, rest)


def _check_params(uri: str, scheme: str, params: dict[str, str]) -> None:
    unknown = sorted(set(params) - _ALLOWED_PARAMS[scheme])
    if unknown:
        allowed = ", ".join(sorted(_ALLOWED_PARAMS[scheme])) or "none"
        raise UriError(f"{uri}: unknown parameter(s) {', '.join(unknown)} for {scheme}:// "
                        f"(allowed: {allowed})")


def _parse_serial(uri: str, rest: str) -> LinkUri:
    inner_scheme = rest.split("://", 1)[0].lower() if "://" in rest else None
    if inner_scheme is not None:
        if inner_scheme not in PYSERIAL_URL_SCHEMES:
            raise UriError(f"{uri}: unknown pyserial URL scheme {inner_scheme!r} "
                            f"(supported: {', '.join(PYSERIAL_URL_SCHEMES)})")
        # The query after a pyserial URL belongs to pyserial, except our own `baud`.
        body, params = _split_query(uri, rest)
        ours = {k: v for k, v in params.items() if k == "baud"}
        theirs = "&".join(f"{k}={v}" for k, v in params.items() if k != "baud")
        target = body + ("?" + theirs if theirs else "")
        if inner_scheme in ("socket", "rfc2217"):
            hostport = body.split("://", 1)[1]
            host, _, port = hostport.rpartition(":")
            if not host or not port.isdigit() or not 0 < int(port) < 65536:
                raise UriError(f"{uri}: expected {inner_scheme}://HOST:PORT with a port 1..65535")
        u = LinkUri(uri, "serial", target, None, ours)
    else:
        body, params = _split_query(uri, rest)
        if not body:
            raise UriError(f"{uri}: missing device path (e.g. serial:///dev/ttyUSB0)")
        _check_params(uri, "serial", params)
        u = LinkUri(uri, "serial", body, None, params)
    _ = u.baud  # validate now, not at open time
    return u


def _parse_udp(uri: str, rest: str) -> LinkUri:
    body, params = _split_query(uri, rest)
    _check_params(uri, "udp", params)
    body = body.rstrip("/")
    host, sep, port = body.rpartition(":")
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]   # [IPv6]:port
    elif "[" in host or "]" in host:
        raise UriError(f"{uri}: an IPv6 address goes in brackets, udp://[ADDRESS]:PORT")
    if not sep or not host:
        raise UriError(f"{uri}: expected udp://HOST:PORT (e.g. udp://192.168.1.101:3202)")
    if not port.isdigit() or not 0 < int(port) < 65536:
        raise UriError(f"{uri}: UDP port {port!r} is not a number in 1..65535")
    u = LinkUri(uri, "udp", host, int(port), params)
    _int_param(u, "local", 0, 0, 65535)
    return u


def _parse_sim(uri: str, rest: str) -> LinkUri:
    body, params = _split_query(uri, rest)
    _check_params(uri, "sim", params)
    name = body.strip("/")
    if not name or "/" in name:
        raise UriError(f"{uri}: expected sim://NAME with the AGV's name from the plant file "
                        f"(e.g. sim://agv1)")
    return LinkUri(uri, "sim", name, None, params)


def _parse_vda5050(uri: str, rest: str) -> LinkUri:
    body, params = _split_query(uri, rest)
    _check_params(uri, "vda5050", params)
    serial, at, hostport = body.rstrip("/").partition("@")
    if not at or not serial:
        raise UriError(f"{uri}: expected vda5050://SERIAL@HOST:PORT (the vehicle's serial number "
                        f"and its MQTT broker, e.g. vda5050://create-1@127.0.0.1:1883)")
    for what, name in (("serial number", serial), ("manufacturer", params.get("manufacturer", "x"))):
        bad = sorted(set(name) - VDA_NAME_CHARS)
        if bad or not name:
            raise UriError(f"{uri}: the {what} {name!r} may hold only letters, digits and _.:- "
                            f"(VDA 5050 topic levels); found {''.join(bad) or 'nothing'}")
    host, sep, port = hostport.rpartition(":")
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    if not sep or not host:
        raise UriError(f"{uri}: expected vda5050://SERIAL@HOST:PORT with the broker's host and "
                        f"port (e.g. vda5050://{serial}@127.0.0.1:1883)")
    if not port.isdigit() or not 0 < int(port) < 65536:
        raise UriError(f"{uri}: broker port {port!r} is not a number in 1..65535")
    return LinkUri(uri, "vda5050", serial, int(port), params, host)
