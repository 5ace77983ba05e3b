"""Seeded random POIs on a structure's boxes, for a cluster set the SCP planner was not tuned on (pure).

The planner's node-count rules and tolerances were tuned on the bundled POI sets; a benchmark that
reports only those sets reports its training data. These POIs are placed the way the bundled ones
are (FACTS.md, "Scenarios": every POI lies inside a box, a few metres below its surface): a side
face of a box is drawn with probability proportional to its area (cameras look horizontally, and
the bundled POIs show on side faces), a depth `d` uniformly in `depth_m` (capped by the box's
smallest half extent, so thin boxes such as power-line wires get shallower POIs), and a point
uniformly on that face at least `d` from its edges, pushed `d` into the box. So the POI's
distance to its own box's surface is exactly `d`, through the face it was drawn on.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from protocol.geometry import OrientedBox

DEPTH_M = (1.0, 4.0)  # [m] how far below the surface of its box a POI lies


@dataclass(frozen=True)
class SampledPoi:
    p_W: np.ndarray  # [m] [frame ENU]
    box_index: int  # [-] index into the boxes it was drawn from
    normal_W: np.ndarray  # [-] [frame ENU] outward normal of the face it was drawn on
    depth_m: float  # [m] distance below that face (= below its box's surface)


def sample_box_pois(
    boxes: Sequence[OrientedBox], n: int, rng: np.random.Generator, depth_m: tuple[float, float] = DEPTH_M
) -> list[SampledPoi]:
    """`n` POIs on the side faces of `boxes` (see the module's docstring). Boxes thinner than
    twice the smallest depth cannot hold one and are skipped; none left is a ValueError."""
    lo_m, hi_m = depth_m
    if not 0.0 < lo_m <= hi_m:
        raise ValueError(f"depth_m: need 0 < min <= max, got {depth_m}")
    faces, areas = [], []
    for i, box in enumerate(boxes):
        if np.min(box.half_m) < lo_m:
            continue
        for axis in (0, 1):
            for sign in (-1.0, 1.0):
                faces.append((i, axis, sign))
                areas.append(4.0 * box.half_m[1 - axis] * box.half_m[2])
    if n > 0 and not faces:
        raise ValueError(f"no box is thick enough for a POI {lo_m} m deep")
    out = []
    for _ in range(n):
        i, axis, sign = faces[rng.choice(len(faces), p=np.asarray(areas) / sum(areas))]
        box = boxes[i]
        d = float(rng.uniform(lo_m, min(hi_m, float(np.min(box.half_m)))))
        local = rng.uniform(-(box.half_m - d), box.half_m - d)  # >= d from every face
        local[axis] = sign * (box.half_m[axis] - d)  # exactly d below the drawn face
        n_L = np.zeros(3)
        n_L[axis] = sign
        out.append(SampledPoi(box.to_world(local), i, box.R_LW @ n_L, d))
    return out
