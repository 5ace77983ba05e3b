"""The five Phase-1 reference cases (tests/agents/scp/data/phase1_cases.json) for scp_bench:
our planner on each, and OpenSCvx beside it when it is installed (else its recorded figures,
said to be recorded)."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from agents.planners.scp import PoiRequest, ScpConfig, ScpPlanner
from agents.planners.viewpoints import Viewpoint
from benchmarks import openscvx_phase1
from deploy.stats import median
from protocol.geometry import OrientedBox

CASES = Path(__file__).resolve().parents[1] / "tests" / "agents" / "scp" / "data" / "phase1_cases.json"


def run_phase1(cfg: ScpConfig, repeats: int = 3, profile: str = "default") -> list[dict]:
    out = []
    for case in json.loads(CASES.read_text()):
        boxes = [OrientedBox.from_size(b["center"], b["size"], b["yaw"], b["name"]) for b in case["boxes"]]
        c1 = phase1_config(cfg)
        p0, pv, poi = (np.asarray(case[k], float) for k in ("p0", "pv", "poi"))
        yaw = math.atan2(poi[1] - pv[1], poi[0] - pv[0])
        req = PoiRequest(case["name"], poi, Viewpoint(pv, yaw, float(np.linalg.norm(poi - pv))))
        lo = np.min(np.stack([p0, pv]), 0) - 40.0
        hi = np.max(np.stack([p0, pv]), 0) + 40.0
        lo[2] = 0.0
        planner = ScpPlanner(boxes, c1, lo_W=lo, hi_W=hi)
        planner.warm_up(1)
        runs, cpus = [], []
        for _ in range(repeats):
            c0 = time.process_time()
            runs.append(planner.plan_cluster(p0, 0.0, [req], None))
            cpus.append(time.process_time() - c0)
        plan = runs[-1]
        out.append(
            dict(
                name=case["name"],
                profile=profile,
                status=plan.status.value,
                ok=plan.ok,
                compute_s=median(r.compute_s for r in runs),
                cpu_s=median(cpus),
                n_nodes=plan.phases[0].n_nodes if plan.phases else 0,
                iterations=plan.iterations,
                t_f_s=plan.flight_time_s,
                defect_m=plan.max_defect_m,
                viol_fov_deg=math.degrees(plan.capture_violation_fov_rad),
                collision_free=plan.collision_free,
            )
        )
    return out


def phase1_config(cfg: ScpConfig) -> ScpConfig:
    """`cfg` with the Phase-1 cases' 22.5 deg vertical half-FOV (FACTS.md)."""
    return ScpConfig(**{**{f: getattr(cfg, f) for f in cfg.field_names()}, "half_fov_y_rad": math.radians(22.5)})


def openscvx_lines(cfg: ScpConfig) -> tuple[list[str], list[dict]]:
    """OpenSCvx on the Phase-1 cases beside ours when it can be imported; else a line that says
    the figure is a recorded one and where it came from."""
    ox, version = openscvx_phase1.load_openscvx()
    if ox is None:
        return [
            f"OpenSCvx is not installed here ({version}), so it was not run: the figures it is compared with "
            f"are recorded ones, not measured in this run: {openscvx_phase1.RECORDED}. "
            "Install the extra (pip install '.[openscvx]') to run it side by side."
        ], []
    rows = openscvx_phase1.run_cases(ox, json.loads(CASES.read_text()), phase1_config(cfg))
    lines = [
        f"OpenSCvx {version}, run side by side ({openscvx_phase1.NODES} nodes; compute = solve() after initialize()):"
    ]
    for r in rows:
        lines.append(
            f"{r['name']:14s} openscvx "
            + (
                f"ERROR {r['error']}"
                if "error" in r
                else f"{'converged' if r['converged'] else 'NOT converged':13s} compute {r['compute_s']:.3f} s "
                f"(initialize {r['init_s']:.1f} s)  it {r['iterations']:2d}  t_f {r['t_f_s']:.2f} s"
            )
        )
    ok = [r for r in rows if "error" not in r]
    failed = len(rows) - sum(1 for r in ok if r["converged"])
    if ok:
        lines.append(
            f"openscvx: compute median {median(r['compute_s'] for r in ok):.3f} s over {len(ok)} cases, "
            f"{failed} of {len(rows)} failed or not converged"
        )
    return lines, rows
