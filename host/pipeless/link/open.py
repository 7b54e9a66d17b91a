"""open_transport(uri): the one place that maps a URI to a transport (ARCHITECTURE rule 5)."""

from __future__ import annotations

from typing import Any

from .base import Transport, UriError
from .uri import parse_uri


def open_transport(uri: str, sim: Any = None) -> Transport:
    """Open the transport a URI names.

    `sim` is the SimPlant that owns the `sim://NAME` robots; it is required for sim:// URIs
    (pipeless.session.open_session builds one) and ignored otherwise.
    Raises LinkError naming the URI and the cause.
    """
    link = parse_uri(uri)
    if link.scheme == "serial":
        from .serial_link import SerialTransport
        return SerialTransport(link)
    if link.scheme == "udp":
        from .udp_link import UdpTransport
        return UdpTransport(link)
    if link.scheme == "vda5050":
        raise UriError(f"{uri}: a VDA 5050 vehicle has no transport of ours; `pipeless run` "
                        f"drives it with orders through its broker")
    if sim is None:
        raise UriError(f"{uri}: sim:// needs a simulated plant to live in; "
                        f"open it through pipeless.session.open_session")
    names = _sim_agv_names(sim)
    if names is not None and link.target not in names:
        raise UriError(f"{uri}: no simulated AGV named {link.target!r} "
                        f"(this plant has {', '.join(sorted(names)) or 'none'})")
    try:
        return sim.transport(link.target)
    except KeyError:
        raise UriError(f"{uri}: no simulated AGV named {link.target!r}") from None


def _sim_agv_names(sim: Any) -> set[str] | None:
    robots = getattr(sim, "robots", None)
    try:
        return set(robots) if robots is not None else None
    except TypeError:
        return None
