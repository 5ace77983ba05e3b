"""What one phase asks for: nodes, boundary states, captures and their FOV, the terminal region,
the obstacles; plus the vectorised geometry the constraints are linearised with (pure).

A phase runs over normalised time tau in [0, 1] on `n_nodes` nodes. It starts from a state at rest
and ends at rest (v = 0, w = 0, level: q_x = q_y = 0, hover thrust, zero moment) with the position
inside a terminal region: a box |R (p - c)| <= h in a rotated frame, which is the eps_pos cube of
a viewpoint or a box inscribed in the d_COMM return ball. At each capture node the position lies in
the cube of half-side eps_pos / sqrt(3) around the viewpoint (so within eps_pos), every velocity
component within eps_vel / sqrt(3) (so the speed within eps_vel), and the POI inside the camera's
rectangular field of view, constraint (9) of the paper:

    || A_LOS C(q_S->W)^T (r - p) ||_inf <= c_LOS^T C(q_S->W)^T (r - p),

i.e. with r_S = R_BS C(q)^T (r - p): |x_S| <= tan(a_x) z_S and |y_S| <= tan(a_y) z_S, four smooth
rows linearised in (p, q) about the reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from agents.planners.scp.model import IP, IQ, IT, NX, rot, rot_t_times
from protocol.camera import R_BS
from protocol.geometry import OrientedBox, quat_from_yaw


@dataclass(frozen=True)
class Capture:
    """A photograph to take at a node: the POI, and the viewpoint the capture must lie near."""

    node: int  # [-] node index within the phase
    poi_id: str
    poi_W: np.ndarray  # [m] [frame ENU] the POI
    view_W: np.ndarray  # [m] [frame ENU] its viewpoint
    yaw_rad: float  # [rad] heading that points the camera at the POI from the viewpoint


@dataclass(frozen=True)
class Region:
    """Terminal set {p : lo <= R (p - c) <= hi} (rows of R are unit vectors)."""

    center_W: np.ndarray  # [m]
    R: np.ndarray  # (3, 3) [-]
    lo: np.ndarray  # (3,) [m]
    hi: np.ndarray  # (3,) [m]
    target_W: np.ndarray  # [m] where an initial guess should end

    def contains(self, p_W: np.ndarray, tol: float = 1e-6) -> bool:
        d = self.R @ (np.asarray(p_W, float) - self.center_W)
        return bool(np.all(d >= self.lo - tol) and np.all(d <= self.hi + tol))


def cube_region(center_W: np.ndarray, radius_m: float) -> Region:
    """The axis-aligned cube inscribed in the ball of `radius_m` about `center_W`."""
    h = radius_m / math.sqrt(3.0)
    c = np.asarray(center_W, float)
    return Region(c, np.eye(3), -np.full(3, h), np.full(3, h), c.copy())


def ball_region(
    center_W: np.ndarray, radius_m: float, towards_W: np.ndarray, z_min_m: float, along: float = 0.9
) -> Region:
    """A box inscribed in the ball of `radius_m` about `center_W`, long (along * radius) in the
    direction of `towards_W` (where the vehicle comes from, horizontally) and narrow across it, so
    the phase can end on the near side of the ball; the guess ends 0.8 radius out that way."""
    c = np.asarray(center_W, float)
    d = np.asarray(towards_W, float) - c
    d[2] = 0.0
    n = d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-6 else np.array([1.0, 0.0, 0.0])
    e2 = np.array([0.0, 0.0, 1.0])
    e1 = np.cross(e2, n)
    a = along * radius_m
    b = math.sqrt((radius_m**2 - a**2) / 2.0)
    R = np.stack([n, e1, e2])
    target = c + 0.8 * radius_m * n
    target[2] = max(target[2], z_min_m)
    return Region(c, R, np.array([-b, -b, -b]), np.array([a, b, b]), target)


@dataclass(frozen=True)
class KeepOut:
    """Another drone's flight that this phase keeps `radius_m` from at every instant: at
    `p_W[k]` at phase time `t_s[k]` (0 = the phase's start), linear in between, holding still
    before the first and after the last point."""

    t_s: np.ndarray  # (M,) [s] increasing
    p_W: np.ndarray  # (M, 3) [m] [frame ENU]
    radius_m: float  # [m] centre to centre

    def at(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position (..., 3) and velocity (..., 3) at the phase times `t_s` (...)."""
        t = np.asarray(t_s, float)
        if len(self.t_s) < 2:
            shape = (*t.shape, 3)
            return np.broadcast_to(self.p_W[0], shape).copy(), np.zeros(shape)
        flat = t.reshape(-1)
        k = np.clip(np.searchsorted(self.t_s, flat, side="right") - 1, 0, len(self.t_s) - 2)
        span = self.t_s[k + 1] - self.t_s[k]
        f = np.clip((flat - self.t_s[k]) / span, 0.0, 1.0)[:, None]
        p = self.p_W[k] * (1.0 - f) + self.p_W[k + 1] * f
        inside = ((flat >= self.t_s[0]) & (flat < self.t_s[-1]))[:, None]  # (moving on from the first point)
        v = np.where(inside, (self.p_W[k + 1] - self.p_W[k]) / span[:, None], 0.0)
        return p.reshape((*t.shape, 3)), v.reshape((*t.shape, 3))

    def shifted(self, dt_s: float) -> KeepOut:
        """The same flight on a clock `dt_s` later (for a phase starting `dt_s` after this one)."""
        return KeepOut(self.t_s - dt_s, self.p_W, self.radius_m)


def keepouts_of(paths, start_t_s: float, radius_m: float) -> tuple[KeepOut, ...]:
    """Other drones' flights (protocol.messages.PlannedPath, on sim time) as keep-outs on the
    clock of a plan that starts at sim time `start_t_s`."""
    out = []
    for path in paths:
        pts = np.asarray(path.points_W, float).reshape(-1, 3)
        if len(pts):
            t = path.t0_s - start_t_s + path.dt_s * np.arange(len(pts))
            out.append(KeepOut(t, pts, float(radius_m)))
    return tuple(out)


@dataclass(frozen=True)
class PhaseProblem:
    """One phase: start at rest at x0, end at rest in `end`, take `captures` on the way."""

    name: str  # "to_cluster", "in_cluster" or "return"
    n_nodes: int
    x0: np.ndarray  # (14,) start state (t = 0)
    end: Region
    captures: tuple[Capture, ...] = ()
    boxes: tuple[OrientedBox, ...] = ()
    end_yaw_rad: float | None = None  # [rad] heading the guess should end with (None: keep)
    keepouts: tuple[KeepOut, ...] = ()  # other drones' flights, on this phase's clock

    @property
    def key(self) -> tuple[int, int, tuple[int, ...], int]:
        """What fixes the convex subproblem's structure."""
        return (self.n_nodes, len(self.boxes), tuple(c.node for c in self.captures), len(self.keepouts))


def rest_state(p_W: np.ndarray, yaw_rad: float, t_s: float = 0.0) -> np.ndarray:
    x = np.zeros(NX)
    x[IP] = p_W
    x[IQ] = quat_from_yaw(yaw_rad)
    x[IT] = t_s
    return x


# ---- obstacles -----------------------------------------------------------------------------


@dataclass(frozen=True)
class BoxSet:
    """Boxes as stacked arrays for vectorised nearest-point queries."""

    center: np.ndarray  # (B, 3)
    R: np.ndarray  # (B, 3, 3) box-local -> world
    half: np.ndarray  # (B, 3)
    boxes: tuple[OrientedBox, ...] = field(default=())

    @staticmethod
    def of(boxes: tuple[OrientedBox, ...] | list[OrientedBox]) -> BoxSet:
        boxes = tuple(boxes)
        if not boxes:
            return BoxSet(np.zeros((0, 3)), np.zeros((0, 3, 3)), np.zeros((0, 3)), ())
        return BoxSet(
            np.stack([b.center_W for b in boxes]),
            np.stack([b.R_LW for b in boxes]),
            np.stack([b.half_m for b in boxes]),
            boxes,
        )

    def __len__(self) -> int:
        return len(self.center)

    def nearest(self, P_W: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For points (..., 3): signed distance (..., B), nearest surface point (..., B, 3) and the
        outward unit normal there (..., B, 3). The plane through that point with that normal
        supports the box, so n . (p - c) >= m keeps p at least m from the box."""
        P = np.asarray(P_W, float)[..., None, :]  # (..., 1, 3)
        local = np.einsum("...bi,bij->...bj", P - self.center, self.R)  # R^T (p - c)
        q = np.abs(local) - self.half
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
        inside = np.minimum(q.max(-1), 0.0)
        dist = outside + inside
        clamped = np.clip(local, -self.half, self.half)
        n_out = local - clamped
        norm = np.linalg.norm(n_out, axis=-1, keepdims=True)
        # inside (or on the surface): push out through the nearest face
        axis = np.argmax(q, -1)
        face_n = np.zeros_like(local)
        np.put_along_axis(face_n, axis[..., None], np.sign(np.take_along_axis(local, axis[..., None], -1)) + 0.0, -1)
        face_n[face_n == 0] = 0.0
        is_out = norm[..., 0] > 1e-9
        n_L = np.where(is_out[..., None], n_out / np.maximum(norm, 1e-12), face_n)
        surf = np.where(is_out[..., None], clamped, local + n_L * (-q.max(-1, keepdims=True)))
        n_W = np.einsum("bij,...bj->...bi", self.R, n_L)
        c_W = np.einsum("bij,...bj->...bi", self.R, surf) + self.center
        return dist, c_W, n_W


def prune_boxes(boxes: list[OrientedBox]) -> list[OrientedBox]:
    """Drop boxes that lie inside another one (duplicates and nested hulls add no constraint)."""
    keep: list[OrientedBox] = []
    for i, b in enumerate(boxes):
        corners = b.corners_W()
        inside_other = False
        for j, o in enumerate(boxes):
            if i == j or not np.all(o.contains(corners, 1e-6)):
                continue
            # identical boxes: keep the first of them
            if np.all(b.contains(o.corners_W(), 1e-6)) and j > i:
                continue
            inside_other = True
            break
        if not inside_other:
            keep.append(b)
    return keep


# ---- field of view ---------------------------------------------------------------------------


def fov_rows(
    p_W: np.ndarray, q: np.ndarray, poi_W: np.ndarray, tan_x: float, tan_y: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The four FOV functions g(p, q) <= 0 (4,), and their Jacobians d g/dp (4, 3), d g/dq (4, 4):
    g = [x_S - tx z_S, -x_S - tx z_S, y_S - ty z_S, -y_S - ty z_S] with r_S = R_BS C(q)^T (r - p)."""
    d = np.asarray(poi_W, float) - np.asarray(p_W, float)
    rb, drb_dq = rot_t_times(q, d)  # C^T d, d(C^T d)/dq
    C = quat_to_rot_T(q)  # C^T
    r_S = R_BS @ rb
    dS_dq = R_BS @ drb_dq
    dS_dp = -R_BS @ C
    L = np.array([[1.0, 0.0, -tan_x], [-1.0, 0.0, -tan_x], [0.0, 1.0, -tan_y], [0.0, -1.0, -tan_y]])
    return L @ r_S, L @ dS_dp, L @ dS_dq


def quat_to_rot_T(q: np.ndarray) -> np.ndarray:
    """C(q)^T: world -> body."""
    return rot(np.asarray(q, float)).T


def fov_violation_rad(p_W: np.ndarray, q: np.ndarray, poi_W: np.ndarray, half_x_rad: float, half_y_rad: float) -> float:
    """How far [rad] the POI lies outside the rectangular FOV (0 inside; pi when behind)."""
    qn = np.asarray(q, float) / np.linalg.norm(q)
    r_S = R_BS @ (quat_to_rot_T(qn) @ (np.asarray(poi_W, float) - np.asarray(p_W, float)))
    if r_S[2] <= 0.0:
        return math.pi
    ax = math.atan2(abs(r_S[0]), r_S[2])
    ay = math.atan2(abs(r_S[1]), r_S[2])
    return max(0.0, ax - half_x_rad, ay - half_y_rad)
