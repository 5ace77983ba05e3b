"""The phase layout: node counts and the PhaseProblem shapes of each phase, by hand-computed values."""

import math

import numpy as np

from agents.planners.scp import PoiRequest, ScpConfig
from agents.planners.scp.guess import path_length_m
from agents.planners.scp.layout import (
    in_cluster_on,
    in_cluster_problem,
    nodes_per_visit,
    rest_after,
    return_end,
    transfer_nodes,
    visit_problem,
    visits_apart,
    warm_up_shapes,
)
from agents.planners.scp.model import IP, IQ, IT, IV, IW, NX
from agents.planners.scp.problem import rest_state
from agents.planners.viewpoints import Viewpoint
from protocol.geometry import OrientedBox

CFG = ScpConfig()  # transfers 12 / 20 (> 60 m or > 2 rad of turns) / 28 (> 90 m); visits 7 / 11 (> 20 m)


def _poi(name: str, view_W: list[float], yaw: float) -> PoiRequest:
    view = np.array(view_W, float)
    return PoiRequest(name, view + [5.0, 0.0, 0.0], Viewpoint(view, yaw, 5.0))


def _straight(length_m: float) -> np.ndarray:
    return np.array([[0.0, 0.0, 10.0], [length_m, 0.0, 10.0]])


def test_a_polyline_length_is_the_sum_of_its_segments():
    assert path_length_m(np.array([[0.0, 0, 0], [3, 4, 0], [3, 4, 12]])) == 17.0  # 5 + 12
    assert path_length_m(np.array([[1.0, 2, 3]])) == 0.0


def test_a_transfer_gets_more_nodes_when_long_or_winding():
    assert transfer_nodes(_straight(50.0), CFG) == 12
    assert transfer_nodes(_straight(70.0), CFG) == 20
    assert transfer_nodes(_straight(100.0), CFG) == 28
    # 30 m with two right angles: pi rad of turns > 2 rad
    square = np.array([[0.0, 0, 5], [10, 0, 5], [10, 10, 5], [0, 10, 5]])
    assert transfer_nodes(square, CFG) == 20
    # one right angle (pi/2 < 2 rad) on 20 m: a plain transfer
    assert transfer_nodes(square[:3], CFG) == 12


def test_phase_two_nodes_follow_its_longest_leg_and_a_transfer_like_leg_splits_it():
    legs = [_straight(15.0), _straight(19.0)]
    assert nodes_per_visit(legs, CFG) == 7 and not visits_apart(legs, CFG)
    legs.append(_straight(25.0))
    assert nodes_per_visit(legs, CFG) == 11 and not visits_apart(legs, CFG)
    legs.append(_straight(61.0))
    assert visits_apart(legs, CFG)


def test_the_visit_and_in_cluster_shapes():
    x0 = rest_state(np.array([0.0, 0.0, 10.0]), 0.0)
    a, b = _poi("a", [10.0, 0.0, 10.0], 0.5), _poi("b", [20.0, 5.0, 12.0], -1.0)
    v = visit_problem("to_cluster", x0, a, 12, CFG, ())
    assert v.n_nodes == 12 and [c.node for c in v.captures] == [11] and v.end_yaw_rad == 0.5
    np.testing.assert_array_equal(v.end.center_W, a.view.p_W)
    np.testing.assert_allclose(v.end.hi, CFG.eps_pos_m / math.sqrt(3.0))  # the eps_pos cube
    p = in_cluster_problem(x0, [a, b], 7, CFG, ())
    assert p.name == "in_cluster" and p.n_nodes == 15  # 1 + 2 * 7
    assert [c.node for c in p.captures] == [7, 14] and [c.poi_id for c in p.captures] == ["a", "b"]
    np.testing.assert_array_equal(p.end.center_W, b.view.p_W)
    assert p.end_yaw_rad == -1.0
    # a refinement to about 22 nodes: (22 - 1) // 2 = 10 intervals per POI, 21 nodes
    r = in_cluster_on(x0, [a, b], 22, CFG, ())
    assert r.n_nodes == 21 and [c.node for c in r.captures] == [10, 20]
    # never fewer than nodes_per_visit + 1 intervals per POI
    assert in_cluster_on(x0, [a, b], 9, CFG, ()).n_nodes == 17  # 1 + 2 * 8


def test_where_the_return_ends():
    here = np.array([0.0, 50.0, 10.0])
    home = np.array([3.0, -2.0, 5.0])
    antenna = np.array([0.0, 0.0, 5.0])
    assert return_end(here, None, None, None, CFG, []) is None
    assert return_end(here, None, antenna, None, CFG, []) is None  # an antenna without d_COMM is none
    region, target = return_end(here, home, None, None, CFG, [])
    np.testing.assert_array_equal(region.center_W, home)
    np.testing.assert_array_equal(target, home)
    # the ball: entered from the vehicle's side (+y), the guess aiming 0.8 d_COMM out that way
    region, target = return_end(here, home, antenna, 10.0, CFG, [])
    np.testing.assert_allclose(target, [0.0, 8.0, 5.0], atol=1e-12)
    np.testing.assert_allclose(region.R[0], [0.0, 1.0, 0.0], atol=1e-12)
    # that aim point next to a box: aim home instead (same ball)
    box = OrientedBox.from_size([0.0, 8.0, 7.0], [2.0, 2.0, 2.0], 0.0)
    region2, target2 = return_end(here, home, antenna, 10.0, CFG, [box])
    np.testing.assert_array_equal(target2, home)
    np.testing.assert_array_equal(region2.center_W, antenna)


def test_the_next_phase_starts_where_this_one_ended_at_rest_and_level():
    x = np.arange(NX, dtype=float) + 1.0
    x[IQ] = [1.0, 0.3, 0.4, 1.0]
    r = rest_after(x)
    np.testing.assert_array_equal(r[IP], [1.0, 2.0, 3.0])
    assert not r[IV].any() and not r[IW].any() and r[IT] == 0.0
    np.testing.assert_allclose(r[IQ], [1 / math.sqrt(2), 0.0, 0.0, 1 / math.sqrt(2)])
    assert x[IT] == 14.0  # the input is left alone


def test_warm_up_covers_every_shape_of_a_three_poi_cluster():
    shapes = warm_up_shapes(CFG, (), 3)
    # phases 1 and 3 at 12, 20, 28 nodes; phase 2 with 1 and 2 POIs at 7 and 11 per leg
    assert len(shapes) == 10
    got = sorted((p.name, p.n_nodes, tuple(c.node for c in p.captures)) for p in shapes)
    assert ("in_cluster", 23, (11, 22)) in got and ("to_cluster", 28, (27,)) in got and ("return", 12, ()) in got
