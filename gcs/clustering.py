"""Grouping pending POIs into clusters and ordering a cluster's visits (pure).

Clusters are the fewest within the size limit, kept compact by a capacitated k-means (a greedy
"oldest POI and its nearest neighbours" leaves far-flung leftovers for the last cluster); the
cluster holding the oldest POI goes first, so no POI waits forever. Clusters too close to be
worked on at once are merged where the size limit allows (`merge_neighbours`). The visiting
order is an open-path travelling-salesman tour from the photographer's position: exact by
enumeration for small clusters, nearest neighbour plus 2-opt beyond that.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Sequence

import numpy as np

_EXACT_TSP_MAX = 7


def compact_clusters(
    ids: Sequence[str], points: np.ndarray, ages: Sequence[float], max_size: int, rounds: int = 10
) -> list[list[str]]:
    """Partition `ids` (positions `points`, (n, 3)) into the fewest clusters of at most `max_size`,
    kept compact: capacitated k-means from farthest-point seeds (the oldest POI seeds first).

    Each round every POI, nearest pairs first, joins the nearest centre with room left; centres
    move to their members' mean. Clusters come oldest member first (so no POI waits forever),
    members oldest first, then by distance to it.
    """
    if max_size < 1:
        raise ValueError("max_size must be >= 1")
    n = len(ids)
    if n == 0:
        return []
    pts = np.asarray(points, float).reshape(n, 3)
    k = -(-n // max_size)
    oldest = min(range(n), key=lambda i: (ages[i], ids[i]))
    seeds = [oldest]
    while len(seeds) < k:
        d = np.min(np.linalg.norm(pts[:, None, :] - pts[seeds][None, :, :], axis=2), axis=1)
        seeds.append(int(max(range(n), key=lambda i: (d[i], -ages[i]))))
    centres = pts[seeds].copy()
    label = np.full(n, -1)
    for _ in range(rounds):
        dist = np.linalg.norm(pts[:, None, :] - centres[None, :, :], axis=2)
        new = np.full(n, -1)
        room = [max_size] * k
        for flat in np.argsort(dist, axis=None, kind="stable"):
            i, j = divmod(int(flat), k)
            if new[i] < 0 and room[j] > 0:
                new[i], room[j] = j, room[j] - 1
        if np.array_equal(new, label):
            break
        label = new
        centres = np.array([pts[label == j].mean(axis=0) if np.any(label == j) else centres[j] for j in range(k)])
    clusters = []
    for j in range(k):
        members = [i for i in range(n) if label[i] == j]
        if not members:
            continue
        first = min(members, key=lambda i: (ages[i], ids[i]))
        members.sort(key=lambda i: (i != first, float(np.linalg.norm(pts[i] - pts[first])), ids[i]))
        clusters.append(members)
    clusters.sort(key=lambda c: (ages[c[0]], ids[c[0]]))
    return [[ids[i] for i in c] for c in clusters]


def path_length(start: np.ndarray, points: np.ndarray, order: Iterable[int]) -> float:
    total, here = 0.0, np.asarray(start, float)
    for i in order:
        total += float(np.linalg.norm(points[i] - here))
        here = points[i]
    return total


def open_tsp_order(start: np.ndarray, points: np.ndarray) -> list[int]:
    """Indices of `points` in the order of the shortest open path starting at `start`."""
    n = len(points)
    if n <= 1:
        return list(range(n))
    if n <= _EXACT_TSP_MAX:
        return list(min(itertools.permutations(range(n)), key=lambda o: path_length(start, points, o)))
    order, here, left = [], np.asarray(start, float), set(range(n))
    while left:
        nxt = min(left, key=lambda i: float(np.linalg.norm(points[i] - here)))
        order.append(nxt)
        left.remove(nxt)
        here = points[nxt]
    improved = True
    while improved:  # 2-opt on the open path: reverse any segment that shortens it
        improved = False
        best = path_length(start, points, order)
        for i in range(n - 1):
            for j in range(i + 1, n):
                cand = order[:i] + order[i : j + 1][::-1] + order[j + 1 :]
                length = path_length(start, points, cand)
                if length < best - 1e-9:
                    order, best, improved = cand, length, True
    return order


def nearest(target: np.ndarray, candidates: dict[str, np.ndarray]) -> str | None:
    """Id of the candidate position nearest `target` (ties by id), None if there are none."""
    if not candidates:
        return None
    return min(candidates, key=lambda k: (float(np.linalg.norm(candidates[k] - target)), k))


def centroid(points: np.ndarray) -> np.ndarray:
    return np.mean(np.asarray(points, float), axis=0) if len(points) else np.zeros(3)


def merge_neighbours(
    clusters: list[list[str]], positions: dict[str, np.ndarray], radius_m: float, max_size: int
) -> list[list[str]]:
    """Merge clusters that come within `radius_m` of each other (two photographers may not work
    that close together, so the second would only wait for the first) while the merged cluster
    has at most `max_size` POIs; nearest pairs first. Order kept: a merged cluster takes the
    earlier one's place, the later one's members after its own."""
    out = [list(c) for c in clusters]

    def gap(a: list[str], b: list[str]) -> float:
        return min(float(np.linalg.norm(np.asarray(positions[i]) - np.asarray(positions[j]))) for i in a for j in b)

    while True:
        pairs = [
            (gap(out[i], out[j]), i, j)
            for i in range(len(out))
            for j in range(i + 1, len(out))
            if len(out[i]) + len(out[j]) <= max_size
        ]
        pairs = [p for p in pairs if p[0] < radius_m]
        if not pairs:
            return out
        _, i, j = min(pairs)
        out[i] += out.pop(j)
