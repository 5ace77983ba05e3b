"""Flight-mode state machine, setpoint propagation and the core's closed loop (no I/O)."""

import math

import numpy as np
import pytest

from protocol.geometry import quat_from_yaw
from sim.autopilot import dynamics as dyn
from sim.autopilot.config import AutopilotConfig
from sim.autopilot.controller import NAN, NAN3, carry_forward, estimate_jerk, propagate
from sim.autopilot.controller import TrajectorySetpoint as Setpoint
from sim.autopilot.core import AutopilotCore
from sim.autopilot.dynamics import VehicleModel
from sim.autopilot.modes import CommandResult, DemandKind, FlightModeMachine, LandedState, NavMode
from sim.autopilot.params import ParamStore

ACCEPTED, DENIED = CommandResult.ACCEPTED, CommandResult.DENIED


def hovering_state(z=5.0):
    x = dyn.make_state(p_W=(0.0, 0.0, z)).tolist()
    x[5] = 1e-3  # not at rest on the floor
    return x


def machine(x, **params):
    return FlightModeMachine(ParamStore(params), (0.0, 0.0, 0.0), 0.0, x)


def test_custom_modes_match_px4():
    assert NavMode.OFFBOARD.custom_mode == 6 << 16 == 393216
    assert NavMode.AUTO_LOITER.custom_mode == (4 << 16) | (3 << 24) == 50593792
    assert NavMode.AUTO_TAKEOFF.custom_mode == (4 << 16) | (2 << 24)
    assert NavMode.AUTO_LAND.custom_mode == (4 << 16) | (6 << 24)
    assert NavMode.AUTO_RTL.custom_mode == (4 << 16) | (5 << 24)
    assert NavMode.POSCTL.custom_mode == 3 << 16
    assert NavMode.from_main_sub(4, 3) is NavMode.AUTO_LOITER
    assert NavMode.from_main_sub(9, 9) is None


def test_offboard_entry_needs_a_setpoint_younger_than_half_a_second():
    x = dyn.make_state().tolist()
    m = machine(x)
    assert m.set_mode(0.0, x, 6, 0)[0] is DENIED
    m.offboard_setpoint(1.0, Setpoint(1.0, p_W=(0.0, 0.0, 2.0)), x)
    assert m.set_mode(1.6, x, 6, 0)[0] is DENIED
    assert m.mode is NavMode.AUTO_LOITER
    assert m.set_mode(1.4, x, 6, 0)[0] is ACCEPTED
    assert m.mode is NavMode.OFFBOARD


def test_offboard_falls_back_to_hold_after_com_of_loss_t():
    x = hovering_state()
    m = machine(x)
    m.landed = False
    m.armed = True
    m.offboard_setpoint(0.0, Setpoint(0.0, p_W=(1.0, 0.0, 5.0)), x)
    m.set_mode(0.0, x, 6, 0)
    assert m.tick(0.99, x).kind is DemandKind.TRACK and m.mode is NavMode.OFFBOARD
    d = m.tick(1.01, x)
    assert m.mode is NavMode.AUTO_LOITER
    assert d.setpoint.p_W == pytest.approx((0.0, 0.0, 5.0), abs=1e-3)  # holds where it is
    # A longer loss time from the parameter is respected.
    m2 = machine(x, COM_OF_LOSS_T=2.5)
    m2.landed, m2.armed = False, True
    m2.offboard_setpoint(0.0, Setpoint(0.0, p_W=(1.0, 0.0, 5.0)), x)
    m2.set_mode(0.0, x, 6, 0)
    m2.tick(2.4, x)
    assert m2.mode is NavMode.OFFBOARD
    m2.tick(2.6, x)
    assert m2.mode is NavMode.AUTO_LOITER


def test_hold_targets_the_stopping_point():
    x = hovering_state()
    x[3] = 4.0  # 4 m/s east; braking at 4 m/s^2 stops 2 m further
    m = machine(x)
    m.landed, m.armed = False, True
    m.set_mode(0.0, x, 3, 0)  # POSCTL: hold here
    d = m.tick(0.0, x)
    assert d.setpoint.p_W == pytest.approx((2.0, 0.0, 5.0))
    assert d.setpoint.v_W == (0.0, 0.0, 0.0)


