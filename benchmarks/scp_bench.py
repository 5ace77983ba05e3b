"""Benchmark of the SCP planner against A* stop-and-go on fixed clusters of the bundled scenarios.

    python -m benchmarks.scp_bench [--max-clusters N] [--json FILE]

Clusters: for MBS and Powerline, the 10- and the 50-POI sets, POIs (with their viewpoints from
`viewpoint_for`) grouped in threes by the GCS's greedy clustering (ages = list order), each
ordered by the GCS's open-path TSP from its photographer (round robin over the scenario's
photographers), which starts hovering at its home slot (5 m). Per assignment it reports the SCP
compute (all three phases; wall and CPU time, with the subproblems compiled beforehand by
`warm_up`, whose cost is printed), iterations, flight time, the re-integrated dynamics defect,
the capture-node violations and the fcl continuous-time collision check; next to it the A*
stop-and-go flight time (A* path legs flown with rest-to-rest trapezoids at 4 m/s, 2 m/s^2, as
the photographer flies them). Then the five Phase-1 reference cases against OpenSCvx's numbers,
with the default configuration and with `ScpConfig.precise()`.
Imports `sim` (ground-truth POI normals) and `gcs` (clustering): a benchmark, not the planner.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from agents.node import known_boxes
from agents.pilot import legs_along
from agents.planners.astar import PathPlanner
from agents.planners.scp import TRACKABLE, PoiRequest, ScpConfig, ScpPlanner
from agents.planners.viewpoints import Viewpoint, viewpoint_for
from gcs.clustering import compact_clusters, open_tsp_order
from protocol.geometry import OrientedBox
from protocol.scenario import home_slots, load_scenario
from sim.world.scene import Scene

ROOT = Path(__file__).resolve().parents[1]
CASES = ROOT / "tests" / "agents" / "scp" / "data" / "phase1_cases.json"
CRUISE_M_S, ACCEL_M_S2 = 4.0, 2.0  # the photographer's A* flight (agents/photographer.py)
OPENSCVX = {"compute_s": (0.59, 0.67), "t_f_s": (4.0, 8.7), "iterations": (20, 22)}  # FACTS.md


def clusters_of(scenario_name: str, poi_set: str) -> tuple[object, list[dict]]:
    sc = load_scenario(ROOT / "deploy" / "scenarios" / f"{scenario_name}.json")
    scene = Scene(sc, poi_set)
    boxes = known_boxes(sc)
    reqs = {}
    for poi in scene.pois:
        vp = viewpoint_for(poi.p_W, poi.n_W, boxes)
        if vp is not None:
            reqs[poi.poi_id] = PoiRequest(poi.poi_id, poi.p_W, vp)
    ids = list(reqs)
    pts = np.stack([reqs[i].poi_W for i in ids])
    groups = compact_clusters(ids, pts, list(range(len(ids))), 3)
    photographers = sc.drones_of("photographer")
    slots = home_slots(sc, [d.drone_id for d in sc.drones])
    out = []
    for j, group in enumerate(groups):
        ph = photographers[j % len(photographers)]
        home = np.asarray(slots[ph.drone_id])
        order = open_tsp_order(home, np.stack([reqs[i].poi_W for i in group]))
        out.append({"name": f"{scenario_name}/{poi_set}/c{j:02d}", "home": home, "yaw": ph.yaw_rad,
                    "pois": [reqs[group[k]] for k in order]})
    return sc, out


def astar_flight(paths: PathPlanner, home: np.ndarray, yaw: float, pois: list[PoiRequest]) -> tuple[float, float, float]:
    """(to the cluster and through it, return, compute) of A* stop-and-go; inf when no path."""
    t0 = time.perf_counter()
    here, yaw_here, out, back = home, yaw, 0.0, 0.0
    for p in pois:
        path = paths.plan(here, p.view.p_W)
        if path is None:
            return math.inf, math.inf, time.perf_counter() - t0
        out += sum(leg.duration_s for leg in legs_along(path, yaw_here, p.view.yaw_rad, CRUISE_M_S, ACCEL_M_S2))
        here, yaw_here = np.asarray(p.view.p_W, float), p.view.yaw_rad
    path = paths.plan(here, home)
    if path is None:
        return out, math.inf, time.perf_counter() - t0
    back = sum(leg.duration_s for leg in legs_along(path, yaw_here, yaw_here, CRUISE_M_S, ACCEL_M_S2))
    return out, back, time.perf_counter() - t0


def pct(a, q):
    return float(np.percentile(np.asarray(a, float), q)) if len(a) else math.nan


def run_clusters(cfg: ScpConfig, max_clusters: int | None) -> list[dict]:
    rows = []
    for scenario_name in ("mbs", "powerline"):
        for poi_set in ("10", "50"):
            sc, clusters = clusters_of(scenario_name, poi_set)
            boxes = known_boxes(sc)
            lo = np.asarray(sc.workspace_min_W) - 25.0
            hi = np.asarray(sc.workspace_max_W) + 25.0
            lo[2], hi[2] = 0.0, max(hi[2], 10.0)
            t0 = time.perf_counter()
            planner = ScpPlanner(boxes, cfg, lo_W=lo, hi_W=hi)
            init_s = time.perf_counter() - t0
            warm_s = planner.warm_up(3)
            astar = PathPlanner(boxes, lo, hi, margin_m=2.0, resolution_m=2.0)  # the photographer's
            print(f"# {scenario_name}/{poi_set}: {len(clusters)} clusters, {len(boxes)} boxes "
                  f"({len(planner.plan_boxes)} after pruning); planner set-up {init_s:.2f} s, "
                  f"QP compilation {warm_s:.2f} s (once)", flush=True)
            for c in clusters[:max_clusters]:
                c0 = time.process_time()
                plan = planner.plan_cluster(c["home"], c["yaw"], c["pois"], c["home"], np.asarray(sc.antenna_W),
                                            sc.comm.d_comm_m)
                cpu = time.process_time() - c0
                a_out, a_back, a_s = astar_flight(astar, c["home"], c["yaw"], c["pois"])
                ph = {r.name: r for r in plan.phases}
                scp_out = sum(r.duration_s for r in plan.phases if r.name != "return")
                rows.append(dict(
                    name=c["name"], pois=len(c["pois"]), status=plan.status.value, ok=plan.ok, reason=plan.reason,
                    compute_s=plan.compute_s, cpu_s=cpu, build_s=sum(r.build_s for r in plan.phases),
                    iterations=plan.iterations, flight_s=plan.flight_time_s, out_s=scp_out,
                    phase_s={k: v.duration_s for k, v in ph.items()},
                    refinements=sum(r.refinements for r in plan.phases), retries=sum(r.retries for r in plan.phases),
                    defect_m=plan.max_defect_m, defect_v=plan.max_defect_v_m_s,
                    viol_m=plan.capture_violation_m, viol_v=plan.capture_violation_m_s,
                    viol_fov_deg=math.degrees(plan.capture_violation_fov_rad), collision_free=plan.collision_free,
                    clearance_m=plan.min_clearance_m, checked=sum(r.n_checked for r in plan.phases),
                    astar_s=a_out + a_back, astar_out_s=a_out, astar_compute_s=a_s))
                r = rows[-1]
                print(f"{r['name']:22s} n={r['pois']} {r['status']:10s} compute {r['compute_s']:.3f} s "
                      f"(cpu {r['cpu_s']:.3f}) it {r['iterations']:3d} flight {r['flight_s']:6.2f} s "
                      f"A* {r['astar_s']:6.2f} s defect {r['defect_m']:.1e} m clear {r['clearance_m']:.2f} m "
                      f"fcl {'ok' if r['collision_free'] else 'HIT'} ({r['checked']} samples)"
                      + (f"  [{r['reason']}]" if not r['ok'] else ""), flush=True)
    return rows


def run_phase1(cfg: ScpConfig, repeats: int = 3, profile: str = "default") -> list[dict]:
    cases = json.loads(CASES.read_text())
    out = []
    for case in cases:
        boxes = [OrientedBox.from_size(b["center"], b["size"], b["yaw"], b["name"]) for b in case["boxes"]]
        c1 = ScpConfig(**{**{f: getattr(cfg, f) for f in cfg.field_names()}, "half_fov_y_rad": math.radians(22.5)})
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
        out.append(dict(name=case["name"], profile=profile, status=plan.status.value, ok=plan.ok,
                        compute_s=float(np.median([r.compute_s for r in runs])), cpu_s=float(np.median(cpus)),
                        n_nodes=plan.phases[0].n_nodes if plan.phases else 0, iterations=plan.iterations,
                        t_f_s=plan.flight_time_s, defect_m=plan.max_defect_m,
                        viol_fov_deg=math.degrees(plan.capture_violation_fov_rad), collision_free=plan.collision_free))
    return out


def summarize(rows: list[dict], p1: list[dict]) -> str:
    ok = [r for r in rows if r["ok"]]
    lines = ["", f"== SCP vs A* over {len(rows)} assignments ({len(ok)} ok; "
             f"{sum(r['collision_free'] for r in rows)} collision-free in continuous time) =="]
    comp = [r["compute_s"] for r in rows]
    cpu = [r["cpu_s"] for r in rows]
    it = [r["iterations"] for r in rows]
    lines.append(f"compute per assignment [s]  median {np.median(comp):.3f}  p95 {pct(comp, 95):.3f}  max {max(comp):.3f}"
                 f"   (CPU: median {np.median(cpu):.3f}  p95 {pct(cpu, 95):.3f})")
    lines.append(f"iterations per assignment   median {np.median(it):.0f}  p95 {pct(it, 95):.0f}  max {max(it)}")
    if ok:
        fl = [r["flight_s"] for r in ok]
        af = [r["astar_s"] for r in ok]
        ratio = [r["flight_s"] / r["astar_s"] for r in ok]
        ratio_out = [r["out_s"] / r["astar_out_s"] for r in ok]
        lines.append(f"flight time [s]     SCP median {np.median(fl):.2f} (mean {np.mean(fl):.2f})   "
                     f"A* stop-and-go median {np.median(af):.2f} (mean {np.mean(af):.2f})")
        lines.append(f"SCP / A* flight     median {np.median(ratio):.3f}  mean {np.mean(ratio):.3f}  "
                     f"max {max(ratio):.3f}   (phases 1+2 only: median {np.median(ratio_out):.3f})")
        lines.append(f"max dynamics defect {max(r['defect_m'] for r in ok):.2e} m, {max(r['defect_v'] for r in ok):.2e} m/s"
                     f"   capture violation: position {max(r['viol_m'] for r in ok):.2e} m, "
                     f"speed {max(r['viol_v'] for r in ok):.2e} m/s, FOV {max(r['viol_fov_deg'] for r in ok):.2e} deg")
        lines.append(f"min clearance to any box {min(r['clearance_m'] for r in ok):.2f} m "
                     f"(fcl sphere radius {ScpConfig().clearance_m} m, {sum(r['checked'] for r in ok)} samples, "
                     f"<= {ScpConfig().verify_step_m} m apart); refinements {sum(r['refinements'] for r in rows)}, "
                     f"cautious retries {sum(r['retries'] for r in rows)}")
    bad = [r for r in rows if not r["ok"]]
    for r in bad:
        lines.append(f"  not ok: {r['name']} {r['status']}: {r['reason']}")
    lines.append("")
    lines.append("== Phase-1 reference cases (OpenSCvx 0.5.2, FACTS.md: compute 0.59-0.67 s median, "
                 "20-22 iterations, t_f 4.0-8.7 s) ==")
    for r in p1:
        lines.append(f"{r['name']:14s} {r['profile']:8s} {r['status']:10s} compute {r['compute_s']:.3f} s "
                     f"(cpu {r['cpu_s']:.3f})  N {r['n_nodes']:2d}  it {r['iterations']:2d}  "
                     f"t_f {r['t_f_s']:.2f} s  defect {r['defect_m']:.1e} m  fov viol {r['viol_fov_deg']:.1e} deg  "
                     f"fcl {'ok' if r['collision_free'] else 'HIT'}")
    for prof in sorted({r["profile"] for r in p1}):
        rs = [r for r in p1 if r["profile"] == prof]
        lines.append(f"ours ({prof}): compute {min(r['compute_s'] for r in rs):.3f}-{max(r['compute_s'] for r in rs):.3f} s "
                     f"(median {np.median([r['compute_s'] for r in rs]):.3f}; CPU median "
                     f"{np.median([r['cpu_s'] for r in rs]):.3f}), iterations "
                     f"{min(r['iterations'] for r in rs)}-{max(r['iterations'] for r in rs)}, "
                     f"t_f {min(r['t_f_s'] for r in rs):.2f}-{max(r['t_f_s'] for r in rs):.2f} s")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--max-clusters", type=int, default=None, help="per scenario and POI set")
    ap.add_argument("--json", default=None, help="also write every row to this file")
    ap.add_argument("--skip-phase1", action="store_true")
    ap.add_argument("--limits", choices=("trackable", "paper"), default="trackable",
                    help="cluster limits: what the photographers fly (default) or the paper's 51 N, untilted")
    args = ap.parse_args(argv)
    cfg = TRACKABLE if args.limits == "trackable" else ScpConfig()
    print(f"clusters with the {args.limits} limits: thrust <= {cfg.thrust_max_n:g} N, tilt <= "
          f"{math.degrees(cfg.tilt_max_rad):.0f} deg per axis; Phase-1 cases with the paper's (OpenSCvx's) limits")
    rows = run_clusters(cfg, args.max_clusters)
    paper = ScpConfig()
    p1 = [] if args.skip_phase1 else run_phase1(paper) + run_phase1(paper.precise(), profile="precise")
    print(summarize(rows, p1))
    if args.json:
        Path(args.json).write_text(json.dumps({"clusters": rows, "phase1": p1}, indent=1, default=str))
    return 0 if all(r["ok"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
