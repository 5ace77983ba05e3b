"""The Phase-1 reference cases solved by OpenSCvx, when it is installed (`pip install .[openscvx]`).

Without it the SCP benchmark prints OpenSCvx's figures as recorded (RECORDED), and says so: a
constant measured once elsewhere is not a side-by-side comparison. With it, each case of
`tests/agents/scp/data/phase1_cases.json` is posed as FACTS.md records OpenSCvx's run of it: 6-DoF
rigid body, 12 nodes, start hovering at p0, rest at the viewpoint pv, the POI inside the FOV at
the last node (boresight body x, R_SB of FACTS.md), with the vehicle, limits, FOV (40 x 22.5 deg)
and box margin of the ScpConfig our planner solves the case with, and each box kept out of in
continuous time (CTCS) by a log-sum-exp of the six face distances, made conservative by
log(6)/beta. Compute is the wall time of `solve()`, after `initialize()` (JAX compilation, printed
apart). Written against OpenSCvx's symbolic API (0.5.x, January 2026); an error from it is
reported per case, never raised.
"""

from __future__ import annotations

import importlib
import math
import time

import numpy as np

from agents.planners.scp import ScpConfig
from protocol.geometry import rot_z

RECORDED = (
    "OpenSCvx 0.5.2, 12 nodes (FOH): median 0.59-0.67 s per case, 20-22 iterations, t_f 4.0-8.7 s, "
    "after 9-15 s of JIT start-up per problem; measured by the project on this machine class in "
    "December 2026 and recorded in its FACTS.md"
)
NODES = 12  # as OpenSCvx was run for the recorded figures
LSE_BETA = 20.0  # the paper's log-sum-exp sharpness
R_SB = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])  # body -> camera (FACTS.md)


def load_openscvx():
    """(module, version) of OpenSCvx, or (None, why not) when it cannot be imported."""
    try:
        ox = importlib.import_module("openscvx")
    except Exception as exc:  # ImportError, or a broken JAX install underneath: either way not here
        return None, f"{type(exc).__name__}: {exc}"
    try:
        from importlib.metadata import version

        return ox, version("openscvx")
    except Exception:
        return ox, "unknown version"


def solve_case(ox, case: dict, cfg: ScpConfig) -> dict:
    """One Phase-1 case through OpenSCvx with the limits of `cfg` (ours for the same case):
    converged, compute_s (solve only), init_s, iterations, t_f_s."""
    veh = cfg.vehicle
    p0, pv, poi = (np.asarray(case[k], float) for k in ("p0", "pv", "poi"))
    lo = np.minimum(p0, pv) - 40.0
    hi = np.maximum(p0, pv) + 40.0
    lo[2] = 0.0
    position = ox.State("position", shape=(3,))
    position.min, position.max = lo, hi
    position.initial, position.final = p0, pv
    velocity = ox.State("velocity", shape=(3,))
    velocity.min, velocity.max = -cfg.v_max_m_s * np.ones(3), cfg.v_max_m_s * np.ones(3)
    velocity.initial, velocity.final = np.zeros(3), np.zeros(3)
    attitude = ox.State("attitude", shape=(4,))
    attitude.min, attitude.max = -np.ones(4), np.ones(4)
    attitude.initial = np.array([1.0, 0.0, 0.0, 0.0])
    attitude.final = [("free", 1.0), ("free", 0.0), ("free", 0.0), ("free", 0.0)]
    rates = ox.State("angular_velocity", shape=(3,))
    rates.min, rates.max = -np.asarray(cfg.omega_max_rad_s), np.asarray(cfg.omega_max_rad_s)
    rates.initial, rates.final = np.zeros(3), np.zeros(3)
    thrust = ox.Control("thrust_force", shape=(3,))
    thrust.min, thrust.max = np.array([0.0, 0.0, cfg.thrust_min_n]), np.array([0.0, 0.0, cfg.thrust_max_n])
    thrust.guess = np.repeat([[0.0, 0.0, veh.mass_kg * veh.gravity_m_s2]], NODES, axis=0)
    torque = ox.Control("torque", shape=(3,))
    torque.min, torque.max = -np.asarray(cfg.torque_max_n_m), np.asarray(cfg.torque_max_n_m)
    torque.guess = np.zeros((NODES, 3))
    position.guess = np.linspace(p0, pv, NODES)
    states, controls = [position, velocity, attitude, rates], [thrust, torque]

    constraints = []
    for s in states:
        constraints += [ox.ctcs(s <= s.max), ox.ctcs(s.min <= s)]
    for b in case["boxes"]:
        half = np.asarray(b["size"], float) / 2.0 + cfg.margin_m  # our planned clearance too
        local = rot_z(b["yaw"]).T @ (position - np.asarray(b["center"], float))
        faces = [sign * LSE_BETA * local[i] / half[i] for i in range(3) for sign in (1.0, -1.0)]
        constraints.append(ox.ctcs(1.0 + math.log(6.0) / LSE_BETA <= ox.LogSumExp(*faces) / LSE_BETA))
    A_fov = np.diag([1.0 / math.tan(cfg.half_fov_x_rad), 1.0 / math.tan(cfg.half_fov_y_rad), 0.0])
    p_s = R_SB @ ox.spatial.QDCM(attitude).T @ (poi - position)
    constraints.append((ox.linalg.Norm(A_fov @ p_s, ord="inf") <= np.array([0.0, 0.0, 1.0]) @ p_s).at([NODES - 1]))

    J = veh.J
    q = attitude / ox.linalg.Norm(attitude)
    dynamics = {
        "position": velocity,
        "velocity": (1.0 / veh.mass_kg) * ox.spatial.QDCM(q) @ thrust + np.array([0.0, 0.0, -veh.gravity_m_s2]),
        "attitude": 0.5 * ox.spatial.SSMP(rates) @ q,
        "angular_velocity": ox.linalg.Diag(1.0 / J) @ (torque - ox.spatial.SSM(rates) @ ox.linalg.Diag(J) @ rates),
    }
    t_guess = 2.0 * math.sqrt(float(np.linalg.norm(pv - p0)) / 3.0) + 1.0
    problem = ox.Problem(
        dynamics=dynamics,
        states=states,
        controls=controls,
        constraints=constraints,
        N=NODES,
        time=ox.Time(initial=0.0, final=("minimize", t_guess), min=0.0, max=30.0),
    )
    t0 = time.perf_counter()
    problem.initialize()
    init_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    result = problem.solve()
    compute_s = time.perf_counter() - t0
    return {
        "name": case["name"],
        "converged": bool(result.converged),
        "compute_s": compute_s,
        "init_s": init_s,
        "iterations": max(len(getattr(result, "X", [])) - 1, 0),
        "t_f_s": float(result.t_final),
    }


def run_cases(ox, cases: list[dict], cfg: ScpConfig) -> list[dict]:
    """Every case through OpenSCvx; a case it cannot pose or solve gets `error` instead of figures."""
    out = []
    for case in cases:
        try:
            out.append(solve_case(ox, case, cfg))
        except Exception as exc:  # a third-party solver's failure is a result to print, not a crash
            out.append({"name": case["name"], "error": f"{type(exc).__name__}: {exc}"[:200]})
    return out
