"""Clustering, TSP order and nearest choice on hand-made cases."""

import numpy as np

from gcs.clustering import compact_clusters, merge_neighbours, nearest, open_tsp_order, path_length


def test_compact_clusters_group_neighbours_oldest_first():
    ids = ["a", "b", "c", "d", "e", "f"]
    # Two tight groups far apart; "d" (group 2) is the oldest, so group 2 comes first.
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [100, 0, 0], [101, 0, 0], [100, 1, 0]], float)
    ages = [5, 6, 7, 1, 8, 9]
    assert compact_clusters(ids, pts, ages, 3) == [["d", "e", "f"], ["a", "b", "c"]]


def test_compact_clusters_respect_the_size_bound():
    ids = [f"p{i}" for i in range(7)]
    pts = np.array([[i, 0, 0] for i in range(7)], float)
    clusters = compact_clusters(ids, pts, list(range(7)), 3)
    # Seven on a line, at most three each: three runs of neighbours, p0's first.
    assert clusters == [["p0", "p1"], ["p2", "p3", "p4"], ["p5", "p6"]]
    assert sorted(sum(clusters, [])) == sorted(ids)


def test_compact_clusters_leave_no_far_flung_leftover():
    # Six on a line 10 m apart, at most three each; the oldest (x = 20) is at the end of the west
    # three. Oldest-and-nearest would take x = 10 and 30 and leave [0, 40, 50] (50 m wide); the
    # k-means rounds split the line in halves.
    ids = ["a", "b", "c", "d", "e", "f"]
    pts = np.array([[10.0 * i, 0, 0] for i in range(6)])
    ages = [5, 6, 1, 7, 8, 9]
    assert compact_clusters(ids, pts, ages, 3) == [["c", "b", "a"], ["d", "e", "f"]]


def test_open_tsp_from_the_start():
    # On a line, starting at the left end, the shortest open path visits left to right.
    pts = np.array([[3, 0, 0], [1, 0, 0], [2, 0, 0]], float)
    order = open_tsp_order(np.array([0.0, 0, 0]), pts)
    assert order == [1, 2, 0]
    assert path_length(np.zeros(3), pts, order) == 3.0
    # Starting at the right end reverses it.
    assert open_tsp_order(np.array([4.0, 0, 0]), pts) == [0, 2, 1]


def test_open_tsp_square_picks_a_perimeter_walk():
    pts = np.array([[0, 0, 0], [10, 10, 0], [10, 0, 0], [0, 10, 0]], float)
    order = open_tsp_order(np.array([-1.0, 0, 0]), pts)
    assert path_length(np.array([-1.0, 0, 0]), pts, order) == 31.0  # 1 + 10 + 10 + 10
    assert order[0] == 0


def test_open_tsp_large_cluster_uses_2opt_and_is_a_permutation():
    rng = np.random.default_rng(1)
    pts = rng.uniform(0, 50, (12, 3))
    order = open_tsp_order(np.zeros(3), pts)
    assert sorted(order) == list(range(12))
    # No worse than visiting in index order.
    assert path_length(np.zeros(3), pts, order) <= path_length(np.zeros(3), pts, list(range(12)))


def test_nearest_breaks_ties_by_id():
    cands = {"photographer-2": np.array([1.0, 0, 0]), "photographer-1": np.array([-1.0, 0, 0])}
    assert nearest(np.zeros(3), cands) == "photographer-1"
    assert nearest(np.zeros(3), {}) is None


def test_clusters_too_close_to_work_at_once_are_merged_within_the_size_limit():
    pos = {
        "a": np.array([0.0, 0, 0]),
        "b": np.array([4.0, 0, 0]),
        "c": np.array([10.0, 0, 0]),
        "d": np.array([14.0, 0, 0]),
        "e": np.array([40.0, 0, 0]),
    }
    # {a, b} and {c, d} are 6 m apart (b to c): within 7 m, merged; {e} is 26 m from d.
    assert merge_neighbours([["a", "b"], ["e"], ["c", "d"]], pos, 7.0, 4) == [["a", "b", "c", "d"], ["e"]]
    # 5 m radius: 6 m apart is far enough, nothing merges.
    assert merge_neighbours([["a", "b"], ["c", "d"]], pos, 5.0, 4) == [["a", "b"], ["c", "d"]]
    # At most 3 per cluster: {a, b} + {c, d} would be 4; {c, d} + {e} are too far apart.
    assert merge_neighbours([["a", "b"], ["c", "d"], ["e"]], pos, 7.0, 3) == [["a", "b"], ["c", "d"], ["e"]]
    # Nearest pair first: {c} is 6 m from {b} and 4 m from {d}; with room for two, c joins d.
    assert merge_neighbours([["b"], ["c"], ["d"]], pos, 7.0, 2) == [["b"], ["c", "d"]]
