"""The IPv4 address of a device's host name, resolved once before a run.

The loopback names are answered here, not by the system resolver: RFC 6761 (section 6.3)
makes "localhost" and every name under it the loopback address and asks resolvers to say so
themselves, but a minimal system (a container or chroot without /etc/hosts) hands the name
to DNS, which may not know it — and a lab's PLC simulator or robot bridge on this machine
must not depend on that.
"""

from __future__ import annotations

import ipaddress
import socket
from urllib.parse import urlsplit

LOOPBACK_IPV4 = "127.0.0.1"


def is_loopback_name(host: str) -> bool:
    name = host.rstrip(".").lower()
    return name == "localhost" or name.endswith(".localhost")


def ipv4_address(host: str, port: int, socktype: int = socket.SOCK_STREAM) -> tuple[str, int]:
    """(IPv4 address, port) for host; socket.gaierror (or UnicodeError) when it has none."""
    if is_loopback_name(host):
        return LOOPBACK_IPV4, int(port)
    infos = socket.getaddrinfo(host, port, socket.AF_INET, socktype)
    ip, resolved_port = infos[0][4][:2]
    return ip, int(resolved_port)


def is_loopback_host(host: str | None) -> bool:
    """A loopback name or address (127.0.0.0/8, ::1); None (a local device path) is not."""
    if not host:
        return False
    if is_loopback_name(host):
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def uri_on_loopback(uri: str) -> bool:
    """Whether a device URI (a link, a camera stream, a broker) reaches only this machine:
    sim:// (in-process), or a network URI whose host is a loopback address. A serial device
    path, a camera index and any other host are not."""
    if uri.startswith("sim://"):
        return True
    inner = uri.rsplit("://", 1)[-1] if "://" in uri else ""
    if not inner or inner.startswith("/"):
        return False
    try:
        return is_loopback_host(urlsplit("x://" + inner).hostname)
    except ValueError:
        return False
