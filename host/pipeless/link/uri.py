"""Transport URIs (the forms are in pipeless.model.link_uri): a malformed one is a UriError."""

from __future__ import annotations

from ..model.link_uri import DEFAULT_BAUD, PYSERIAL_URL_SCHEMES, SCHEMES, STANDARD_BAUDS, LinkUri, UriSyntaxError
from ..model.link_uri import parse_uri as _parse_uri
from .base import UriError

__all__ = ["DEFAULT_BAUD", "PYSERIAL_URL_SCHEMES", "SCHEMES", "STANDARD_BAUDS", "LinkUri", "parse_uri"]


def parse_uri(uri: str) -> LinkUri:
    """Parse and validate a transport URI; a UriError (a LinkError) names what is wrong."""
    try:
        return _parse_uri(uri)
    except UriSyntaxError as exc:
        raise UriError(str(exc)) from None
