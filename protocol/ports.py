"""Local UDP ports for MAVLink links: find a free one, check one is free.

MAVSDK binds with SO_REUSEADDR, so a leftover client can sit on a port unnoticed by MAVSDK
itself; binding *without* SO_REUSEADDR here fails next to it, which is what makes the check
worth having.
"""
from __future__ import annotations

import socket


def free_udp_port(host: str = "127.0.0.1") -> int:
    """A UDP port nobody holds on `host` right now (the OS picks it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def udp_port_is_free(port: int, host: str = "127.0.0.1") -> bool:
    """True if nothing (not even a SO_REUSEADDR socket) is bound to udp `host:port`."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind((host, port))
        except OSError:
            return False
        return True
