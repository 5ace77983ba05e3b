"""Coverage geometry by hand: hull, offset ring, layers, arcs per explorer."""
import numpy as np
import pytest

from agents.planners.coverage import (CoverageConfig, assign_arcs, convex_hull_2d, coverage_layers,
                                      layer_altitudes, offset_ring)
from protocol.geometry import OrientedBox


def test_convex_hull_of_a_square_with_an_inner_point():
    hull = convex_hull_2d(np.array([[0, 0], [2, 0], [2, 2], [0, 2], [1, 1]], float))
    assert sorted(map(tuple, hull)) == [(0, 0), (0, 2), (2, 0), (2, 2)]


def test_offset_ring_keeps_the_standoff():
    square = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float)
    ring, normals = offset_ring(square, 5.0, 1.0, 10.0)
    # Distance from each ring point to the square is exactly the standoff.
    d = [np.linalg.norm(np.maximum(np.abs(p - 5.0) - 5.0, 0.0)) for p in ring]
    assert np.allclose(d, 5.0)
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)


def test_layers_even_count_from_low_to_above_the_top():
    alts = layer_altitudes(12.0, CoverageConfig(lowest_layer_m=4.0, above_top_m=3.0, layer_spacing_m=20.0))
    assert alts.tolist() == [4.0, 15.0]
    alts = layer_altitudes(62.0, CoverageConfig(layer_spacing_m=20.0))
    assert len(alts) % 2 == 0 and alts[0] == 8.0 and alts[-1] == 65.0
    assert np.max(np.diff(alts)) <= 20.0


def test_arcs_go_to_the_nearest_explorer_and_stay_apart():
    block = OrientedBox.from_size((0, 0, 6), (12, 12, 12))
    antenna = np.array([0.0, -25.0, 5.0])
    # Two explorers, one west and one east of the GCS: each gets the arc on its own side.
    starts = [np.array([30.0, -20.0, 0.0]), np.array([-30.0, -20.0, 0.0])]
    first = [coverage_layers([block], antenna, starts, i)[0].points_W[0] for i in range(2)]
    assert np.linalg.norm(first[0][:2] - starts[0][:2]) < np.linalg.norm(first[1][:2] - starts[0][:2])
    assert np.linalg.norm(first[0] - first[1]) >= 2 * 6.0 - 1e-6  # the gap at each arc end
    # Inward yaw: the camera faces the block.
    layer = coverage_layers([block], antenna, starts, 0)[0]
    to_centre = -layer.points_W[:, :2] / np.linalg.norm(layer.points_W[:, :2], axis=1)[:, None]
    heading = np.column_stack([np.cos(layer.yaws_rad), np.sin(layer.yaws_rad)])
    assert np.all(np.sum(heading * to_centre, axis=1) > 0.7)


def test_assign_arcs_minimises_total_distance():
    assert assign_arcs([np.array([0.0, 0]), np.array([10.0, 0])], [np.array([9.0, 0]), np.array([1.0, 0])]) == [1, 0]
    with pytest.raises(Exception):
        coverage_layers([OrientedBox.from_size((0, 0, 1), (1, 1, 1))], np.zeros(3), [np.zeros(3)], 3)
