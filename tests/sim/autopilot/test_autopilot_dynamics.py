"""Physics against hand-computed values (sim/autopilot/dynamics.py)."""

import math

import numpy as np
import pytest

from protocol.geometry import quat_from_yaw, yaw_of_quat
from sim.autopilot import dynamics as dyn
from sim.autopilot.dynamics import GRAVITY_M_S2 as G
from sim.autopilot.dynamics import VehicleParams

PARAMS = VehicleParams()
DT = 1.0 / 200.0  # the slowest physics rate the autopilot allows


def test_hover_thrust_holds_altitude():
    x = dyn.make_state(p_W=(1.0, 2.0, 10.0))
    for _ in range(int(10.0 / DT)):
        x = dyn.step_rigid_body(x, PARAMS.hover_thrust_n, (0.0, 0.0, 0.0), DT, PARAMS)
    np.testing.assert_allclose(x[dyn.P], (1.0, 2.0, 10.0), atol=1e-9)
    np.testing.assert_allclose(x[dyn.V], 0.0, atol=1e-9)


def test_free_fall_matches_g():
    # Zero thrust from rest at 100 m: z(t) = 100 - g t^2 / 2, v(t) = -g t (RK4 is exact here).
    x = dyn.make_state(p_W=(0.0, 0.0, 100.0))
    t = 2.0
    for _ in range(int(round(t / DT))):
        x = dyn.step_rigid_body(x, 0.0, (0.0, 0.0, 0.0), DT, PARAMS)
    assert x[2] == pytest.approx(100.0 - 0.5 * G * t * t, abs=1e-9)
    assert x[5] == pytest.approx(-G * t, abs=1e-9)


def test_thrust_is_along_body_z():
    # Rolled 90 deg about x (body z points to world -y): full-weight thrust pushes along -y and
    # gravity pulls down: a = (0, -g, -g).
    q = (math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0)
    x = dyn.make_state(p_W=(0.0, 0.0, 50.0), q_BW=q)
    x1 = dyn.step_rigid_body(x, PARAMS.hover_thrust_n, (0.0, 0.0, 0.0), DT, PARAMS)
    np.testing.assert_allclose(x1[dyn.V] / DT, (0.0, -G, -G), atol=1e-9)


def test_zero_moment_conserves_angular_momentum():
    # Torque-free asymmetric-ish body (Jz = 2 Jx): world-frame angular momentum R J w and the
    # rotational energy are constant.
    x = dyn.make_state(p_W=(0.0, 0.0, 1000.0), w_B=(3.0, -2.0, 5.0))
    J = np.array(PARAMS.inertia_kg_m2)

    def momentum(s):
        return np.array(dyn.rotate(tuple(s[dyn.Q]), tuple(J * s[dyn.W])))

    L0 = momentum(x)
    E0 = 0.5 * float(np.sum(J * x[dyn.W] ** 2))
    for _ in range(int(5.0 / DT)):
        x = dyn.step_rigid_body(x, PARAMS.hover_thrust_n, (0.0, 0.0, 0.0), DT, PARAMS)
    np.testing.assert_allclose(momentum(x), L0, atol=1e-7)
    assert 0.5 * float(np.sum(J * x[dyn.W] ** 2)) == pytest.approx(E0, rel=1e-8)
    # Jx == Jy: the body z rate is constant (Euler's equations), hand-checkable.
    assert x[12] == pytest.approx(5.0, abs=1e-12)


def test_constant_moment_spins_up_as_j_says():
    # Mz = 0.04 N m on Jz = 0.04 kg m^2 from rest: wz = 1 rad/s after 1 s.
    x = dyn.make_state(p_W=(0.0, 0.0, 1000.0))
    for _ in range(int(round(1.0 / DT))):
        x = dyn.step_rigid_body(x, PARAMS.hover_thrust_n, (0.0, 0.0, 0.04), DT, PARAMS)
    assert x[12] == pytest.approx(1.0, abs=1e-9)
    assert yaw_of_quat(x[dyn.Q]) == pytest.approx(0.5, abs=1e-9)  # theta = t^2 / 2


def test_quaternion_norm_stays_one_for_60_s():
    x = dyn.make_state(p_W=(0.0, 0.0, 1e5), w_B=(4.0, -7.0, 2.5))
    worst = 0.0
    for k in range(int(60.0 / DT)):
        x = dyn.step_rigid_body(x, PARAMS.hover_thrust_n, (0.01, -0.02, 0.003), DT, PARAMS)
        worst = max(worst, abs(float(np.linalg.norm(x[dyn.Q])) - 1.0))
    assert worst <= 1e-9


def test_step_returns_new_state_and_leaves_input():
    x = dyn.make_state(p_W=(0.0, 0.0, 5.0))
    before = x.copy()
    x1 = dyn.step_rigid_body(x, 0.0, (0.0, 0.0, 0.0), DT, PARAMS)
    assert x1 is not x
    np.testing.assert_array_equal(x, before)


def test_ground_stops_the_fall_and_rests():
    x = dyn.make_state(p_W=(3.0, 4.0, 1.0), v_W=(1.0, 0.0, 0.0), q_BW=quat_from_yaw(0.7), w_B=(0.5, 0.0, 0.0))
    for _ in range(int(2.0 / DT)):
        x = dyn.step_rigid_body(x, 0.0, (0.0, 0.0, 0.0), DT, PARAMS)
        assert x[2] >= 0.0
    assert dyn.at_rest_on_ground(x)
    np.testing.assert_array_equal(x[dyn.V], 0.0)
    np.testing.assert_array_equal(x[dyn.W], 0.0)
    # Level again (roll removed), heading kept.
    assert dyn.body_z(tuple(x[dyn.Q])) == pytest.approx((0.0, 0.0, 1.0), abs=1e-12)


