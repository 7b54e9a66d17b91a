"""The IPv4 address of a device's host name, resolved once before a run.

The loopback names are answered here, not by the system resolver: RFC 6761 (section 6.3)
makes "localhost" and every name under it the loopback address and asks resolvers to say so
themselves, but a minimal system (a container or chroot without /etc/hosts) hands the name
to DNS, which may not know it — and a lab's PLC simulator or robot bridge on this machine
must not depend on that.
"""

from __future__ import annotations

import socket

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
