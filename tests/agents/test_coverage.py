"""Coverage geometry by hand: hull, offset ring, survey rings, crossings, arcs per explorer."""

import math
from pathlib import Path

import numpy as np
import pytest

from agents.planners.coverage import (
    CoverageConfig,
    assign_arcs,
    convex_hull_2d,
    coverage_layers,
    first_seen,
    ground_distance,
    offset_ring,
    structure_surface,
    survey_options,
    survey_rings,
)
from protocol.camera import EXPLORER_CAMERA as CAMERA
from protocol.geometry import OrientedBox, link_open

SQUARE = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float)  # ccw


def test_convex_hull_of_a_square_with_an_inner_point():
    hull = convex_hull_2d(np.array([[0, 0], [2, 0], [2, 2], [0, 2], [1, 1]], float))
    assert sorted(map(tuple, hull)) == [(0, 0), (0, 2), (2, 0), (2, 2)]


def test_offset_ring_keeps_the_standoff():
    ring, normals = offset_ring(SQUARE, 5.0, 1.0, 10.0)
    # Distance from each ring point to the square is exactly the standoff.
    d = [np.linalg.norm(np.maximum(np.abs(p - 5.0) - 5.0, 0.0)) for p in ring]
    assert np.allclose(d, 5.0)
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)


def test_one_survey_ring_spans_the_height_from_far_enough_out():
    # tan(half vfov) * fov_use = 0.625. A 62 m structure: from 0.4 of its height (24.8 m) the top is
    # 37.2 m up, spanned from 59.5 m out, hypot 70.2 m: beyond 0.8 * 75 = 60 m. From mid-height
    # (31 m) it is spanned from 31 / 0.625 = 49.6 m, hypot(49.6, 31) = 58.5 m: one ring there.
    cfg = CoverageConfig(fov_use=1.0, range_use=0.8)
    altitudes, standoff = survey_rings(62.0, 0.625, 75.0, cfg)
    assert altitudes.tolist() == [31.0] and standoff == pytest.approx(49.6)
    # A 37 m structure fits from 0.4 of its height: 14.8 m, reach 22.2 m, 35.52 m out (41.4 m away).
    altitudes, standoff = survey_rings(37.0, 0.625, 75.0, cfg)
    assert altitudes.tolist() == [pytest.approx(14.8)] and standoff == pytest.approx(35.52)


def test_a_tall_structure_gets_one_ring_per_band():
    # 100 m: one ring would stand 80 m out or more (94 m to the top, beyond 60 m); of two 50 m bands,
    # rings at 0.4 of each (20 and 70 m) reach 30 m, 48 m out (56.6 m away): fits.
    altitudes, standoff = survey_rings(100.0, 0.625, 75.0, CoverageConfig(fov_use=1.0, range_use=0.8))
    assert altitudes.tolist() == [20.0, 70.0] and standoff == pytest.approx(48.0)


def test_a_low_structure_is_surveyed_from_the_lowest_altitude():
    # 10 m: the middle (5 m) is below 8 m, so the ring flies at 8 m and must span 8 m down: 12.8 m out.
    altitudes, standoff = survey_rings(10.0, 0.625, 75.0, CoverageConfig(fov_use=1.0, min_altitude_m=8.0))
    assert altitudes.tolist() == [8.0] and standoff == pytest.approx(12.8)


def test_ground_distance_goes_round_the_footprint_when_the_line_crosses_it():
    assert ground_distance(np.array([-5.0, 12.0]), np.array([15.0, 12.0]), SQUARE) == pytest.approx(20.0)
    # (-5, 5) -> corner (0, 0) 7.07 m, along the bottom edge 10 m, corner (10, 0) -> (15, 5) 7.07 m.
    d = ground_distance(np.array([-5.0, 5.0]), np.array([15.0, 5.0]), SQUARE)
    assert d == pytest.approx(10.0 + 2 * 5 * math.sqrt(2))