def test_lift_off_needs_more_than_weight():
    x = dyn.make_state()
    x1 = dyn.step_rigid_body(x, PARAMS.hover_thrust_n * 0.99, (0.0, 0.0, 0.0), DT, PARAMS)
    assert dyn.at_rest_on_ground(x1)
    x2 = dyn.step_rigid_body(x, PARAMS.hover_thrust_n * 1.5, (0.0, 0.0, 0.0), DT, PARAMS)
    # a = 0.5 g upward: after one step v = 0.5 g dt, z = 0.25 g dt^2
    assert x2[5] == pytest.approx(0.5 * G * DT, rel=1e-9)
    assert x2[2] == pytest.approx(0.25 * G * DT * DT, rel=1e-9)


def test_inputs_are_clipped_to_actuator_limits():
    x = dyn.make_state(p_W=(0.0, 0.0, 100.0))
    x1 = dyn.step_rigid_body(x, 1e6, (0.0, 0.0, 0.0), DT, PARAMS)
    assert x1[5] / DT == pytest.approx(PARAMS.thrust_max_n / PARAMS.mass_kg - G, rel=1e-9)
    x1 = dyn.step_rigid_body(x, PARAMS.hover_thrust_n, (1e3, 0.0, 0.0), DT, PARAMS)
    assert x1[10] / DT == pytest.approx(PARAMS.moment_max_n_m[0] / PARAMS.inertia_kg_m2[0], rel=1e-9)


def test_linear_drag_gives_terminal_velocity():
    # Falling with no thrust and drag c: terminal speed m g / c.
    p = VehicleParams(drag_n_s_m=2.0)
    x = dyn.make_state(p_W=(0.0, 0.0, 1e4))
    for _ in range(int(20.0 / DT)):
        x = dyn.step_rigid_body(x, 0.0, (0.0, 0.0, 0.0), DT, p)
    assert x[5] == pytest.approx(-p.mass_kg * G / 2.0, rel=1e-4)


def test_wind_pushes_through_drag_and_gusts_are_reproducible():
    p = VehicleParams(drag_n_s_m=1.0)
    x = dyn.make_state(p_W=(0.0, 0.0, 50.0))
    for _ in range(int(30.0 / DT)):
        x = dyn.step_rigid_body(x, p.hover_thrust_n, (0.0, 0.0, 0.0), DT, p, wind_W=(3.0, 0.0, 0.0))
    assert x[3] == pytest.approx(3.0, rel=1e-3)  # drifts with the air mass
    gusts = dyn.GustParams(mean_W_m_s=(1.0, 0.0, 0.0), sigma_m_s=0.5, tau_s=1.0)

    def series(seed):
        rng = np.random.default_rng(seed)
        w = np.array(gusts.mean_W_m_s)
        out = []
        for _ in range(5000):
            w = dyn.step_wind(w, DT, gusts, rng)
            out.append(w.copy())
        return np.array(out)

    a, b, c = series(1), series(1), series(2)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert abs(a[:, 0].mean() - 1.0) < 0.3 and 0.2 < a[:, 1].std() < 0.8


def test_point_mass_limits_acceleration_and_speed():
    p = VehicleParams(accel_max_m_s2=4.0, speed_max_m_s=6.0)
    x = dyn.make_state(p_W=(0.0, 0.0, 10.0))
    x1 = dyn.step_point_mass(x, (100.0, 0.0, 0.0), 0.0, DT, p)
    assert x1[3] / DT == pytest.approx(4.0, rel=1e-9)
    for _ in range(int(5.0 / DT)):
        x = dyn.step_point_mass(x, (100.0, 0.0, 0.0), 0.0, DT, p)
    assert float(np.linalg.norm(x[dyn.V])) == pytest.approx(6.0, rel=1e-9)
    assert x[2] == pytest.approx(10.0, abs=1e-12)


def test_point_mass_attitude_follows_thrust_direction_and_yaw():
    # Accelerating east at g: thrust direction 45 deg between east and up; yaw 90 deg (north)
    # -> body z = (1, 0, 1)/sqrt 2 and body x horizontal part points north.
    x = dyn.make_state(p_W=(0.0, 0.0, 10.0))
    x1 = dyn.step_point_mass(x, (G, 0.0, 0.0), math.pi / 2, DT, VehicleParams(accel_max_m_s2=20.0))
    q = tuple(x1[dyn.Q])
    np.testing.assert_allclose(dyn.body_z(q), (math.sqrt(0.5), 0.0, math.sqrt(0.5)), atol=1e-12)
    bx = dyn.rotate(q, (1.0, 0.0, 0.0))
    assert bx[1] > 0.99 and abs(bx[0]) < 1e-9
    assert float(np.linalg.norm(x1[dyn.Q])) == pytest.approx(1.0, abs=1e-12)


def test_params_validation_names_the_field():
    from protocol.errors import ConfigError

    with pytest.raises(ConfigError, match="vehicle.mass_kg"):
        VehicleParams(mass_kg=0.0)
    with pytest.raises(ConfigError, match="vehicle.thrust_max_n"):
        VehicleParams(thrust_max_n=10.0)
    with pytest.raises(ConfigError, match="gusts.tau_s"):
        dyn.GustParams(tau_s=0.0)
