"""SCP against the A* stop-and-go baseline on whole missions, side by side in one run.

    python -m benchmarks.compare_planners [--scenarios mbs,powerline] [--pois 10] [--speed 1] [--out DIR]

Runs each scenario's known-model mission once with each planner, one after the other on this
machine, and prints per scenario: score, scoring duration, mission duration, median compute per
assignment, collisions and minimum photographer separation for each planner, and the SCP / A*
ratios. Missions are real process trees (`flocksight run`); the results folders stay in --out.

By default in real time (speed 1), as the drones would fly: sped up, the sim clock runs on while
the two cores plan, so each second of planning costs `speed` seconds of hovering (an SCP
assignment takes about 1 s of compute here: 4 s of hovering at speed 4). This machine is
CPU-bound at speed 4 anyway: the four missions take about 7 minutes either way.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PLANNERS = ("scp", "astar")


def run_mission(scenario: str, pois: str, planner: str, speed: float, out: Path) -> dict:
    folder = out / f"{scenario}-{pois}-{planner}"
    t0 = time.time()
    proc = subprocess.run([sys.executable, "-m", "deploy", "run", "--scenario", scenario, "--pois", pois,
                           "--planner", planner, "--speed", str(speed), "--out", str(folder), "--quiet"],
                          cwd=ROOT, capture_output=True, text=True)
    summary = json.loads((folder / "summary.json").read_text()) if (folder / "summary.json").exists() else {}
    summary["_exit"] = proc.returncode
    summary["_wall_s"] = time.time() - t0
    if proc.returncode != 0:
        print(f"  {scenario}-{pois} {planner}: exit {proc.returncode}: {proc.stderr.strip()[-300:]}", flush=True)
    return summary


def median(xs: list[float]) -> float | None:
    xs = sorted(xs)
    return xs[len(xs) // 2] if xs else None


def fmt(v, spec: str = ".3f") -> str:
    return "n/a" if v is None else format(v, spec)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scenarios", default="mbs,powerline")
    p.add_argument("--pois", default="10")
    p.add_argument("--speed", type=float, default=1.0)
    p.add_argument("--out", default="results/compare")
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for scenario in args.scenarios.split(","):
        results = {}
        for planner in PLANNERS:
            print(f"running {scenario}-{args.pois} with {planner} ...", flush=True)
            results[planner] = run_mission(scenario, args.pois, planner, args.speed, out)
        rows.append((scenario, results))
    print(f"\nSCP vs A* stop-and-go, {args.pois} POIs, speed x{args.speed:g} (sim seconds)")
    print(f"{'scenario':10s} {'planner':7s} {'score':>6s} {'scoring s':>10s} {'mission s':>10s} "
          f"{'compute s':>10s} {'collisions':>10s} {'min sep m':>9s}")
    for scenario, results in rows:
        for planner in PLANNERS:
            s = results[planner]
            print(f"{scenario:10s} {planner:7s} {fmt(s.get('score')):>6s} {fmt(s.get('scoring_duration_s'), '.1f'):>10s} "
                  f"{fmt(s.get('mission_duration_s'), '.1f'):>10s} "
                  f"{fmt(median(s.get('compute_per_assignment_s', [])), '.3f'):>10s} "
                  f"{fmt(s.get('collisions'), 'd'):>10s} {fmt(s.get('min_photographer_separation_m'), '.2f'):>9s}")
        a, b = results["scp"], results["astar"]
        ratio = (a["scoring_duration_s"] / b["scoring_duration_s"]
                 if a.get("scoring_duration_s") and b.get("scoring_duration_s") else None)
        mratio = (a["mission_duration_s"] / b["mission_duration_s"]
                  if a.get("mission_duration_s") and b.get("mission_duration_s") else None)
        print(f"{scenario:10s} SCP/A*  score {fmt(a.get('score'))} vs {fmt(b.get('score'))}; "
              f"scoring duration ratio {fmt(ratio)}; mission duration ratio {fmt(mratio)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
