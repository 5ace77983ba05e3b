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
from sim.autopilot.mavlink_setpoints import decode_position_target
from sim.autopilot.modes import FlightModeMachine
from sim.autopilot.params import ParamStore


def test_the_autopilot_decodes_heading_and_rate_and_flies_the_rate_forward():
    msg = SimpleNamespace(
        type_mask=0,
        coordinate_frame=mavlink.MAV_FRAME_LOCAL_NED,
        x=0.0,
        y=9.0,
        z=-5.0,
        vx=0.0,
        vy=2.0,
        vz=0.0,
        afx=0.0,
        afy=0.0,
        afz=0.0,
        yaw=math.pi / 2 - 0.45,
        yaw_rate=-0.1,
    )
    warnings = []
    sp = decode_position_target(msg, 3.0, lambda *a: warnings.append(a))
    assert warnings == [] and sp is not None and sp.t_s == 3.0
    assert sp.p_W == pytest.approx((9.0, 0.0, 5.0)) and sp.v_W == pytest.approx((2.0, 0.0, 0.0))
    assert sp.yaw_rad == pytest.approx(0.45) and sp.yaw_rate_rad_s == pytest.approx(0.1)

    # Offboard: the heading command runs on along the rate, and the rate goes to the controller.
    cfg = AutopilotConfig()
    x = dyn.make_state(p_W=(9.0, 0.0, 5.0), q_BW=quat_from_yaw(0.45))
    m = FlightModeMachine(ParamStore({}), (0.0, 0.0, 0.0), 0.0, x)
    m.landed, m.armed = False, True
    m.offboard_setpoint(
        0.0, ctl.TrajectorySetpoint(0.0, p_W=sp.p_W, v_W=sp.v_W, a_W=sp.a_W, yaw_rad=0.45, yaw_rate_rad_s=0.1), x
    )
    m.set_mode(0.0, x, 6, 0)
    # MAVSDK's own repeat of the same p/v/a with no heading (yaw NaN, rate ignored) keeps it going
    m.offboard_setpoint(0.1, ctl.TrajectorySetpoint(0.1, p_W=sp.p_W, v_W=sp.v_W, a_W=sp.a_W), x)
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


def heading_lag_rad(model, with_rate: bool, omega_rad_s: float = 0.6, spacing_s: float = 0.08) -> float:
    """Mean |heading error| over the last 2 s of a 6 s turn on the spot at omega, the heading
    streamed every spacing_s (50 Hz wall at speed 4) with or without its rate."""
    from protocol.geometry import wrap_angle, yaw_of_quat
    from sim.autopilot.core import AutopilotCore
    from sim.autopilot.modes import CommandResult, NavMode

    core = AutopilotCore(AutopilotConfig(model=model, start_W=(0.0, 0.0, 0.0)))
    assert core.arm()[0] is CommandResult.ACCEPTED and core.takeoff(3.0)[0] is CommandResult.ACCEPTED
    core.advance_to(core.t_s + 6.0)
    p = tuple(float(c) for c in core.x[0:3])
    zero = (0.0, 0.0, 0.0)
    core.offboard_setpoint(ctl.TrajectorySetpoint(0.0, p_W=p, v_W=zero, a_W=zero, yaw_rad=0.0))
    assert core.set_mode(6, 0)[0] is CommandResult.ACCEPTED
    t0, next_sp, errs = core.t_s, core.t_s, []
    while core.t_s < t0 + 6.0:
        t = core.t_s - t0
        if core.t_s >= next_sp:
            core.offboard_setpoint(
                ctl.TrajectorySetpoint(
                    0.0,
                    p_W=p,
                    v_W=zero,
                    a_W=zero,
                    yaw_rad=wrap_angle(omega_rad_s * t),
                    yaw_rate_rad_s=omega_rad_s if with_rate else math.nan,
                )
            )
            next_sp += spacing_s
        core.step()
        if t > 4.0:
            errs.append(abs(wrap_angle(omega_rad_s * (core.t_s - t0) - yaw_of_quat(core.x[6:10]))))
        assert core.modes.mode is NavMode.OFFBOARD
    return float(np.mean(errs))


@pytest.mark.parametrize("model", [dyn.VehicleModel.RIGID_BODY_6DOF, dyn.VehicleModel.POINT_MASS])
def test_the_rate_feed_forward_removes_the_heading_lag_of_a_turn(model):
    without, with_rate = heading_lag_rad(model, False), heading_lag_rad(model, True)
    print(
        f"{model.value}: heading lag {math.degrees(without):.2f} deg without the rate, "
        f"{math.degrees(with_rate):.2f} deg with it"
    )
    assert with_rate < 0.3 * without and with_rate < math.radians(1.0)