def test_repeated_setpoint_does_not_restart_the_propagation():
    x = hovering_state(1.0)
    m = machine(x)
    m.landed, m.armed = False, True
    sp = Setpoint(0.0, p_W=(0.0, 0.0, 1.0), v_W=(1.0, 0.0, 0.0), yaw_rad=0.0)
    m.offboard_setpoint(0.0, sp, x)
    m.set_mode(0.0, x, 6, 0)
    m.offboard_setpoint(0.3, sp, x)  # MAVSDK's 20 Hz repeat of the same sample
    d = m.tick(0.35, x)
    assert d.setpoint.p_W[0] == pytest.approx(0.35)
    m.offboard_setpoint(0.7, Setpoint(0.0, p_W=(0.5, 0.0, 1.0), v_W=(1.0, 0.0, 0.0), yaw_rad=0.0), x)
    assert m.tick(0.8, x).setpoint.p_W[0] == pytest.approx(0.6)  # a new sample restarts it


def test_a_stalled_stream_is_carried_forward_briefly_then_brought_to_rest():
    # 4 m/s along x from the origin at t = 0, nothing newer (MAVSDK repeats it): propagated for
    # stale_carry_s = 0.4 s, then braked at 8 m/s^2 (stopping 1 m further, 0.5 s later).
    sp = Setpoint(0.0, p_W=(0.0, 0.0, 5.0), v_W=(4.0, 0.0, 0.0), a_W=(0.0, 0.0, 0.0))
    at = {t: carry_forward(sp, t, 0.4, 1.0, 8.0) for t in (0.3, 0.65, 2.0)}
    assert at[0.3].p_W == pytest.approx((1.2, 0.0, 5.0)) and at[0.3].v_W == pytest.approx((4.0, 0.0, 0.0))
    assert at[0.65].p_W == pytest.approx((1.6 + 0.75, 0.0, 5.0))  # 4 * 0.25 - 8 * 0.25^2 / 2
    assert at[0.65].v_W == pytest.approx((2.0, 0.0, 0.0)) and at[0.65].a_W == pytest.approx((-8.0, 0.0, 0.0))
    assert at[2.0].p_W == pytest.approx((2.6, 0.0, 5.0)) and at[2.0].v_W == pytest.approx((0.0, 0.0, 0.0))
    assert at[2.0].a_W == (0.0, 0.0, 0.0)
    # through the mode machine: the same, in offboard
    x = hovering_state(5.0)
    m = machine(x)
    m.landed, m.armed = False, True
    m.offboard_setpoint(0.0, sp, x)
    m.set_mode(0.0, x, 6, 0)
    assert m.tick(0.65, x).setpoint.p_W[0] == pytest.approx(2.35)


def test_a_rest_setpoint_after_braking_holds_its_point():
    # The last sample of a move still brakes (a = -2); the next says "at rest here" and is then
    # repeated. Extrapolating the step from -2 to 0 m/s^2 as a jerk pushed the hold 4 m away.
    x = hovering_state(5.0)
    m = machine(x)
    m.landed, m.armed = False, True
    m.offboard_setpoint(
        0.0, Setpoint(0.0, p_W=(0.0, 0.0, 5.0), v_W=(0.0, 0.0, 0.0), a_W=(0.0, 0.0, 0.0), yaw_rad=0.0), x
    )
    m.set_mode(0.0, x, 6, 0)
    m.offboard_setpoint(
        0.2, Setpoint(0.2, p_W=(9.9, 0.0, 5.0), v_W=(0.4, 0.0, 0.0), a_W=(-2.0, 0.0, 0.0), yaw_rad=0.0), x
    )
    rest = Setpoint(0.4, p_W=(10.0, 0.0, 5.0), v_W=(0.0, 0.0, 0.0), a_W=(0.0, 0.0, 0.0), yaw_rad=0.0)
    for k in range(10):  # the same rest sample, repeated every 0.2 s as MAVSDK does
        t = 0.4 + 0.2 * k
        m.offboard_setpoint(t, rest, x)
        sp = m.tick(t + 0.15, x).setpoint
        assert sp.p_W == pytest.approx((10.0, 0.0, 5.0)) and sp.v_W == pytest.approx((0.0, 0.0, 0.0))
        assert sp.a_W == pytest.approx((0.0, 0.0, 0.0))