def test_arcs_let_the_far_explorer_bring_its_finds_home_and_face_inward():
    block = OrientedBox.from_size((0, 0, 6), (12, 12, 12))
    antenna = np.array([0.0, -25.0, 5.0])
    # One explorer by the GCS (south), one on the far (north) side. The ring is cut south and north;
    # the far one starts at the north cut, on its own side, and flies its arc back to the GCS end.
    starts = [np.array([0.0, -20.0, 0.0]), np.array([0.0, 30.0, 0.0])]
    layers = [coverage_layers([block], antenna, starts, i, CAMERA, 50.0) for i in range(2)]
    far = layers[1][0].points_W
    assert far[0][1] > 0 and far[-1][1] < 0
    assert len(layers[0]) == len(layers[1]) == 1
    # The two arcs are different halves, with the gap between their ends.
    assert np.sign(layers[0][0].points_W[len(layers[0][0].points_W) // 2][0]) != np.sign(far[len(far) // 2][0])
    ends = [lay[0].points_W[j] for lay in layers for j in (0, -1)]
    assert min(np.linalg.norm(a - b) for a in ends[:2] for b in ends[2:]) >= 2 * 6.0 - 1e-6
    # Inward yaw: the camera faces the block.
    for lay in layers:
        pts, yaws = lay[0].points_W, lay[0].yaws_rad
        to_centre = -pts[:, :2] / np.linalg.norm(pts[:, :2], axis=1)[:, None]
        heading = np.column_stack([np.cos(yaws), np.sin(yaws)])
        assert np.all(np.sum(heading * to_centre, axis=1) > 0.7)


def test_assign_arcs_minimises_total_distance():
    assert assign_arcs([np.array([0.0, 0]), np.array([10.0, 0])], [np.array([9.0, 0]), np.array([1.0, 0])]) == [1, 0]
    with pytest.raises(Exception):
        coverage_layers([OrientedBox.from_size((0, 0, 1), (1, 1, 1))], np.zeros(3), [np.zeros(3)], 3, CAMERA, 50.0)


def test_structure_surface_spreads_points_over_open_faces_only():
    # A 4 m cube on the ground, 2 m spacing: 2 x 2 points on each of its four sides and its top,
    # 0.1 m outside; none on the bottom.
    cube = OrientedBox.from_size((0, 0, 2), (4, 4, 4))
    pts, normals = structure_surface([cube], 2.0)
    assert len(pts) == 20
    top = normals[:, 2] > 0.5
    assert top.sum() == 4 and np.allclose(pts[top, 2], 4.1)
    assert sorted(map(tuple, np.round(pts[top, :2], 6))) == [(-1, -1), (-1, 1), (1, -1), (1, 1)]
    east = normals[:, 0] > 0.5
    assert np.allclose(pts[east, 0], 2.1) and sorted(pts[east, 2]) == [1.0, 1.0, 3.0, 3.0]
    # A second cube on top covers the first one's top face, and has its own.
    lid = OrientedBox.from_size((0, 0, 6), (4, 4, 4))
    pts, normals = structure_surface([cube, lid], 2.0)
    assert len(pts) == 36 and np.all(pts[normals[:, 2] > 0.5, 2] > 8.0)


def test_first_seen_along_a_path():
    cube = OrientedBox.from_size((0, 0, 2), (4, 4, 4))
    pts, normals = structure_surface([cube], 2.0)
    west = normals[:, 0] < -0.5
    # Pose 0 looks away from the cube; pose 1, 20 m west at mid-height, looks at its west face
    # (and, within 75 deg of their normals, nothing else: the north and south faces are seen at
    # 84 deg off, the top at 87); pose 2 looks at the north face from 20 m north.
    path = np.array([[-20.0, 0, 2], [-20.0, 0, 2], [0.0, 20, 2]])
    yaws = np.array([math.pi, 0.0, -math.pi / 2])
    first = first_seen(path, yaws, pts, normals, [cube], CAMERA, 75.0)
    assert np.all(first[west] == 1)
    assert np.all(first[normals[:, 1] > 0.5] == 2)
    assert np.all(first[~west & ~(normals[:, 1] > 0.5)] == 3)  # never
    # A box between pose 1 and the cube hides it.
    wall = OrientedBox.from_size((-10, 0, 2), (1, 30, 10))
    assert np.all(first_seen(path[:2], yaws[:2], pts, normals, [cube, wall], CAMERA, 75.0)[west] == 2)


def test_mbs_survey_starts_by_the_gcs_where_the_structure_is_seen_in_comm():
    # MBS: explorer-1 starts by the GCS, explorer-2 out of comm to the east. Counting ring points
    # evenly, both arcs were flown from the far end back to the GCS, and the GCS heard of nothing
    # until they came back. From the start of the arc nearest the GCS, in comm, the wide camera
    # already sees most of the structure's south side: flown from there, more is heard early.
    from protocol.scenario import load_scenario

    scenario = load_scenario(Path(__file__).parents[2] / "deploy" / "scenarios" / "mbs.json")
    starts = [np.asarray(d.start_W) for d in scenario.drones_of("explorer")]
    boxes, antenna = scenario.structure_boxes(), np.asarray(scenario.antenna_W)
    options = survey_options(boxes, antenna, starts, CAMERA, scenario.comm.d_max_m)
    best = min(options.reports, key=options.cost)
    both_back_to_gcs = [
        c
        for c in options.reports
        if all(np.linalg.norm(options.flown[k, r][0][-1, :2] - antenna[:2]) < 60 for k, r in zip(*c))
    ]
    assert best not in both_back_to_gcs
    assert np.mean(options.reports[best]) < min(np.mean(options.reports[c]) for c in both_back_to_gcs) - 5
    first = coverage_layers(boxes, antenna, starts, 0, CAMERA, scenario.comm.d_max_m)[0].points_W[0]
    assert link_open(first, antenna, boxes, 0.8 * scenario.comm.d_max_m)
