"""Which POIs go out together, and to whom: the GCS's assignment rules, as pure functions.

`GcsCore` gathers the registry's pending POIs and free photographers, asks `batch_due` whether to
send now and `plan_batch` what to send, and keeps the books (records, events, messages) itself.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from gcs.clustering import centroid, compact_clusters, merge_neighbours, nearest, open_tsp_order
from gcs.records import AssignmentRecord, GcsConfig, PoiRecord


def busy_points(pois: Mapping[str, PoiRecord], assignments: Mapping[str, AssignmentRecord]) -> list[np.ndarray]:
    """Where photographers work now: every POI of a sent or active assignment."""
    return [
        np.asarray(pois[pid].p_W)
        for a in assignments.values()
        if a.state in ("sent", "active")
        for pid in a.poi_ids
        if pid in pois
    ]


def too_close(members: list[PoiRecord], busy: list[np.ndarray], radius_m: float) -> bool:
    """Whether any POI of a candidate cluster lies within `radius_m` of a POI that another
    photographer is working on (their viewpoints would be within metres)."""
    return any(float(np.linalg.norm(np.asarray(m.p_W) - b)) < radius_m for m in members for b in busy)


def batch_due(pending: list[PoiRecord], now_s: float, cfg: GcsConfig, exploration_done: bool) -> bool:
    """Whether the pending POIs go out now."""
    # A full cluster, or any number once exploration is done or the oldest pending POI has waited
    # `max_wait_s` (no photographer should idle while POIs wait for company that may not come).
    oldest = min(p.detected_s for p in pending)
    patient = now_s - oldest < cfg.max_wait_s
    threshold = cfg.cluster_size if patient and not exploration_done else 1
    if len(pending) < threshold:
        return False
    # Explorers report in bursts (one coming back into comm, then the other): wait for the rest
    # of a burst so the batch is clustered whole, but not for long.
    newest_s = max(p.registered_s for p in pending)
    first_s = min(p.registered_s for p in pending)
    return not (now_s - newest_s < cfg.batch_settle_s and now_s - first_s < cfg.batch_settle_max_s)


def batch_cluster_size(n_pending: int, n_photographers: int, cfg: GcsConfig) -> int:
    """N_C, or more (up to `max_cluster_size`) when a batch has more POIs than N_C per
    photographer in comm: one trip each beats a second round for some (the paper's N_C is a
    minimum). Busy ones count: they are free again before long, and smaller clusters stay compact."""
    share = -(-n_pending // max(n_photographers, 1))
    return min(max(cfg.cluster_size, share), cfg.max_cluster_size)


def plan_batch(
    pending: list[PoiRecord],
    busy: list[np.ndarray],
    free: dict[str, np.ndarray],
    n_photographers: int,
    cfg: GcsConfig,
) -> list[tuple[str, list[PoiRecord]]]:
    """(photographer, its POIs in visiting order) for each cluster of the batch that goes out now.

    `free` maps each available photographer to where it is; `n_photographers` counts those in comm."""
    clusters = compact_clusters(
        [p.poi_id for p in pending],
        np.array([p.p_W for p in pending]),
        [p.detected_s for p in pending],
        batch_cluster_size(len(pending), n_photographers, cfg),
    )
    clusters = merge_neighbours(
        clusters, {p.poi_id: np.asarray(p.p_W) for p in pending}, cfg.exclusion_radius_m, cfg.max_cluster_size
    )
    by_id = {p.poi_id: p for p in pending}
    free = dict(free)
    busy = list(busy)
    out = []
    # Once enough are pending, every cluster of the batch goes out (a partial one too) while
    # photographers are free: an idle photographer is the costliest thing in the mission.
    for cluster in clusters:
        if not free:
            break
        members = [by_id[i] for i in cluster]
        if too_close(members, busy, cfg.exclusion_radius_m):
            continue  # another photographer works there now: this cluster waits its turn
        drone_id = nearest(centroid(np.array([m.p_W for m in members])), free)
        assert drone_id is not None  # `free` is not empty
        start = free.pop(drone_id)
        order = open_tsp_order(start, np.array([m.p_W for m in members]))
        out.append((drone_id, [members[i] for i in order]))
        busy += [np.asarray(m.p_W) for m in members]
    return out
