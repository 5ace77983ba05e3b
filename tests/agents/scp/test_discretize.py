"""FOH discretisation: the linearisation predicts perturbed propagations to first order."""

import numpy as np

from agents.planners.scp.discretize import linearize, propagate
from agents.planners.scp.model import IFZ, IM, IP, IQ, IS, IV, IW, NU, NX, VehicleParams

VP = VehicleParams()


def _trajectory(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    X = np.zeros((n, NX))
    X[:, IP] = rng.normal(size=(n, 3)) * 3
    X[:, IV] = rng.normal(size=(n, 3))
    q = np.tile([1.0, 0, 0, 0], (n, 1)) + 0.1 * rng.normal(size=(n, 4))
    X[:, IQ] = q / np.linalg.norm(q, axis=1, keepdims=True)
    X[:, IW] = 0.3 * rng.normal(size=(n, 3))
    U = np.zeros((n, NU))
    U[:, IFZ] = VP.hover_thrust_n + rng.normal(size=n)
    U[:, IM] = 0.05 * rng.normal(size=(n, 3))
    U[:, IS] = 6.0 + rng.random(n)
    return X, U


def test_linearisation_is_first_order_accurate():
    rng = np.random.default_rng(5)
    X, U = _trajectory(rng, 9)
    L = linearize(X, U, VP, 6)
    np.testing.assert_allclose(L.x_end, propagate(X, U, VP, 6)[:, -1], atol=1e-12)
    errs = []
    for scale in (1e-2, 1e-3):
        dX = scale * rng.normal(size=X.shape)
        dU = scale * rng.normal(size=U.shape)
        exact = propagate(X + dX, U + dU, VP, 6)[:, -1]
        pred = (
            np.einsum("kij,kj->ki", L.A, X[:-1] + dX[:-1])
            + np.einsum("kij,kj->ki", L.Bm, U[:-1] + dU[:-1])
            + np.einsum("kij,kj->ki", L.Bp, U[1:] + dU[1:])
            + L.c
        )
        errs.append(np.abs(exact - pred).max() / np.abs(exact - L.x_end).max())
    # relative error of the prediction shrinks with the perturbation (second-order remainder)
    assert errs[1] < 0.2 * errs[0]
    assert errs[1] < 3e-2


def test_sensitivities_at_intermediate_points():
    rng = np.random.default_rng(9)
    X, U = _trajectory(rng, 6)
    L = linearize(X, U, VP, 4)
    j = 2  # mid-interval
    e = 1e-6
    zeta = np.concatenate([X[:-1], U[:-1], U[1:]], 1)
    col = 3  # perturb v_x of the node
    Xp = X.copy()
    Xp[:-1, col] += e
    mid = propagate(Xp, U, VP, 4)[:, j]
    fd = (mid - L.x_sub[:, j]) / e
    np.testing.assert_allclose(fd, L.S_sub[:, j, :, col], atol=1e-4)
    assert zeta.shape[1] == L.S_sub.shape[-1]


def test_time_state_integrates_the_dilation_exactly():
    rng = np.random.default_rng(1)
    X, U = _trajectory(rng, 5)
    xs = propagate(X, U, VP, 3)
    dtau = 1.0 / 4
    np.testing.assert_allclose(xs[:, -1, 13] - X[:-1, 13], dtau * 0.5 * (U[:-1, 6] + U[1:, 6]), atol=1e-12)
    # and the defect of a trajectory built from its own propagation is zero
    X2 = X.copy()
    for _ in range(len(X)):  # single shooting: each pass makes one more node consistent
        X2[1:] = propagate(X2, U, VP, 3)[:, -1]
    L = linearize(X2, U, VP, 3)
    assert np.abs(L.defect).max() < 1e-12
