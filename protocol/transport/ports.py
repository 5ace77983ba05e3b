"""Local UDP ports for MAVLink links: the endpoint an autopilot reports, and a check that a port is free.

Ports are never picked by binding port 0 and closing the socket again: between the close and the
real bind anything can take the port, and MAVSDK binds with SO_REUSEADDR, so such a clash would
be silent. Instead the autopilot binds port 0 itself, keeps the socket and reports the port on
stdout (`ready_line`), as the router reports its endpoint; the launcher reads it
(`udp_endpoint_port`) and points the agent's MAVSDK at it (udpout: MAVSDK sends from an
ephemeral socket of its own, so no port of the agent's can be taken).

`udp_port_is_free` binds *without* SO_REUSEADDR, so it fails next to a leftover MAVSDK that
MAVSDK itself would not notice: that is what makes the check worth having before MAVSDK binds.
"""

from __future__ import annotations

import socket

_READY = "READY "
_SCHEME = "udp://"


def ready_line(host: str, port: int) -> str:
    """What a process that bound udp `host:port` prints once: ``READY udp://host:port``."""
    return f"{_READY}{_SCHEME}{host}:{int(port)}"


def udp_endpoint_port(endpoint: str) -> int:
    """The port of ``udp://host:port`` (the part after ``READY `` of a `ready_line`).

    Raises ValueError with a one-line reason for anything else."""
    text = endpoint.strip()
    host, sep, port = text.removeprefix(_SCHEME).rpartition(":")
    if not text.startswith(_SCHEME) or not sep or not host or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise ValueError(f"expected udp://HOST:PORT, got {endpoint!r}")
    return int(port)


def udp_port_is_free(port: int, host: str = "127.0.0.1") -> bool:
    """True if nothing (not even a SO_REUSEADDR socket) is bound to udp `host:port`."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind((host, port))
        except OSError:
            return False
        return True
