"""SCP against the A* stop-and-go baseline on whole missions, side by side in one run.

    python -m benchmarks.compare_planners [--scenarios mbs,powerline] [--pois SET] [--repeat 3]
                                          [--speed max] [--out DIR]

Runs each cell (scenario x planner) `--repeat` times, one mission after the other on this
machine (run k with `--seed k`), and prints per cell: the median and spread (min-max) of the score
and of the scoring duration over the runs, the median mission duration, the median compute per
assignment (CPU seconds, all the cell's assignments), collisions (all runs) and the closest photographer
separation, and how many runs failed. Then per scenario the SCP / A* ratios of the medians.

A run fails when its mission exits non-zero, its summary has an error, or it has no score or no
scoring duration. A cell with a failed run gets no ratio (a median over the runs that survived
would flatter whichever planner failed), and the script then exits 1. Missions are real process
trees (`flocksight run`); the results folders stay in --out.

With `flocksight run`'s defaults: the lockstep clock at `--speed max` (docs/design.md, "Sim time"),
so a plan costs the hovering its CPU seconds buy (x the onboard compute factor), not what the
host's load makes of it, and the result does not depend on the speed. A mission of MBS-10 takes
about a minute of wall time; the default 2 scenarios x 2 planners x 3 runs about 15 minutes.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from deploy.stats import median, spread

ROOT = Path(__file__).resolve().parents[1]
PLANNERS = ("scp", "astar")


def run_mission(scenario: str, pois: str | None, planner: str, speed: str, seed: int, out: Path) -> dict:
    folder = out / f"{scenario}-{pois or 'default'}-{planner}-seed{seed}"
    t0 = time.time()
    cmd = [
        sys.executable,
        "-m",
        "deploy",
        "run",
        "--scenario",
        scenario,
        "--planner",
        planner,
        "--speed",
        speed,
        "--seed",
        str(seed),
        "--out",
        str(folder),
        "--quiet",
    ]
    if pois:
        cmd += ["--pois", pois]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    try:
        summary = json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError):
        summary = {}  # no readable summary: the run fails on its missing score (failure_of)
    summary["_exit"] = proc.returncode
    summary["_wall_s"] = time.time() - t0
    if proc.returncode != 0:
        print(f"  {scenario} {planner} seed {seed}: exit {proc.returncode}: {proc.stderr.strip()[-300:]}", flush=True)
    return summary


def failure_of(summary: dict) -> str | None:
    """Why a run counts as failed (None when it did not): a non-zero exit, an error in its
    summary, no score or scoring duration to report, or a collision (a faster mission that hit
    something is no win to put in a ratio)."""
    if summary.get("_exit", 0) != 0:
        return f"exit {summary.get('_exit')}"
    if summary.get("error"):
        return f"error: {summary['error']}"
    for key in ("score", "scoring_duration_s", "collisions"):
        if summary.get(key) is None:
            return f"no {key}"
    if summary["collisions"] > 0:
        return f"{summary['collisions']} collision(s)"
    return None


def cell_figures(runs: list[dict]) -> dict:
    """Median and (min, max) of score and scoring duration, and the rest of a cell's columns, over
    the runs that have each figure; `failures` lists why each failed run failed."""

    def over(key: str) -> tuple[float, float, float] | None:
        vals = [r[key] for r in runs if r.get(key) is not None]
        return (median(vals), *spread(vals)) if vals else None

    compute = [c for r in runs for c in r.get("compute_per_assignment_s") or []]
    seps = [r["min_photographer_separation_m"] for r in runs if r.get("min_photographer_separation_m") is not None]
    collisions = [r["collisions"] for r in runs if r.get("collisions") is not None]
    return {
        "runs": len(runs),
        "failures": [why for why in map(failure_of, runs) if why is not None],
        "score": over("score"),
        "scoring_s": over("scoring_duration_s"),
        "mission_s": over("mission_duration_s"),
        "compute_s": median(compute) if compute else None,
        "collisions": sum(collisions) if collisions else None,
        "min_sep_m": min(seps) if seps else None,
    }


def fmt(v, spec: str = ".3f") -> str:
    return "n/a" if v is None else format(v, spec)


def fmt_spread(m: tuple[float, float, float] | None, spec: str) -> str:
    return "n/a" if m is None else f"{m[0]:{spec}} [{m[1]:{spec}}-{m[2]:{spec}}]"


def ratio_line(scenario: str, cells: dict[str, dict]) -> tuple[str, bool]:
    """The SCP / A* line of a scenario, from the cells' medians; refused (False) when a cell has a
    failed run or lacks a median."""
    a, b = cells["scp"], cells["astar"]
    failed = [
        f"{p} {len(c['failures'])}/{c['runs']} failed ({'; '.join(c['failures'])})"
        for p, c in cells.items()
        if c["failures"]
    ]
    if failed:
        return f"{scenario:10s} SCP/A*  no ratio: {', '.join(failed)}", False
    if not (a["scoring_s"] and b["scoring_s"] and b["scoring_s"][0] > 0):
        return f"{scenario:10s} SCP/A*  no ratio: no scoring duration to divide", False
    ratio = a["scoring_s"][0] / b["scoring_s"][0]
    mratio = (
        a["mission_s"][0] / b["mission_s"][0] if a["mission_s"] and b["mission_s"] and b["mission_s"][0] > 0 else None
    )
    return (
        f"{scenario:10s} SCP/A*  score {a['score'][0]:.3f} vs {b['score'][0]:.3f}; scoring duration ratio "
        f"{ratio:.3f}; mission duration ratio {fmt(mratio)} (medians of {a['runs']} and {b['runs']} runs)"
    ), True


def report(rows: list[tuple[str, dict[str, list[dict]]]], header: str) -> tuple[list[str], int]:
    """The printed table for [(scenario, {planner: [summary per run]})] and the exit code:
    1 when any ratio was refused."""
    lines = [
        "",
        header,
        f"{'scenario':10s} {'planner':7s} {'runs':>4s} {'failed':>6s} {'score median [min-max]':>24s} "
        f"{'scoring s median [min-max]':>28s} {'mission s':>9s} {'compute s':>9s} {'collisions':>10s} "
        f"{'min sep m':>9s}",
    ]
    code = 0
    for scenario, results in rows:
        cells = {p: cell_figures(results[p]) for p in PLANNERS}
        for planner in PLANNERS:
            c = cells[planner]
            lines.append(
                f"{scenario:10s} {planner:7s} {c['runs']:4d} {len(c['failures']):6d} "
                f"{fmt_spread(c['score'], '.3f'):>24s} {fmt_spread(c['scoring_s'], '.1f'):>28s} "
                f"{fmt(c['mission_s'] and c['mission_s'][0], '.1f'):>9s} {fmt(c['compute_s']):>9s} "
                f"{fmt(c['collisions'], 'd'):>10s} {fmt(c['min_sep_m'], '.2f'):>9s}"
            )
        line, ok = ratio_line(scenario, cells)
        lines.append(line)
        code = code if ok else 1
    return lines, code


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scenarios", default="mbs,powerline")
    p.add_argument("--pois", default=None, help="POI set (default: each scenario's default set)")
    p.add_argument("--repeat", type=int, default=3, help="runs per scenario and planner; run k uses --seed k")
    p.add_argument("--speed", default="max", help="flocksight run --speed (default max: results do not depend on it)")
    p.add_argument("--out", default="results/compare")
    args = p.parse_args(argv)
    if args.repeat < 1:
        p.error(f"--repeat: must be >= 1, got {args.repeat}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for scenario in args.scenarios.split(","):
        results: dict[str, list[dict]] = {pl: [] for pl in PLANNERS}
        for seed in range(args.repeat):
            for planner in PLANNERS:  # alternating, so a slow spell of the machine hits both planners
                print(f"running {scenario} with {planner}, seed {seed} ...", flush=True)
                results[planner].append(run_mission(scenario, args.pois, planner, args.speed, seed, out))
        rows.append((scenario, results))
    lines, code = report(
        rows,
        f"SCP vs A* stop-and-go, POI set {args.pois or 'default'}, lockstep clock, speed {args.speed}, "
        f"{args.repeat} run(s) per cell (sim seconds)",
    )
    print("\n".join(lines))
    return code


if __name__ == "__main__":
    sys.exit(main())
