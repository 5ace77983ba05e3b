"""Failsafes through the real MAVSDK client: losing the setpoint stream, and connect errors."""
import os
import socket
import time

import numpy as np
import pytest

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

from agents.vehicle import FlightError, FlightMode, FlightResult, Setpoint, Vehicle  # noqa: E402
from sim.autopilot.launch import StandaloneAutopilot, free_udp_port  # noqa: E402

pytestmark = pytest.mark.timeout(60)

LOITER = (4 << 16) | (3 << 24)
OFFBOARD = 6 << 16


def test_setpoint_loss_falls_back_to_hold_within_1_5_s():
    port = free_udp_port()
    with StandaloneAutopilot(port) as ap:
        v = Vehicle.connect(port, timeout_s=10.0)
        try:
            v.wait_healthy()
            v.arm()
            v.take_off(2.5)
            v.offboard_start(Setpoint.velocity((1.0, 0.0, 0.0), yaw_rad=0.0))
            assert v.telemetry.wait_for(lambda t: t.flight_mode is FlightMode.OFFBOARD, 2.0)
            time.sleep(1.0)
            assert v.velocity_W[0] == pytest.approx(1.0, abs=0.15)
        finally:
            v.close()  # the agent goes away: MAVSDK stops streaming setpoints
        t_lost = time.monotonic()
        # Watch the autopilot with a bare listener on the same port.
        mon = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=246, dialect="common")
        try:
            hold_at = None
            deadline = t_lost + 4.0
            while time.monotonic() < deadline:
                hb = mon.recv_match(type="HEARTBEAT", blocking=True, timeout=0.05)
                if hb is not None and hb.custom_mode == LOITER:
                    hold_at = time.monotonic()
                    break
                assert hb is None or hb.custom_mode == OFFBOARD
            assert hold_at is not None, ap.stderr_text()[-2000:]
            print(f"hold {hold_at - t_lost:.2f} s after the stream stopped")
            assert hold_at - t_lost <= 1.5
            # It brakes and holds in the air, armed.
            time.sleep(2.0)
            while mon.recv_match(blocking=False) is not None:
                pass
            lp = mon.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=2.0)
            assert abs(lp.vx) < 0.1 and abs(lp.vy) < 0.1 and lp.z == pytest.approx(-2.5, abs=0.2)
            hb = mon.recv_match(type="HEARTBEAT", blocking=True, timeout=2.0)
            assert hb.base_mode & 128 and hb.custom_mode == LOITER
        finally:
            mon.close()
        assert ap.stop() == 0


def test_connect_without_autopilot_is_no_link():
    port = free_udp_port()
    t0 = time.monotonic()
    with pytest.raises(FlightError) as err:
        Vehicle.connect(port, timeout_s=1.0)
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


def test_bad_setpoints_are_invalid_arguments():
    from agents.vehicle import Setpoint
    for bad in (lambda: Setpoint.position((1, 2)), lambda: Setpoint.position((1, 2, float("nan"))),
                lambda: Setpoint.velocity((1, 2, 3), yaw_rad=0.0, yaw_rate_rad_s=0.1),
                lambda: Setpoint.pva((0, 0, 1), (0, 0, 0), (0, 0, float("inf")))):
        with pytest.raises(FlightError) as err:
            bad()
        assert err.value.result is FlightResult.INVALID_ARGUMENT
    sp = Setpoint.pva((1, 2, 3), np.zeros(3), [0, 0, 0], yaw_rate_rad_s=0.2)
    assert sp.p_W == (1.0, 2.0, 3.0) and sp.yaw_rad is None and sp.yaw_rate_rad_s == 0.2
