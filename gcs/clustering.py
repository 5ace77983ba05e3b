"""Grouping pending POIs into clusters and ordering a cluster's visits (pure).

Clusters are greedy: the oldest pending POI seeds a cluster and takes its nearest pending
neighbours up to the size limit, so each cluster is compact and no POI waits forever. The visiting
order is an open-path travelling-salesman tour from the photographer's position: exact by
enumeration for small clusters, nearest neighbour plus 2-opt beyond that.
"""
from __future__ import annotations

import itertools

from typing import Sequence

import numpy as np

_EXACT_TSP_MAX = 7


def greedy_clusters(ids: Sequence[str], points: np.ndarray, ages: Sequence[float], max_size: int) -> list[list[str]]:
    """Partition `ids` (positions `points`, (n, 3)) into clusters of at most `max_size`.

    `ages` orders the seeds: the smallest value (the earliest detection) seeds first.
    """
    if max_size < 1:
        raise ValueError("max_size must be >= 1")
    remaining = list(range(len(ids)))
    clusters: list[list[str]] = []
    while remaining:
        seed = min(remaining, key=lambda i: (ages[i], ids[i]))
        others = sorted((i for i in remaining if i != seed),
                        key=lambda i: (float(np.linalg.norm(points[i] - points[seed])), ids[i]))
        members = [seed] + others[: max_size - 1]
        clusters.append([ids[i] for i in members])
        remaining = [i for i in remaining if i not in members]
    return clusters


def path_length(start: np.ndarray, points: np.ndarray, order: Sequence[int]) -> float:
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
                cand = order[:i] + order[i:j + 1][::-1] + order[j + 1:]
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



