"""Where autopilot and client meet: a port the autopilot binds itself and reports, never one
picked by a bind that is let go (anything could take it before MAVSDK, which binds with
SO_REUSEADDR and so would share it silently)."""

import socket
import subprocess
import sys

import pytest

from protocol.transport.ports import ready_line, udp_endpoint_port, udp_port_is_free
from sim.autopilot.config import AutopilotConfig
from sim.autopilot.launch import REPO_ROOT, StandaloneAutopilot
from sim.autopilot.main import LinkError, open_link

from autopilot_rawlink import RawLink

pytestmark = pytest.mark.timeout(60)


def test_the_ready_line_and_its_port_by_hand():
    assert ready_line("127.0.0.1", 14540) == "READY udp://127.0.0.1:14540"
    assert udp_endpoint_port("udp://127.0.0.1:14540") == 14540
    for bad in (
        "tcp/127.0.0.1:7447",
        "udp://127.0.0.1",
        "udp://:14540",
        "udp://h:0",
        "udp://h:70000",
        "udp://h:1x",
        "",
    ):
        with pytest.raises(ValueError, match="udp://HOST:PORT"):
            udp_endpoint_port(bad)


def test_a_listening_link_keeps_the_port_it_was_given():
    link = open_link(AutopilotConfig(mavlink_listen_port=0))
    try:
        assert link.target is None and link.local_port > 0
        assert not udp_port_is_free(link.local_port)  # held, not let go
        # A second autopilot on that port fails loudly, even next to a SO_REUSEADDR client.
        with pytest.raises(LinkError, match=f"cannot bind udp 127.0.0.1:{link.local_port}"):
            open_link(AutopilotConfig(mavlink_listen_port=link.local_port))
    finally:
        link.close()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as MAVSDK's udpin binds
        s.bind(("127.0.0.1", 0))
        with pytest.raises(LinkError):
            open_link(AutopilotConfig(mavlink_listen_port=s.getsockname()[1]))


def test_autopilots_started_together_get_ports_of_their_own():
    aps = [StandaloneAutopilot(sysid=10 + k, model="point_mass") for k in range(4)]
    try:
        for ap in aps:  # all four start before any has reported: they bind concurrently
            ap.spawn()
        ports = [ap.wait_port() for ap in aps]
        assert len(set(ports)) == len(ports), ports
        for k, ap in enumerate(aps):
            assert not udp_port_is_free(ap.port), f"autopilot {k} let its port {ap.port} go"
            link = RawLink.to(ap.port)
            try:  # each port reaches its own autopilot
                hb = link.heartbeat(5.0)
                assert hb is not None and hb.get_srcSystem() == 10 + k, (k, ap.port)
            finally:
                link.close()
    finally:
        for ap in aps:
            ap.stop()


def test_a_taken_listen_port_is_one_line_and_exit_1():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        r = subprocess.run(
            [sys.executable, "-m", "sim.autopilot", "--standalone", "--mavlink-listen", str(port)],
            cwd=str(REPO_ROOT),
            capture_output=True,
            text=True,
            timeout=20,
        )
    assert r.returncode == 1 and r.stdout == ""  # no READY for a port it does not hold
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and f"cannot bind udp 127.0.0.1:{port}" in lines[0], r.stderr