def test_yaw_rate_integrates_while_setpoints_keep_coming():
    x = hovering_state()
    m = machine(x)
    m.landed, m.armed = False, True
    m.offboard_setpoint(0.0, Setpoint(0.0, v_W=(0.0, 0.0, 0.0), yaw_rate_rad_s=0.5), x)
    m.set_mode(0.0, x, 6, 0)
    yaw = 0.0
    for k in range(1, 31):  # 3 s; heading-less repeats keep the rate going (as MAVSDK sends)
        t = 0.1 * k
        m.offboard_setpoint(t, Setpoint(t, v_W=(0.0, 0.0, 0.0)), x)
        d = m.tick(t, x)
        yaw = d.setpoint.yaw_rad
        x[6:10] = quat_from_yaw(yaw)  # the vehicle follows
    assert yaw == pytest.approx(1.5, abs=1e-9)
    assert d.setpoint.yaw_rate_rad_s == 0.5


def test_yaw_nan_keeps_the_heading_command():
    x = hovering_state()
    x[6:10] = quat_from_yaw(0.3)
    m = machine(x)
    m.landed, m.armed = False, True
    m.offboard_setpoint(0.0, Setpoint(0.0, p_W=(0.0, 0.0, 5.0)), x)
    m.set_mode(0.0, x, 6, 0)
    assert m.tick(0.1, x).setpoint.yaw_rad == pytest.approx(0.3)  # current heading
    m.offboard_setpoint(0.2, Setpoint(0.2, p_W=(0.0, 0.0, 5.0), yaw_rad=1.0), x)
    m.offboard_setpoint(0.3, Setpoint(0.3, p_W=(0.0, 0.0, 5.0)), x)
    assert m.tick(0.3, x).setpoint.yaw_rad == pytest.approx(1.0)


def test_propagate_by_hand():
    sp = Setpoint(2.0, p_W=(1.0, 2.0, 3.0), v_W=(1.0, 0.0, -1.0), a_W=(0.0, 2.0, 0.0), yaw_rad=0.1, yaw_rate_rad_s=0.2)
    q = propagate(sp, 2.5, horizon_s=1.0)
    assert q.p_W == pytest.approx((1.5, 2.25, 2.5))
    assert q.v_W == pytest.approx((1.0, 1.0, -1.0))
    assert q.yaw_rad == pytest.approx(0.2)
    assert propagate(sp, 10.0, horizon_s=1.0).p_W == pytest.approx((2.0, 3.0, 2.0))  # clipped
    assert propagate(sp, 1.0, horizon_s=1.0) is sp  # never backwards
    only_v = Setpoint(0.0, v_W=(1.0, 0.0, 0.0))
    q = propagate(only_v, 1.0, 1.0)
    assert all(math.isnan(c) for c in q.p_W) and q.v_W == (1.0, 0.0, 0.0)
    with_jerk = Setpoint(
        0.0, p_W=(0.0, 0.0, 0.0), v_W=(0.0, 0.0, 0.0), a_W=(0.0, 0.0, 0.0), j_W=(6.0, 0.0, 0.0), j_horizon_s=2.0
    )
    q = propagate(with_jerk, 1.0, 2.0)  # p = j t^3/6, v = j t^2/2, a = j t
    assert q.p_W[0] == pytest.approx(1.0) and q.v_W[0] == pytest.approx(3.0)
    assert q.a_W[0] == pytest.approx(6.0)
    # Jerk only for the first 0.5 s, then constant a = 3: p = 0.125 + 0.75 * 0.5 + 1.5 * 0.25.
    short = Setpoint(
        0.0, p_W=(0.0, 0.0, 0.0), v_W=(0.0, 0.0, 0.0), a_W=(0.0, 0.0, 0.0), j_W=(6.0, 0.0, 0.0), j_horizon_s=0.5
    )
    q = propagate(short, 1.0, 2.0)
    assert q.p_W[0] == pytest.approx(0.875) and q.v_W[0] == pytest.approx(2.25)
    assert q.a_W[0] == pytest.approx(3.0) and math.isnan(q.j_W[0])
    # Propagating in two hops equals one hop.
    mid = propagate(short, 0.3, 2.0)
    q2 = propagate(mid, 1.0, 2.0)
    assert q2.p_W[0] == pytest.approx(0.875) and q2.v_W[0] == pytest.approx(2.25)


