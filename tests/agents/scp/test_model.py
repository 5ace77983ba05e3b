"""The 6-DoF model and its analytic Jacobians against finite differences and the shared geometry."""

import numpy as np
import pytest

from agents.planners.scp.model import (
    IF,
    IFZ,
    IM,
    IP,
    IQ,
    IQ_TILT,
    IRATE,
    IS,
    IT,
    IV,
    IW,
    IZ,
    NU,
    NX,
    VehicleParams,
    continuous_quaternions,
    d_rot_times,
    dynamics,
    jacobians,
    physical_rates,
    rot,
    rot_t_times,
    yaw_rate,
)
from protocol.geometry import quat_from_yaw, quat_to_rot, rot_z

VP = VehicleParams()


def _random_states(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    x = rng.normal(size=(n, NX))
    q = rng.normal(size=(n, 4))
    x[:, IQ] = q / np.linalg.norm(q, axis=1, keepdims=True)
    u = rng.normal(size=(n, NU)) * np.array([3, 3, 20, 0.5, 0.5, 0.2, 1.0])
    u[:, IS] = np.abs(u[:, IS]) + 2.0
    return x, u


def test_the_named_slices_are_the_documented_layout():
    """x = [p(3), v(3), q(4), w(3), t], u = [f_B(3), M_B(3), s]: the one place the numbers are
    written out, so every module indexing by name indexes this layout."""
    x = np.arange(NX)
    assert NX == 14 and NU == 7
    assert x[IP].tolist() == [0, 1, 2] and x[IV].tolist() == [3, 4, 5]
    assert x[IQ].tolist() == [6, 7, 8, 9] and x[IW].tolist() == [10, 11, 12] and IT == 13
    assert x[IZ] == 2 and x[IQ_TILT].tolist() == [7, 8] and x[IRATE].tolist() == list(range(13))
    u = np.arange(NU)
    assert u[IF].tolist() == [0, 1, 2] and u[IFZ] == 2 and u[IM].tolist() == [3, 4, 5] and IS == 6


def test_jacobians_match_central_differences():
    rng = np.random.default_rng(7)
    x, u = _random_states(rng, 6)
    xdot, A, B = jacobians(x, u, VP)
    e = 1e-6
    A_fd = np.stack(
        [
            (dynamics(x + e * np.eye(NX)[i], u, VP) - dynamics(x - e * np.eye(NX)[i], u, VP)) / (2 * e)
            for i in range(NX)
        ],
        -1,
    )
    B_fd = np.stack(
        [
            (dynamics(x, u + e * np.eye(NU)[i], VP) - dynamics(x, u - e * np.eye(NU)[i], VP)) / (2 * e)
            for i in range(NU)
        ],
        -1,
    )
    np.testing.assert_allclose(xdot, dynamics(x, u, VP), atol=1e-12)
    np.testing.assert_allclose(A, A_fd, atol=1e-6)
    np.testing.assert_allclose(B, B_fd, atol=1e-6)
    assert np.abs(A).max() > 1.0 and np.abs(B).max() > 1.0  # not trivially zero


def test_dynamics_are_the_paper_equations():
    rng = np.random.default_rng(3)
    x, u = _random_states(rng, 4)
    rates = physical_rates(x, u, VP)
    J = np.diag(VP.inertia_kg_m2)
    for k in range(4):
        q, w = x[k, IQ], x[k, IW]
        C = quat_to_rot(q)
        np.testing.assert_allclose(rates[k, IP], x[k, IV])
        np.testing.assert_allclose(rates[k, IV], C @ u[k, IF] / VP.mass_kg + np.array([0, 0, -9.81]), atol=1e-12)
        qw, qv = q[0], q[1:]
        qdot = 0.5 * np.concatenate([[-qv @ w], qw * w + np.cross(qv, w)])  # q (x) [0, w]
        np.testing.assert_allclose(rates[k, IQ], qdot, atol=1e-12)
        np.testing.assert_allclose(rates[k, IW], np.linalg.solve(J, u[k, IM] - np.cross(w, J @ w)), atol=1e-10)
    s = u[:, IS : IS + 1]
    np.testing.assert_allclose(dynamics(x, u, VP)[:, IRATE], s * rates)
    np.testing.assert_allclose(dynamics(x, u, VP)[:, IT], u[:, IS])


def test_hover_is_an_equilibrium():
    x = np.zeros((1, NX))
    x[0, IQ] = quat_from_yaw(0.7)
    u = np.zeros((1, NU))
    u[0, IFZ] = VP.hover_thrust_n
    u[0, IS] = 5.0
    np.testing.assert_allclose(dynamics(x, u, VP)[0, IRATE], 0.0, atol=1e-12)


def test_rotation_helpers():
    rng = np.random.default_rng(11)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    f = rng.normal(size=3)
    np.testing.assert_allclose(rot(q), quat_to_rot(q), atol=1e-15)
    np.testing.assert_allclose(rot(quat_from_yaw(0.3)), rot_z(0.3), atol=1e-15)
    e = 1e-6
    D = d_rot_times(q, f)
    D_fd = np.stack([(rot(q + e * np.eye(4)[i]) @ f - rot(q - e * np.eye(4)[i]) @ f) / (2 * e) for i in range(4)], -1)
    np.testing.assert_allclose(D, D_fd, atol=1e-8)
    val, Dt = rot_t_times(q, f)
    np.testing.assert_allclose(val, quat_to_rot(q).T @ f, atol=1e-12)
    Dt_fd = np.stack(
        [(rot(q + e * np.eye(4)[i]).T @ f - rot(q - e * np.eye(4)[i]).T @ f) / (2 * e) for i in range(4)], -1
    )
    np.testing.assert_allclose(Dt, Dt_fd, atol=1e-8)


@pytest.mark.parametrize("yaw", [0.0, 1.0, -2.5])
def test_yaw_rate_of_a_level_vehicle_is_body_z_rate(yaw):
    q = np.array(quat_from_yaw(yaw))
    assert yaw_rate(q[None], np.array([[0.0, 0.0, 0.8]]))[0] == pytest.approx(0.8)


def test_continuous_quaternions_keep_each_on_the_side_of_the_one_before():
    q = np.array([[1.0, 0, 0, 0], [-0.8, 0, 0, -0.6], [-0.6, 0, 0, -0.8], [0.6, 0, 0, 0.8]])
    want = np.array([[1.0, 0, 0, 0], [0.8, 0, 0, 0.6], [0.6, 0, 0, 0.8], [0.6, 0, 0, 0.8]])
    np.testing.assert_allclose(continuous_quaternions(q), want)
