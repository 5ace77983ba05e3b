"""A port for a MAVSDK client that listens (udpin, the PX4 convention), in tests only."""

import socket


def unused_udp_port() -> int:
    """A UDP port nobody holds this instant. MAVSDK's udpin must bind the port itself, so this one
    is let go again (bind-and-close): something could take it before MAVSDK binds it. Tolerable
    only in the tests that exist to cover that convention; the launcher never does this (its
    autopilots bind a port and report it, and the agents send to it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