def test_estimate_jerk_by_hand():
    a = Setpoint(0.0, a_W=(0.0, 1.0, NAN))
    b = Setpoint(0.1, a_W=(0.5, 1.0, 2.0))
    j = estimate_jerk(a, b, window_s=0.5, limit_m_s3=30.0)
    assert j[0] == pytest.approx(5.0) and j[1] == pytest.approx(0.0) and math.isnan(j[2])
    assert estimate_jerk(a, Setpoint(1.0, a_W=(1.0, 1.0, 1.0)), 0.5, 30.0) == NAN3
    assert estimate_jerk(a, Setpoint(0.01, a_W=(10.0, 1.0, 1.0)), 0.5, 30.0)[0] == 30.0


def test_take_off_requires_arming_and_reaches_mis_takeoff_alt():
    core = AutopilotCore(AutopilotConfig(params=(("MIS_TAKEOFF_ALT", 4.0),)))
    assert core.takeoff()[0] is DENIED  # disarmed
    assert core.arm()[0] is ACCEPTED
    assert core.modes.landed_state is LandedState.ON_GROUND
    assert core.takeoff()[0] is ACCEPTED
    core.advance_to(core.t_s + 1.0)
    assert core.modes.landed_state is LandedState.TAKEOFF
    core.advance_to(core.t_s + 6.0)
    assert core.modes.mode is NavMode.AUTO_LOITER
    assert core.x[2] == pytest.approx(4.0, abs=0.05)
    assert core.modes.landed_state is LandedState.IN_AIR
    assert core.arm()[0] is ACCEPTED  # already armed
    assert core.takeoff()[0] is DENIED  # already in the air
    assert core.disarm()[0] is DENIED  # not on the ground
    # Steady hover: thrust balances the weight.
    core.advance_to(core.t_s + 2.0)
    assert core.thrust_n == pytest.approx(core.vehicle.hover_thrust_n, rel=1e-3)


@pytest.mark.parametrize("model", list(VehicleModel))
def test_land_detects_touchdown_and_auto_disarms(model):
    core = AutopilotCore(AutopilotConfig(model=model, start_W=(3.0, 4.0, 0.0)))
    core.arm()
    core.takeoff(3.0)
    core.advance_to(core.t_s + 6.0)
    core.land()
    assert core.modes.landed_state is LandedState.LANDING
    t_land = core.t_s
    while core.modes.armed and core.t_s < t_land + 20.0:
        core.advance_to(core.t_s + 0.1)
    assert not core.modes.armed
    assert core.modes.landed
    # 3 m at 0.7 m/s plus 2 s COM_DISARM_LAND: ~6.5 s.
    assert 5.0 < core.t_s - t_land < 8.5
    assert core.x[0:3] == pytest.approx([3.0, 4.0, 0.0], abs=0.05)


def test_no_auto_disarm_when_disabled():
    core = AutopilotCore(AutopilotConfig(params=(("COM_DISARM_LAND", -1.0),)))
    core.arm()
    core.takeoff(1.0)
    core.advance_to(core.t_s + 4.0)
    core.land()
    core.advance_to(core.t_s + 15.0)
    assert core.modes.landed and core.modes.armed
    assert core.disarm()[0] is ACCEPTED


def test_rtl_flies_home_and_lands():
    core = AutopilotCore(AutopilotConfig(start_W=(1.0, 1.0, 0.0), params=(("RTL_RETURN_ALT", 6.0),)))
    core.arm()
    core.takeoff(3.0)
    core.advance_to(core.t_s + 5.0)
    core.offboard_setpoint(Setpoint(0.0, p_W=(15.0, -10.0, 4.0), yaw_rad=0.0))
    core.set_mode(6, 0)
    for _ in range(100):
        core.offboard_setpoint(Setpoint(0.0, p_W=(15.0, -10.0, 4.0), yaw_rad=0.0))
        core.advance_to(core.t_s + 0.1)
    assert core.x[0:3] == pytest.approx([15.0, -10.0, 4.0], abs=0.1)
    assert core.set_mode(4, 5)[0] is ACCEPTED
    peak = 0.0
    for _ in range(600):
        core.advance_to(core.t_s + 0.1)
        peak = max(peak, core.x[2])
        if not core.modes.armed:
            break
    assert peak == pytest.approx(6.0, abs=0.3)
    assert not core.modes.armed and core.x[0:3] == pytest.approx([1.0, 1.0, 0.0], abs=1.0)


