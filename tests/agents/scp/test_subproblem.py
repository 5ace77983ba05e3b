"""ScpSubproblem.set_phase / update: physical values in, scaled Parameter values out, by hand.

Scales (subproblem.X_SCALE, U_SCALE_FULL): position and velocity 10, quaternion 1, body rate 5,
time 10; thrust 40, moment 1, dilation 10. A scaled value is the physical one over its scale.
"""

import math

import numpy as np
import pytest

from agents.planners.scp.config import ScpConfig
from agents.planners.scp.discretize import NZ, Linearization
from agents.planners.scp.model import IFZ, IM, IP, IQ, IS, IT, IV, IW, NU, NX
from agents.planners.scp.problem import cube_region, rest_state
from agents.planners.scp.subproblem import Dims, PenaltyWeights, ScpSubproblem

N, K = 3, 2
FREE = (IFZ, *range(IM.start, IM.stop), IS)  # no lateral force: f_z, M, s


@pytest.fixture(scope="module")
def sub():
    return ScpSubproblem(Dims(N, 0, 12, (1,), FREE), ScpConfig())


def test_set_phase_scales_the_start_and_places_the_end_and_capture_boxes(sub):
    x0 = rest_state(np.array([10.0, -20.0, 5.0]), 0.0)
    sub.set_phase(
        x0,
        cube_region(np.array([30.0, 0.0, 5.0]), math.sqrt(3.0)),
        np.array([[20.0, 10.0, 5.0]]),
        eps_pos_m=math.sqrt(3.0),
    )
    np.testing.assert_allclose(sub.p_x0.value[IP], [1.0, -2.0, 0.5])  # metres / 10
    np.testing.assert_allclose(sub.p_x0.value[IQ], [1.0, 0.0, 0.0, 0.0])
    # the cube of half size 1 about (30, 0, 5): lo + R c, hi + R c with R = I (metres)
    np.testing.assert_allclose(sub.p_end_lo.value, [29.0, -1.0, 4.0])
    np.testing.assert_allclose(sub.p_end_hi.value, [31.0, 1.0, 6.0])
    # the capture box: viewpoint +- eps / sqrt 3 = +- 1 m, scaled by 10
    np.testing.assert_allclose(sub.p_cap_lo.value, [[1.9, 0.9, 0.4]])
    np.testing.assert_allclose(sub.p_cap_hi.value, [[2.1, 1.1, 0.6]])


def test_update_scales_dynamics_reference_rows_and_weights(sub):
    ones = np.ones((K, NX, NX))
    lin = Linearization(
        A=ones,
        Bm=np.ones((K, NX, NU)),
        Bp=2 * np.ones((K, NX, NU)),
        c=np.full((K, NX), 10.0),
        x_end=None,
        x_sub=None,
        S_sub=None,
        defect=None,
    )
    X = np.zeros((N, NX))
    X[1, IP] = (10.0, 0.0, 5.0)
    X[1, IW] = (5.0, 0.0, 0.0)
    X[:, IT] = (0.0, 1.0, 2.0)
    U = np.zeros((N, NU))
    U[:, IFZ], U[:, IS] = 20.0, 4.0
    G_path = np.zeros((K * 12, NZ))
    G_path[0, IV.start] = 1.0  # row 0 of the path rows: v_x of the node, physical
    G_path[0, NX + IFZ] = 1.0  # and f_z of u_k
    G_fov = np.zeros((4, NX))
    G_fov[0, IW.start] = 1.0
    sub.update(
        lin,
        X,
        U,
        PenaltyWeights(time=0.5, virtual=7.0, slack=9.0),
        path=(G_path, np.arange(K * 12.0)),
        fov=(G_fov, np.ones(4)),
    )
    G = sub.p_dyn.value.reshape(K, NX, -1)  # row (k, i), columns [x (14), u_k free (5), u_k+1 free (5)]
    # A_ij sx_j / sx_i: p from v 10/10, w from p 10/5, p from w 5/10, p from t 10/10
    assert G[0, IP.start, IV.start] == pytest.approx(1.0)
    assert G[0, IW.start, IP.start] == pytest.approx(2.0)
    assert G[0, IP.start, IW.start] == pytest.approx(0.5)
    # Bm (ones) su_j / sx_i: p from f_z 40/10 = 4; Bp (twos): w from s 2 * 10/5 = 4
    assert G[0, IP.start, NX + 0] == pytest.approx(4.0)
    assert G[1, IW.start, NX + len(FREE) + 4] == pytest.approx(4.0)
    np.testing.assert_allclose(sub.p_c.value[0, IW], 2.0)  # 10 / 5
    np.testing.assert_allclose(sub.p_Xr.value[1, IP], [1.0, 0.0, 0.5])
    np.testing.assert_allclose(sub.p_Xr.value[1, IW], [1.0, 0.0, 0.0])
    np.testing.assert_allclose(sub.p_Xr.value[:, IT], [0.0, 0.1, 0.2])
    np.testing.assert_allclose(sub.p_Ur.value[:, 0], 0.5)  # f_z 20 / 40, first free input
    np.testing.assert_allclose(sub.p_Ur.value[:, 4], 0.4)  # s 4 / 10, last free input
    # path rows keep the free columns only, each times its scale: v_x by 10, f_z of u_k by 40
    assert sub.p_gpath.value[0, IV.start] == pytest.approx(10.0)
    assert sub.p_gpath.value[0, NX + 0] == pytest.approx(40.0)
    assert sub.p_gpath.value.shape == (K * 12, NX + 2 * len(FREE))
    np.testing.assert_allclose(sub.p_bpath.value, np.arange(K * 12.0))
    assert sub.p_gfov.value[0, IW.start] == pytest.approx(5.0)
    np.testing.assert_allclose(sub.p_bfov.value, 1.0)
    assert (sub.p_wt.value, sub.p_wvc.value, sub.p_wsl.value) == (0.5, 7.0, 9.0)
