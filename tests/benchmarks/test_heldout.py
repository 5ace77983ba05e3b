"""benchmarks.heldout and the held-out clusters of scp_bench: seeded, reproducible, POIs inside a
box at the stated depth below its surface, every cluster non-empty."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.heldout import sample_box_pois
from protocol.geometry import OrientedBox

BOXES = [
    OrientedBox.from_size((0.0, 0.0, 20.0), (12.0, 16.0, 40.0), 0.3, "tower"),
    OrientedBox.from_size((30.0, 0.0, 22.0), (40.0, 14.0, 4.0), 0.0, "wire"),
]  # 2 m half height


def test_same_seed_same_pois_other_seed_other_pois():
    a = sample_box_pois(BOXES, 20, np.random.default_rng(7))
    b = sample_box_pois(BOXES, 20, np.random.default_rng(7))
    c = sample_box_pois(BOXES, 20, np.random.default_rng(8))
    assert all(np.array_equal(x.p_W, y.p_W) for x, y in zip(a, b))
    assert not all(np.array_equal(x.p_W, y.p_W) for x, y in zip(a, c))


def test_every_poi_lies_inside_its_box_1_to_4_m_below_the_surface_of_the_face_it_was_drawn_on():
    pois = sample_box_pois(BOXES, 400, np.random.default_rng(1))
    assert len(pois) == 400
    for q in pois:
        box = BOXES[q.box_index]
        assert box.contains(q.p_W)
        assert 1.0 <= q.depth_m <= 4.0
        assert box.signed_distance(q.p_W) == pytest.approx(-q.depth_m, abs=1e-9)
        face_point = q.p_W + q.depth_m * q.normal_W  # back up the normal onto the face
        assert box.signed_distance(face_point) == pytest.approx(0.0, abs=1e-9)
        assert abs(q.normal_W[2]) < 1e-12  # a side face
    wire = [q for q in pois if q.box_index == 1]
    assert wire and max(q.depth_m for q in wire) <= 2.0  # no deeper than half the wire box is thick
    assert {q.box_index for q in pois} == {0, 1}


def test_a_box_too_thin_for_the_depth_is_skipped_and_none_left_is_an_error():
    thin = OrientedBox.from_size((0.0, 0.0, 5.0), (10.0, 10.0, 1.5), 0.0)  # 0.75 m half height < 1 m
    pois = sample_box_pois([thin, BOXES[0]], 30, np.random.default_rng(3))
    assert {q.box_index for q in pois} == {1}
    with pytest.raises(ValueError, match="no box is thick enough"):
        sample_box_pois([thin], 1, np.random.default_rng(3))
    with pytest.raises(ValueError, match="depth_m"):
        sample_box_pois(BOXES, 1, np.random.default_rng(3), depth_m=(3.0, 1.0))


@pytest.mark.parametrize("scenario_name", ["mbs", "powerline"])
def test_heldout_clusters_of_the_bundled_structures_are_seeded_non_empty_and_drawn_from_the_structure(scenario_name):
    from benchmarks.scp_bench import clusters_from, heldout_scene, load

    sc = load(scenario_name)
    scene = heldout_scene(sc, 12, seed=12)
    again = heldout_scene(sc, 12, seed=12)
    assert [tuple(p.p_W) for p in scene.pois] == [tuple(p.p_W) for p in again.pois]
    bundled = {tuple(p) for ps in sc.poi_sets.values() for p in ps}
    assert not bundled & {tuple(p.p_W) for p in scene.pois}  # held out: none of the tuned POIs
    for p in scene.pois:
        depths = [-float(b.signed_distance(p.p_W)) for b in sc.structure_boxes()]
        assert any(1.0 - 1e-9 <= d <= 4.0 + 1e-9 for d in depths), depths  # 1-4 m inside one of them
        assert p.face is not None  # the world sees it through a face
    clusters, no_view = clusters_from(sc, scene, f"{scenario_name}/heldout")
    assert clusters and all(c["pois"] for c in clusters)
    assert sum(len(c["pois"]) for c in clusters) + no_view == 12
    assert max(len(c["pois"]) for c in clusters) <= 3
