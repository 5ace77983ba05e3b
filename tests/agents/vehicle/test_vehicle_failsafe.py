"""Failsafes through the real MAVSDK client: losing the setpoint stream, and connect errors."""

import os
import socket
import time

import numpy as np
import pytest

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

from agents.vehicle import FlightError, FlightMode, FlightResult, Setpoint, Vehicle  # noqa: E402
from sim.autopilot.launch import StandaloneAutopilot  # noqa: E402

from px4_port import unused_udp_port  # noqa: E402

pytestmark = pytest.mark.timeout(60)

LOITER = (4 << 16) | (3 << 24)
OFFBOARD = 6 << 16


def recv(mon, kind, timeout_s, cond=lambda m: True):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = mon.recv_match(type=kind, blocking=True, timeout=0.05)
        if msg is not None and cond(msg):
            return msg
    return None


def test_setpoint_loss_falls_back_to_hold_within_1_5_s():
    with StandaloneAutopilot() as ap:
        v = Vehicle.connect(autopilot_port=ap.port, timeout_s=10.0)
        try:
            v.wait_healthy()
            v.arm()
            v.take_off(2.5)
            v.offboard_start(Setpoint.velocity((1.0, 0.0, 0.0), yaw_rad=0.0))
            assert v.telemetry.wait_for(lambda t: t.flight_mode is FlightMode.OFFBOARD, 2.0)
            assert v.telemetry.wait_for(lambda t: abs(t.velocity_W[0] - 1.0) <= 0.15, 10.0), v.velocity_W
        finally:
            v.close()  # the stimulus: the agent goes away, MAVSDK stops streaming setpoints
        # Watch the autopilot with a bare client of its own. The autopilot sends it nothing before
        # it has handled the client's first packet, which left after MAVSDK's last one: so the sim
        # time of the first message is no earlier than that of the last setpoint.
        mon = mavutil.mavlink_connection(f"udpout:127.0.0.1:{ap.port}", source_system=246, dialect="common")
        try:
            mon.mav.heartbeat_send(6, 8, 0, 0, 0)  # GCS, no autopilot
            first = recv(mon, "ATTITUDE", 5.0)
            assert first is not None, ap.stderr_text()[-2000:]
            t_closed = first.time_boot_ms / 1000.0
            hb = recv(mon, "HEARTBEAT", 5.0, lambda m: m.custom_mode != OFFBOARD)
            assert hb is not None and hb.custom_mode == LOITER, ap.stderr_text()[-2000:]
            # When, on the autopilot's own clock (its log of the failsafe): COM_OF_LOSS_T = 1 s of
            # sim time after the last setpoint, so at most that after t_closed (limit 1.5 s).
            (t_hold,) = ap.event_times(r"offboard setpoints lost")
            print(f"hold at most {t_hold - t_closed:.2f} s of sim time after the stream stopped")
            assert t_hold - t_closed <= 1.5
            # It brakes and holds in the air, armed.
            lp = recv(mon, "LOCAL_POSITION_NED", 10.0, lambda m: abs(m.vx) < 0.1 and abs(m.vy) < 0.1)
            assert lp is not None and lp.z == pytest.approx(-2.5, abs=0.2)
            hb = recv(mon, "HEARTBEAT", 2.0)
            assert hb.base_mode & 128 and hb.custom_mode == LOITER
        finally:
            mon.close()
        assert ap.stop() == 0


def test_connect_to_an_autopilot_port_nobody_answers_on_is_no_link():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))  # held, never answers: nothing else can take it meanwhile
        t0 = time.monotonic()
        with pytest.raises(FlightError) as err:
            Vehicle.connect(autopilot_port=s.getsockname()[1], timeout_s=1.0)
        elapsed = time.monotonic() - t0
        s.settimeout(0.0)
        assert len(s.recv(65535)) > 0  # MAVSDK did send there: it was not answered
    assert err.value.result is FlightResult.NO_LINK and "no autopilot answered" in str(err.value)
    assert elapsed < 5.0  # bounded: the 1 s asked for, plus MAVSDK's set-up and tear-down


def test_listening_without_autopilot_is_no_link():
    t0 = time.monotonic()
    with pytest.raises(FlightError) as err:
        Vehicle.connect(unused_udp_port(), timeout_s=1.0)
    assert err.value.result is FlightResult.NO_LINK
    assert time.monotonic() - t0 < 5.0


def test_connect_to_a_taken_port_is_refused():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as a leftover MAVSDK would
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        with pytest.raises(FlightError) as err:
            Vehicle.connect(port, timeout_s=1.0)
        assert err.value.result is FlightResult.PORT_IN_USE


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"port": 14540, "autopilot_port": 14541},
        {"port": 0},
        {"autopilot_port": 70000},
        {"autopilot_port": True},
        {"autopilot_port": 14541, "timeout_s": float("nan")},
        {"autopilot_port": 14541, "timeout_s": -1.0},
    ],
)
def test_bad_connect_arguments_are_invalid_arguments(kwargs):
    with pytest.raises(FlightError) as err:
        Vehicle.connect(**kwargs)
    assert err.value.result is FlightResult.INVALID_ARGUMENT and err.value.origin == "connect()"


def test_bad_setpoints_are_invalid_arguments():
    for bad in (
        lambda: Setpoint.position((1, 2)),
        lambda: Setpoint.position((1, 2, float("nan"))),
        lambda: Setpoint.velocity((1, 2, 3), yaw_rad=0.0, yaw_rate_rad_s=0.1),
        lambda: Setpoint.pva((0, 0, 1), (0, 0, 0), (0, 0, float("inf"))),
    ):
        with pytest.raises(FlightError) as err:
            bad()
        assert err.value.result is FlightResult.INVALID_ARGUMENT
    sp = Setpoint.pva((1, 2, 3), np.zeros(3), [0, 0, 0], yaw_rate_rad_s=0.2)
    assert tuple(sp.p_W) == (1.0, 2.0, 3.0) and sp.yaw_rad is None and sp.yaw_rate_rad_s == 0.2
