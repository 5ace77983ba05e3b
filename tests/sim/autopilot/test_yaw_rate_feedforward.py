"""The autopilot end of the yaw-rate path (the agent end: tests/agents/test_yaw_rate_path.py):
SET_POSITION_TARGET_LOCAL_NED with type mask 0 decoded with heading and rate, the flight modes
propagating the heading along the rate and handing the rate on, the attitude controller feeding
it forward. Values by hand."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from protocol.geometry import quat_from_yaw
from sim.autopilot import controller as ctl
from sim.autopilot import dynamics as dyn
from sim.autopilot.config import AutopilotConfig
from sim.autopilot.mavlink_link import mavlink
from sim.autopilot.mavlink_server import MavlinkServer
from sim.autopilot.modes import FlightModeMachine
from sim.autopilot.params import ParamStore


class FakeCore:
    t_s = 3.0

    def __init__(self) -> None:
        self.got = []

    def offboard_setpoint(self, sp) -> None:
        self.got.append(sp)


def test_the_autopilot_decodes_heading_and_rate_and_flies_the_rate_forward():
    srv = MavlinkServer.__new__(MavlinkServer)  # only the decoder: no sockets
    srv.core, srv.link, srv._for_us = FakeCore(), SimpleNamespace(log_once=lambda *a: None), lambda m: True
    msg = SimpleNamespace(type_mask=0, coordinate_frame=mavlink.MAV_FRAME_LOCAL_NED, x=0.0, y=9.0, z=-5.0,
                          vx=0.0, vy=2.0, vz=0.0, afx=0.0, afy=0.0, afz=0.0, yaw=math.pi / 2 - 0.45, yaw_rate=-0.1)
    srv._on_position_target(msg)
    sp = srv.core.got[-1]
    assert sp.p_W == pytest.approx((9.0, 0.0, 5.0)) and sp.v_W == pytest.approx((2.0, 0.0, 0.0))
    assert sp.yaw_rad == pytest.approx(0.45) and sp.yaw_rate_rad_s == pytest.approx(0.1)

    # Offboard: the heading command runs on along the rate, and the rate goes to the controller.
    cfg = AutopilotConfig()
    x = dyn.make_state(p_W=(9.0, 0.0, 5.0), q_BW=quat_from_yaw(0.45))
    m = FlightModeMachine(ParamStore({}), (0.0, 0.0, 0.0), 0.0, x)
    m.landed, m.armed = False, True
    m.offboard_setpoint(0.0, ctl.Setpoint(0.0, p_W=sp.p_W, v_W=sp.v_W, a_W=sp.a_W, yaw_rad=0.45,
                                          yaw_rate_rad_s=0.1), x)
    m.set_mode(0.0, x, 6, 0)
    # MAVSDK's own repeat of the same p/v/a with no heading (yaw NaN, rate ignored) keeps it going
    m.offboard_setpoint(0.1, ctl.Setpoint(0.1, p_W=sp.p_W, v_W=sp.v_W, a_W=sp.a_W), x)
    out = m.tick(0.2, x).setpoint
    assert out.yaw_rate_rad_s == pytest.approx(0.1)
    assert out.yaw_rad == pytest.approx(0.45 + 0.1 * 0.2)  # propagated by the rate

    # Attitude control, level and on heading, at rest: the yaw moment is the rate feed-forward's
    # alone, Mz = J_z * rate_p_yaw * (0.1 - 0); without it there is none.
    att = ctl.AttitudeControl(cfg.gains, cfg.vehicle)
    q, w, hover = quat_from_yaw(0.45), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    _t, (_mx, _my, mz) = att.update(q, w, hover, 0.45, 0.1)
    assert mz == pytest.approx(cfg.vehicle.inertia_kg_m2[2] * cfg.gains.rate_p_yaw * 0.1)
    _t, (_mx, _my, mz0) = att.update(q, w, hover, 0.45, 0.0)
    assert mz0 == pytest.approx(0.0, abs=1e-12)
