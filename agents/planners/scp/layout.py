"""The phase layout of an assignment: how many nodes each phase gets and the `PhaseProblem` it
is posed as (pure).

Phase 1 ("to_cluster") and every single-POI visit fly from rest to rest at a viewpoint, capturing on
the last node; phase 2 ("in_cluster") visits the remaining POIs with a capture node every
`nodes_per_visit` intervals; phase 3 ("return") ends at rest in the d_COMM ball of the antenna or at
home. A transfer gets more nodes for a long or winding guiding path; a phase-2 leg as long or
winding as a long transfer splits phase 2 into one visit per POI.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from agents.planners.scp.api import PoiRequest
from agents.planners.scp.config import ScpConfig
from agents.planners.scp.guess import path_length_m
from agents.planners.scp.model import IQ, IQ_TILT, IT, IV, IW
from agents.planners.scp.problem import Capture, PhaseProblem, Region, ball_region, cube_region, rest_state
from protocol.geometry import OrientedBox, min_signed_distance

Boxes = tuple[OrientedBox, ...]


def transfer_nodes(leg: np.ndarray, cfg: ScpConfig) -> int:
    """Nodes for a transfer phase: more for a long or winding guiding path."""
    d = np.diff(leg, axis=0)
    length = path_length_m(leg)
    u = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
    turn = float(np.sum(np.arccos(np.clip(np.einsum("ij,ij->i", u[:-1], u[1:]), -1.0, 1.0)))) if len(u) > 1 else 0.0
    if length > cfg.very_long_transfer_m:
        return cfg.nodes_transfer_very_long
    long = length > cfg.long_transfer_m or turn > cfg.long_transfer_turn_rad
    return cfg.nodes_transfer_long if long else cfg.nodes_transfer


def visit_problem(name: str, x0: np.ndarray, poi: PoiRequest, n: int, cfg: ScpConfig, boxes: Boxes) -> PhaseProblem:
    """From rest at x0 to rest at the viewpoint of `poi` on n nodes, its capture on the last one
    (phase 1, or one POI of a split phase 2)."""
    view = np.asarray(poi.view.p_W, float)
    cap = Capture(n - 1, poi.poi_id, np.asarray(poi.poi_W, float), view, poi.view.yaw_rad)
    return PhaseProblem(name, n, x0, cube_region(view, cfg.eps_pos_m), (cap,), boxes, poi.view.yaw_rad)


def visits_apart(legs: Sequence[np.ndarray], cfg: ScpConfig) -> bool:
    """Whether phase 2 is flown as one visit per POI: a leg as long or winding as a long transfer
    needs its node count (with the 11 of a long visit, such a leg over the MBS towers diverged)."""
    return any(transfer_nodes(leg, cfg) > cfg.nodes_transfer for leg in legs)


def nodes_per_visit(legs: Sequence[np.ndarray], cfg: ScpConfig) -> int:
    """Node intervals per POI of one phase 2: more when its longest leg is long."""
    longest = max(path_length_m(leg) for leg in legs)
    return cfg.nodes_per_long_visit if longest > cfg.long_visit_m else cfg.nodes_per_visit


def in_cluster_problem(
    x0: np.ndarray, pois: Sequence[PoiRequest], n_per: int, cfg: ScpConfig, boxes: Boxes
) -> PhaseProblem:
    """Phase 2 from rest at x0: a capture every `n_per` intervals, ending at rest on the last."""
    n = 1 + len(pois) * n_per
    caps = tuple(
        Capture((i + 1) * n_per, p.poi_id, np.asarray(p.poi_W, float), np.asarray(p.view.p_W, float), p.view.yaw_rad)
        for i, p in enumerate(pois)
    )
    last = np.asarray(pois[-1].view.p_W, float)
    return PhaseProblem("in_cluster", n, x0, cube_region(last, cfg.eps_pos_m), caps, boxes, pois[-1].view.yaw_rad)


def in_cluster_on(
    x0: np.ndarray, pois: Sequence[PoiRequest], n_total: int, cfg: ScpConfig, boxes: Boxes
) -> PhaseProblem:
    """Phase 2 on about `n_total` nodes (a refinement): the intervals shared evenly by the POIs."""
    return in_cluster_problem(x0, pois, max(cfg.nodes_per_visit + 1, (n_total - 1) // len(pois)), cfg, boxes)


def return_end(
    p_W: np.ndarray,
    home_W: np.ndarray | None,
    antenna_W: np.ndarray | None,
    d_comm_m: float | None,
    cfg: ScpConfig,
    boxes: Sequence[OrientedBox],
) -> tuple[Region, np.ndarray] | None:
    """Where phase 3 from `p_W` ends and where its guiding path aims: the d_COMM ball of the antenna
    when both are given (aiming home when the ball's target is near a box), else home; None when
    there is neither (no phase 3)."""
    if antenna_W is not None and d_comm_m is not None:
        region = ball_region(np.asarray(antenna_W, float), d_comm_m, p_W, cfg.z_min_m)
        if home_W is not None and min_signed_distance(region.target_W, boxes) < cfg.margin_m + 0.5:
            return region, np.asarray(home_W, float)
        return region, region.target_W
    if home_W is None:
        return None
    home = np.asarray(home_W, float)
    return cube_region(home, cfg.eps_pos_m), home


def return_problem(x0: np.ndarray, end: Region, n: int, boxes: Boxes) -> PhaseProblem:
    return PhaseProblem("return", n, x0, end, (), boxes, None)


def rest_after(x_end: np.ndarray) -> np.ndarray:
    """The state the next phase starts from: where this one ended, at rest, level, clock reset."""
    x = np.array(x_end, float)
    x[IV] = 0.0
    x[IW] = 0.0
    x[IQ_TILT] = 0.0
    x[IQ] /= np.linalg.norm(x[IQ])
    x[IT] = 0.0
    return x


def warm_up_shapes(cfg: ScpConfig, boxes: Boxes, max_pois: int) -> list[PhaseProblem]:
    """One problem of every subproblem shape the phases of clusters of up to `max_pois` POIs take
    (their values are placeholders: only the structure is compiled)."""
    x0 = rest_state(np.zeros(3), 0.0)
    region = cube_region(np.zeros(3), cfg.eps_pos_m)
    cap = Capture(0, "", np.zeros(3), np.zeros(3), 0.0)
    shapes = []
    for n in sorted({cfg.nodes_transfer, cfg.nodes_transfer_long, cfg.nodes_transfer_very_long}):
        shapes += [
            PhaseProblem("to_cluster", n, x0, region, (replace(cap, node=n - 1),), boxes),
            PhaseProblem("return", n, x0, region, (), boxes),
        ]
    for k in range(1, max_pois):
        for per in sorted({cfg.nodes_per_visit, cfg.nodes_per_long_visit}):
            caps = tuple(replace(cap, node=(i + 1) * per) for i in range(k))
            shapes.append(PhaseProblem("in_cluster", 1 + k * per, x0, region, caps, boxes))
    return shapes
