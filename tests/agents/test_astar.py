"""Grid A* and its path: every leg clear of the inflated boxes, even from points next to a face."""

from pathlib import Path

import numpy as np
import pytest

from agents.planners.astar import PathPlanner, VoxelGrid, astar, grid_distance, shortcut
from agents.site import known_boxes
from protocol.geometry import OrientedBox, segment_blocked
from protocol.scenario import load_scenario

SCENARIOS = Path(__file__).parents[2] / "deploy" / "scenarios"
WALL = OrientedBox.from_size((0, 0, 10), (2, 20, 20))  # x in [-1, 1], y in [-10, 10], z up to 20


def test_straight_when_clear():
    pp = PathPlanner([WALL], np.array([-20, -20, 0.0]), np.array([20, 20, 30.0]), margin_m=2.0, resolution_m=1.0)
    path = pp.plan(np.array([-10.0, -15.0, 5.0]), np.array([10.0, -15.0, 5.0]))
    assert len(path) == 2


def test_around_a_wall_every_leg_keeps_the_margin():
    pp = PathPlanner([WALL], np.array([-20, -20, 0.0]), np.array([20, 20, 30.0]), margin_m=2.0, resolution_m=1.0)
    a, b = np.array([-8.0, 0.0, 5.0]), np.array([8.0, 0.0, 5.0])
    path = pp.plan(a, b)
    assert path is not None and len(path) >= 3
    assert np.allclose(path[0], a) and np.allclose(path[-1], b)
    assert not any(segment_blocked(p, q, [WALL], 1.5) for p, q in zip(path[:-1], path[1:]))
    length = sum(np.linalg.norm(q - p) for p, q in zip(path[:-1], path[1:]))
    # Around the end at y = +-12 (10 m + margin) is at least 2 sqrt(8^2 + 12^2) = 28.8 m; a decimated
    # path stays near that, nowhere near a staircase of cells.
    assert 28.8 <= length < 36.0


def test_endpoints_next_to_a_face_connect_without_cutting_the_corner():
    # The MBS case that once flew into a tower: two viewpoints 2.5 m off two faces of one corner.
    s = load_scenario(SCENARIOS / "mbs.json")
    boxes = known_boxes(s)
    lo, hi = np.asarray(s.workspace_min_W) - 25.0, np.asarray(s.workspace_max_W) + 25.0
    lo[2] = 0.0
    pp = PathPlanner(boxes, lo, hi, margin_m=2.0, resolution_m=2.0)
    a, b = np.array([29.38, 7.74, 34.59]), np.array([28.0, -5.0, 34.0])
    assert segment_blocked(a, b, boxes, 0.0)  # the straight line goes through the tower
    path = pp.plan(a, b)
    assert path is not None and len(path) > 2
    assert not any(segment_blocked(p, q, boxes, 1.5) for p, q in zip(path[:-1], path[1:]))


def test_astar_finds_the_shortest_cell_path_and_none_when_walled_in():
    grid = VoxelGrid(np.zeros(3), 1.0, np.zeros((5, 5, 1), bool))
    grid.occupied[2, 0:4, 0] = True  # a wall with a gap at y = 4
    cells = astar(grid, (0, 0, 0), (4, 0, 0))
    assert cells[0] == (0, 0, 0) and cells[-1] == (4, 0, 0)
    assert all(not grid.occupied[c] for c in cells)
    assert (2, 4, 0) in cells
    grid.occupied[2, 4, 0] = True
    assert astar(grid, (0, 0, 0), (4, 0, 0)) is None


def test_shortcut_keeps_only_needed_corners():
    pts = [np.array([x, 0.0, 0.0]) for x in range(6)]
    assert len(shortcut(pts, [], 1.0)) == 2


def test_grid_distance_is_the_free_space_cell_path_length():
    # offsets (3, 2, 1): one space diagonal, one face diagonal, one straight step
    assert grid_distance((0, 0, 0), (3, -2, 1)) == pytest.approx(3**0.5 + 2**0.5 + 1.0)
    assert grid_distance((5, 5, 5), (5, 5, 5)) == 0.0
    assert grid_distance((0, 0, 0), (0, 4, 0)) == pytest.approx(4.0)
    grid = VoxelGrid(np.zeros(3), 1.0, np.zeros((6, 6, 6), bool))
    cells = astar(grid, (0, 0, 0), (5, 3, 1))
    steps = sum(np.linalg.norm(np.subtract(b, a)) for a, b in zip(cells[:-1], cells[1:]))
    assert steps == pytest.approx(grid_distance((0, 0, 0), (5, 3, 1)))


def test_astar_is_still_shortest_round_a_wall():
    # a wall at x = 3 with a gap at y = 6: the path must pass (3, 6); each half, (3, 6) in x and y,
    # is 3 diagonal and 3 straight steps, so 6 sqrt 2 + 6 in all, nothing shorter
    grid = VoxelGrid(np.zeros(3), 1.0, np.zeros((7, 7, 1), bool))
    grid.occupied[3, 0:6, 0] = True
    cells = astar(grid, (0, 0, 0), (6, 0, 0))
    steps = sum(np.linalg.norm(np.subtract(b, a)) for a, b in zip(cells[:-1], cells[1:]))
    assert (3, 6, 0) in cells
    assert steps == pytest.approx(6 * 2**0.5 + 6.0)
