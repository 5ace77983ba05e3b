"""Benchmark of the SCP planner against A* stop-and-go on fixed clusters of the bundled scenarios,
and on a held-out set of clusters it was not tuned on.

    python -m benchmarks.scp_bench [--quick] [--heldout N] [--seed S] [--max-clusters N] [--json FILE]

Tuned set: for MBS and Powerline, the 10- and the 50-POI sets (the clusters the planner's node
counts and tolerances were tuned on). Held-out set: per scenario `--heldout` POIs drawn with a
fixed seed on the side faces of its structure boxes, 1-4 m inside as the bundled POIs lie
(`benchmarks/heldout.py`). Both alike: POIs (their faces as the world sees them, viewpoints from
`viewpoint_for`) grouped by the GCS's clustering (N_C POIs, ages = list order), each ordered by
the GCS's open-path TSP from its photographer (round robin over the scenario's photographers),
which starts hovering at its home slot (5 m). One planner per scenario serves all its sets, its
subproblems compiled beforehand by `warm_up` (cost printed, not in the per-assignment compute).
Per assignment: SCP compute (all three phases; wall and CPU), iterations, flight time, the
re-integrated dynamics defect, capture-node violations and the fcl continuous-time collision
check; next to it the A* stop-and-go flight (A* path legs flown with rest-to-rest trapezoids at
4 m/s, 2 m/s^2, as the photographer flies them).

Failures stay in: a failed SCP plan counts at its fallback's (A* stop-and-go) flight time and at
the compute it spent plus A*'s; a cluster with no A* path is an A* failure, with no ratio
(`benchmarks/scp_tally.py`). The failures per set are printed. Then the five Phase-1 reference
cases, with the default configuration and with `ScpConfig.precise()`, and OpenSCvx on the same
cases when it is installed (otherwise its recorded figures, said to be recorded).
Imports `sim` (ground-truth POI faces) and `gcs` (clustering): a benchmark, not the planner.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from agents.pilot import legs_along
from agents.planners.astar import PathPlanner
from agents.planners.scp import TRACKABLE, PoiRequest, ScpConfig, ScpPlanner
from agents.planners.viewpoints import viewpoint_for
from agents.site import known_boxes, planning_bounds
from benchmarks.heldout import DEPTH_M, sample_box_pois
from benchmarks.scp_phase1 import openscvx_lines, run_phase1
from benchmarks.scp_tally import tally
from deploy.stats import median
from gcs.clustering import compact_clusters, open_tsp_order
from gcs.records import GcsConfig
from protocol.home_slots import home_slots
from protocol.scenario import Scenario, load_scenario
from sim.world.scene import Scene

ROOT = Path(__file__).resolve().parents[1]
CRUISE_M_S, ACCEL_M_S2 = 4.0, 2.0  # the photographer's A* flight (agents/photographer.py)
SCENARIOS = ("mbs", "powerline")
TUNED_POI_SETS = ("10", "50")
HELDOUT_POIS, HELDOUT_SEED = 30, 12  # per scenario: 10 clusters each, about a minute more in all
QUICK = {"max_clusters": 2, "heldout": 6, "phase1_repeats": 1}


def clusters_from(sc: Scenario, scene: Scene, label: str) -> tuple[list[dict], int]:
    """The scene's POIs with a viewpoint, clustered and ordered as the GCS does; and how many POIs
    had no viewpoint (left out, and printed: a photographer skips such a POI too)."""
    boxes = known_boxes(sc)
    reqs = {}
    for poi in scene.pois:
        vp = viewpoint_for(poi.p_W, poi.n_W, boxes)
        if vp is not None:
            reqs[poi.poi_id] = PoiRequest(poi.poi_id, poi.p_W, vp)
    ids = list(reqs)
    if not ids:
        return [], len(scene.pois)
    pts = np.stack([reqs[i].poi_W for i in ids])
    groups = compact_clusters(ids, pts, list(range(len(ids))), GcsConfig().cluster_size)
    photographers = sc.drones_of("photographer")
    slots = home_slots(sc, [d.drone_id for d in sc.drones])
    out = []
    for j, group in enumerate(groups):
        ph = photographers[j % len(photographers)]
        home = np.asarray(slots[ph.drone_id])
        order = open_tsp_order(home, np.stack([reqs[i].poi_W for i in group]))
        out.append(
            {"name": f"{label}/c{j:02d}", "home": home, "yaw": ph.yaw_rad, "pois": [reqs[group[k]] for k in order]}
        )
    return out, len(scene.pois) - len(ids)


def load(scenario_name: str) -> Scenario:
    return load_scenario(ROOT / "deploy" / "scenarios" / f"{scenario_name}.json")


def clusters_of(scenario_name: str, poi_set: str) -> tuple[Scenario, list[dict]]:
    sc = load(scenario_name)
    return sc, clusters_from(sc, Scene(sc, poi_set), f"{scenario_name}/{poi_set}")[0]


def heldout_scene(sc: Scenario, n_pois: int, seed: int) -> Scene:
    """The world's view of `n_pois` seeded random POIs on the scenario's structure boxes: the same
    Scene (faces, as the world gives them) as a bundled POI set."""
    rng = np.random.default_rng([seed, SCENARIOS.index(sc.name) if sc.name in SCENARIOS else len(SCENARIOS)])
    pois = sample_box_pois(sc.structure_boxes(), n_pois, rng, DEPTH_M)
    held = dataclasses.replace(
        sc, poi_sets={"heldout": tuple(tuple(map(float, q.p_W)) for q in pois)}, default_poi_set="heldout"
    )
    return Scene(held, "heldout")


def astar_flight(
    paths: PathPlanner, home: np.ndarray, yaw: float, pois: list[PoiRequest]
) -> tuple[float | None, float | None, float]:
    """(whole flight, to the cluster and through it, compute) of A* stop-and-go; the flight times
    are None when A* finds no path for a leg (a failure, not a time)."""
    t0 = time.perf_counter()
    here, yaw_here, out = home, yaw, 0.0
    for p in pois:
        path = paths.plan(here, p.view.p_W)
        if path is None:
            return None, None, time.perf_counter() - t0
        out += sum(leg.duration_s for leg in legs_along(path, yaw_here, p.view.yaw_rad, CRUISE_M_S, ACCEL_M_S2))
        here, yaw_here = np.asarray(p.view.p_W, float), p.view.yaw_rad
    path = paths.plan(here, home)
    if path is None:
        return None, None, time.perf_counter() - t0
    back = sum(leg.duration_s for leg in legs_along(path, yaw_here, yaw_here, CRUISE_M_S, ACCEL_M_S2))
    return out + back, out, time.perf_counter() - t0


def run_set(sc: Scenario, planner: ScpPlanner, astar: PathPlanner, clusters: list[dict], set_name: str) -> list[dict]:
    rows = []
    for c in clusters:
        c0 = time.process_time()
        plan = planner.plan_cluster(
            c["home"], c["yaw"], c["pois"], c["home"], np.asarray(sc.antenna_W), sc.comm.d_comm_m
        )
        cpu = time.process_time() - c0
        a_all, a_out, a_s = astar_flight(astar, c["home"], c["yaw"], c["pois"])
        ph = {r.name: r for r in plan.phases}
        scp_out = sum(r.duration_s for r in plan.phases if r.name != "return")
        rows.append(
            dict(
                set=set_name,
                name=c["name"],
                pois=len(c["pois"]),
                status=plan.status.value,
                ok=plan.ok,
                reason=plan.reason,
                compute_s=plan.compute_s,
                cpu_s=cpu,
                build_s=sum(r.build_s for r in plan.phases),
                iterations=plan.iterations,
                flight_s=plan.flight_time_s,
                out_s=scp_out,
                phase_s={k: v.duration_s for k, v in ph.items()},
                refinements=sum(r.refinements for r in plan.phases),
                retries=sum(r.retries for r in plan.phases),
                defect_m=plan.max_defect_m,
                defect_v=plan.max_defect_v_m_s,
                viol_m=plan.capture_violation_m,
                viol_v=plan.capture_violation_m_s,
                viol_fov_deg=math.degrees(plan.capture_violation_fov_rad),
                collision_free=plan.collision_free,
                clearance_m=plan.min_clearance_m,
                checked=sum(r.n_checked for r in plan.phases),
                astar_s=a_all,
                astar_out_s=a_out,
                astar_compute_s=a_s,
            )
        )
        r = rows[-1]
        astar_txt = f"A* {r['astar_s']:6.2f} s" if r["astar_s"] is not None else "A* FAILED (no path)"
        quality = (
            f"defect {r['defect_m']:.1e} m clear {r['clearance_m']:.2f} m fcl "
            f"{'ok' if r['collision_free'] else 'HIT'} ({r['checked']} samples)"
        )
        print(
            f"{r['name']:24s} n={r['pois']} {r['status']:10s} compute {r['compute_s']:.3f} s "
            f"(cpu {r['cpu_s']:.3f}) it {r['iterations']:3d} "
            + (
                f"flight {r['flight_s']:6.2f} s {astar_txt} {quality}"
                if r["ok"]
                else f"FAILED, flown on the A* fallback: {astar_txt}  [{r['reason']}]"
            ),
            flush=True,
        )
    return rows


def run_clusters(cfg: ScpConfig, max_clusters: int | None, heldout: int, seed: int) -> list[dict]:
    rows = []
    for scenario_name in SCENARIOS:
        sc = load(scenario_name)
        boxes = known_boxes(sc)
        lo, hi = planning_bounds(sc)
        t0 = time.perf_counter()
        planner = ScpPlanner(boxes, cfg, lo_W=lo, hi_W=hi)
        init_s = time.perf_counter() - t0
        warm_s = planner.warm_up(3)
        astar = PathPlanner(boxes, lo, hi, margin_m=2.0, resolution_m=2.0)  # the photographer's
        print(
            f"# {scenario_name}: {len(boxes)} boxes ({len(planner.plan_boxes)} after pruning); planner set-up "
            f"{init_s:.2f} s, QP compilation {warm_s:.2f} s (once, for all its sets)",
            flush=True,
        )
        sets = [("tuned", f"{scenario_name}/{ps}", Scene(sc, ps)) for ps in TUNED_POI_SETS]
        if heldout > 0:
            sets.append(("held-out", f"{scenario_name}/heldout", heldout_scene(sc, heldout, seed)))
        for set_name, label, scene in sets:
            clusters, no_view = clusters_from(sc, scene, label)
            print(
                f"# {label} ({set_name}): {len(scene.pois)} POIs, {len(clusters)} clusters"
                + (f", {no_view} POIs without a viewpoint left out" if no_view else ""),
                flush=True,
            )
            rows += run_set(sc, planner, astar, clusters[:max_clusters], set_name)
    return rows


def fmt(v, spec: str) -> str:
    return "n/a" if v is None else format(v, spec)


def set_table(rows: list[dict]) -> list[str]:
    """The figures of the tuned and the held-out set side by side, failures counted."""
    names = [n for n in ("tuned", "held-out") if any(r["set"] == n for r in rows)]
    by = {n: [r for r in rows if r["set"] == n] for n in names}
    t = {n: tally(by[n]) for n in names}
    ok = {n: [r for r in by[n] if r["ok"]] for n in names}

    def line(label: str, cell) -> str:
        return f"{label:38s}" + "".join(f"{cell(n):>20s}" for n in names)

    lines = [
        line("", lambda n: n),
        line("clusters", lambda n: str(t[n]["clusters"])),
        line("SCP failed (flown on the A* fallback)", lambda n: str(t[n]["scp_failed"])),
        line("A* failed (no path)", lambda n: str(t[n]["astar_failed"])),
        line("compute as flown [s] median", lambda n: fmt(t[n]["compute_median_s"], ".3f")),
        line("  p95 / max", lambda n: f"{fmt(t[n]['compute_p95_s'], '.3f')} / {fmt(t[n]['compute_max_s'], '.3f')}"),
        line("  CPU median", lambda n: fmt(t[n]["cpu_median_s"], ".3f")),
        line("SCP iterations median", lambda n: fmt(t[n]["iterations_median"], ".1f")),
        line("flight as flown [s] median", lambda n: fmt(t[n]["flight_median_s"], ".2f")),
        line("A* stop-and-go flight [s] median", lambda n: fmt(t[n]["astar_median_s"], ".2f")),
        line(
            "SCP / A* flight median",
            lambda n: fmt(t[n]["ratio_median"], ".3f") if not t[n]["ratio_refused"] else "no ratio",
        ),
        line(
            "  max / phases 1+2 median",
            lambda n: f"{fmt(t[n]['ratio_max'], '.3f')} / {fmt(t[n]['ratio_out_median'], '.3f')}",
        ),
        line(
            "converged plans: collision-free (fcl)", lambda n: f"{sum(r['collision_free'] for r in ok[n])}/{len(ok[n])}"
        ),
        line("  max defect [m]", lambda n: fmt(max((r["defect_m"] for r in ok[n]), default=None), ".1e")),
        line("  max capture violation pos [m]", lambda n: fmt(max((r["viol_m"] for r in ok[n]), default=None), ".1e")),
        line("  max FOV violation [deg]", lambda n: fmt(max((r["viol_fov_deg"] for r in ok[n]), default=None), ".1e")),
        line(
            "  min clearance to any box [m]", lambda n: fmt(min((r["clearance_m"] for r in ok[n]), default=None), ".2f")
        ),
        line(
            "refinements / cautious retries",
            lambda n: f"{sum(r['refinements'] for r in by[n])} / {sum(r['retries'] for r in by[n])}",
        ),
    ]
    for n in names:
        if t[n]["ratio_refused"]:
            lines.append(f"  {n}: no SCP / A* ratio: {t[n]['ratio_refused']}")
        for r in by[n]:
            if not r["ok"]:
                lines.append(
                    f"  {n}: SCP failed on {r['name']} ({r['status']}: {r['reason']}), counted at the "
                    f"A* fallback's " + (f"{r['astar_s']:.2f} s" if r["astar_s"] is not None else "(no A* path either)")
                )
    return lines


def summarize(rows: list[dict], p1: list[dict], openscvx: list[str]) -> str:
    lines = ["", "== SCP vs A* per cluster set (failures counted at their fallback's time, never dropped) =="]
    lines += set_table(rows) if rows else ["no clusters run"]
    lines.append(
        f"(fcl sphere radius {ScpConfig().clearance_m} m, samples <= {ScpConfig().verify_step_m} m apart; "
        f"{sum(r['checked'] for r in rows)} samples)"
    )
    lines.append("")
    lines.append("== Phase-1 reference cases ==")
    for r in p1:
        lines.append(
            f"{r['name']:14s} {r['profile']:8s} {r['status']:10s} compute {r['compute_s']:.3f} s "
            f"(cpu {r['cpu_s']:.3f})  N {r['n_nodes']:2d}  it {r['iterations']:2d}  "
            f"t_f {r['t_f_s']:.2f} s  defect {r['defect_m']:.1e} m  fov viol {r['viol_fov_deg']:.1e} deg  "
            f"fcl {'ok' if r['collision_free'] else 'HIT'}"
        )
    for prof in sorted({r["profile"] for r in p1}):
        rs = [r for r in p1 if r["profile"] == prof]
        lines.append(
            f"ours ({prof}): {sum(not r['ok'] for r in rs)} of {len(rs)} failed; compute "
            f"{min(r['compute_s'] for r in rs):.3f}-{max(r['compute_s'] for r in rs):.3f} s "
            f"(median {median(r['compute_s'] for r in rs):.3f}; CPU median "
            f"{median(r['cpu_s'] for r in rs):.3f}), iterations "
            f"{min(r['iterations'] for r in rs)}-{max(r['iterations'] for r in rs)}, "
            f"t_f {min(r['t_f_s'] for r in rs):.2f}-{max(r['t_f_s'] for r in rs):.2f} s"
        )
    lines += openscvx
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--quick",
        action="store_true",
        help=f"a smoke run: {QUICK['max_clusters']} clusters per set, {QUICK['heldout']} held-out POIs "
        f"per scenario, Phase-1 cases once",
    )
    ap.add_argument("--max-clusters", type=int, default=None, help="per scenario and POI set")
    ap.add_argument(
        "--heldout",
        type=int,
        default=None,
        help=f"held-out POIs per scenario (default {HELDOUT_POIS}; 0: no held-out set)",
    )
    ap.add_argument("--seed", type=int, default=HELDOUT_SEED, help="seed of the held-out POIs")
    ap.add_argument("--json", default=None, help="also write every row to this file")
    ap.add_argument("--skip-phase1", action="store_true")
    ap.add_argument(
        "--limits",
        choices=("trackable", "paper"),
        default="trackable",
        help="cluster limits: what the photographers fly (default) or the paper's 51 N, untilted",
    )
    args = ap.parse_args(argv)
    for name in ("max_clusters", "heldout"):
        v = getattr(args, name)
        if v is not None and v < 0:
            ap.error(f"--{name.replace('_', '-')}: must be >= 0, got {v}")
    max_clusters = (
        args.max_clusters if args.max_clusters is not None else (QUICK["max_clusters"] if args.quick else None)
    )
    heldout = args.heldout if args.heldout is not None else (QUICK["heldout"] if args.quick else HELDOUT_POIS)
    cfg = TRACKABLE if args.limits == "trackable" else ScpConfig()
    print(
        f"clusters with the {args.limits} limits: thrust <= {cfg.thrust_max_n:g} N, tilt <= "
        f"{math.degrees(cfg.tilt_max_rad):.0f} deg per axis; Phase-1 cases with the paper's (OpenSCvx's) limits; "
        f"held-out set: {heldout} POIs per scenario, seed {args.seed}"
    )
    rows = run_clusters(cfg, max_clusters, heldout, args.seed)
    paper = ScpConfig()
    repeats = QUICK["phase1_repeats"] if args.quick else 3
    p1, ox_lines, ox_rows = [], [], []
    if not args.skip_phase1:
        p1 = run_phase1(paper, repeats) + run_phase1(paper.precise(), repeats, profile="precise")
        ox_lines, ox_rows = openscvx_lines(paper)
    print(summarize(rows, p1, ox_lines))
    if args.json:
        Path(args.json).write_text(
            json.dumps({"clusters": rows, "phase1": p1, "openscvx": ox_rows}, indent=1, default=str)
        )
    return 0 if all(r["ok"] and r["astar_s"] is not None for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