def test_position_moves_respect_speed_and_tilt_limits():
    core = AutopilotCore(AutopilotConfig(params=(("MPC_XY_VEL_MAX", 6.0), ("MPC_TILTMAX_AIR", 30.0))))
    core.arm()
    core.takeoff(5.0)
    core.advance_to(core.t_s + 6.0)
    core.offboard_setpoint(Setpoint(0.0, p_W=(40.0, 0.0, 5.0), yaw_rad=0.0))
    core.set_mode(6, 0)
    vmax = tilt = 0.0
    for _ in range(150):
        core.offboard_setpoint(Setpoint(0.0, p_W=(40.0, 0.0, 5.0), yaw_rad=0.0))
        for _ in range(25):
            core.step()
            vmax = max(vmax, math.hypot(core.x[3], core.x[4]))
            bz = dyn.body_z(tuple(core.x[6:10]))
            tilt = max(tilt, math.degrees(math.acos(min(1.0, bz[2]))))
    assert core.x[0:3] == pytest.approx([40.0, 0.0, 5.0], abs=0.05)
    assert 5.5 < vmax <= 6.3
    assert tilt <= 31.0


def test_offboard_on_the_ground_can_take_off():
    core = AutopilotCore(AutopilotConfig())
    core.arm()
    core.offboard_setpoint(Setpoint(0.0, p_W=(0.0, 0.0, 2.0), yaw_rad=0.0))
    assert core.set_mode(6, 0)[0] is ACCEPTED
    for _ in range(60):
        core.offboard_setpoint(Setpoint(0.0, p_W=(0.0, 0.0, 2.0), yaw_rad=0.0))
        core.advance_to(core.t_s + 0.1)
    assert core.x[2] == pytest.approx(2.0, abs=0.05) and not core.modes.landed


def test_disarmed_vehicle_falls_and_lands():
    core = AutopilotCore(AutopilotConfig(start_W=(0.0, 0.0, 10.0)))
    assert not core.modes.landed
    core.advance_to(2.0)
    assert core.modes.landed and core.x[2] == 0.0


def test_param_store_bounds_and_types():
    p = ParamStore()
    assert p.get("MIS_TAKEOFF_ALT") == 2.5
    v = p.version
    assert p.set("MIS_TAKEOFF_ALT", 10.0) and p.version == v + 1
    assert not p.set("MIS_TAKEOFF_ALT", 1000.0) and p.get("MIS_TAKEOFF_ALT") == 10.0
    assert not p.set("MIS_TAKEOFF_ALT", float("nan"))
    assert not p.set("NO_SUCH_PARAM", 1.0)
    assert not p.set("SYS_HITL", 0.5)
    with pytest.raises(ValueError):
        ParamStore({"MIS_TAKEOFF_ALT": -1.0})
    assert all(len(spec.name) <= 16 for spec in (p.by_index(i) for i in range(len(p))))


def test_config_errors_name_the_field():
    from protocol.errors import ConfigError

    for kwargs, field in (
        ({"mavlink_port": 0}, "autopilot.mavlink_port"),
        ({"sysid": 255}, "autopilot.sysid"),
        ({"start_W": (0.0, 0.0, -1.0)}, "autopilot.start_W"),
        ({"physics_rate_hz": 100.0}, "autopilot.physics_rate_hz"),
        ({"params": (("MIS_TAKEOFF_ALT", 0.0),)}, "autopilot.params"),
    ):
        with pytest.raises(ConfigError, match=field):
            AutopilotConfig(**kwargs)


def test_state_snapshot_is_enu_ground_truth():
    core = AutopilotCore(AutopilotConfig(start_W=(1.0, 2.0, 0.0), yaw_rad=math.pi / 2))
    s = core.snapshot()
    assert s.p_W == (1.0, 2.0, 0.0) and s.v_W == (0.0, 0.0, 0.0)
    assert np.allclose(s.q_BW, (math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)))
    assert s.armed is False and s.landed is True and s.mode is NavMode.AUTO_LOITER
    assert s.battery_remaining == 1.0
