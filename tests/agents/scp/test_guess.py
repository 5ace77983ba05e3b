"""The initial guess: upright attitudes even where its fast ramps ask for more than free fall."""

import numpy as np

from agents.planners.scp import ScpConfig
from agents.planners.scp.guess import build_guess
from agents.planners.scp.model import IP, IQ, IV, rot


def test_a_steep_descent_keeps_every_node_upright():
    cfg = ScpConfig()
    leg = np.array([[0.0, 0.0, 30.0], [0.5, 0.0, 5.0]])  # 25 m down, nearly vertical
    X, U = build_guess([leg], [0.0], 0.0, 12, cfg)
    body_z_up = np.array([rot(q)[2, 2] for q in X[:, IQ]])
    assert np.all(body_z_up > 0.0), body_z_up
    # and the guess still gets there, from rest to rest
    np.testing.assert_allclose(X[0, IP], leg[0], atol=1e-9)
    np.testing.assert_allclose(X[-1, IP], leg[-1], atol=1e-6)
    assert np.linalg.norm(X[-1, IV]) < 1e-6
