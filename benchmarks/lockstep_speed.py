"""Does a mission's result depend on --speed or on the host's load? Whole missions side by side.

    python -m benchmarks.lockstep_speed [--scenario mbs] [--planners scp,astar] [--seed 0]
                                        [--conditions 1,max,max+2] [--out DIR]

For each planner, one mission per condition, one after the other on this machine: `1` is
`--speed 1`, `max` is `--speed max`, `max+2` is `--speed max` with two processes burning a core
each beside it. Prints per mission the score, scoring duration, assignments, collisions, the
pace (sim s per wall s, from the router's lockstep.json), the participant the ticks waited for
last most often, and the CPU seconds each kind of process used (sampled from /proc while it runs);
then per planner the largest differences against the first condition (score, scoring duration
in %, assignments), which issue 14 wants within 0.01, 3 % and 0.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time
from collections import defaultdict
from pathlib import Path

from protocol.compute import process_cpu_s
from protocol.transport.runtime import RUN_ENV

ROOT = Path(__file__).resolve().parents[1]


def _run_pids(run_marker: bytes) -> dict[int, str]:
    """Live processes whose environment marks them as the run's: {pid: short name}."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            if run_marker not in (entry / "environ").read_bytes():
                continue
            args = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        found[int(entry.name)] = _kind(args)
    return found


def _kind(args: list[bytes]) -> str:
    text = [a.decode(errors="replace") for a in args]
    if "-m" in text:
        module = text[text.index("-m") + 1]
        return {"sim.autopilot.node": "autopilot", "agents.photographer": "photographer"}.get(module, module)
    return "planning process" if any("multiprocessing" in a for a in text) else "other"


class CpuSampler:
    """CPU seconds per kind of process of a run, sampled every second while it runs."""

    def __init__(self) -> None:
        self.cpu: dict[int, tuple[str, float]] = {}
        self._stop = threading.Event()
        self._run: str | None = None
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def start(self, run: str) -> None:
        self._run = run
        self._thread.start()

    def _loop(self) -> None:
        marker = f"{RUN_ENV}={self._run}".encode()
        while not self._stop.wait(1.0):
            for pid, kind in _run_pids(marker).items():
                cpu = process_cpu_s(pid)
                if cpu > 0:
                    self.cpu[pid] = (kind, cpu)

    def stop(self) -> dict[str, float]:
        self._stop.set()
        self._thread.join(timeout=5.0)
        by_kind: dict[str, float] = defaultdict(float)
        for kind, cpu in self.cpu.values():
            by_kind[kind] += cpu
        return dict(sorted(by_kind.items(), key=lambda kv: -kv[1]))


def run_mission(scenario: str, planner: str, speed: str, seed: int, out: Path) -> dict:
    cmd = [sys.executable, "-m", "deploy", "run", "--scenario", scenario, "--planner", planner]
    cmd += ["--speed", speed, "--seed", str(seed), "--out", str(out), "--quiet"]
    sampler = CpuSampler()
    t0 = time.time()
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    first = proc.stdout.readline()  # "FlockSight run <run id>: ..."
    run = first.split()[2].rstrip(":") if first.startswith("FlockSight run") else ""
    sampler.start(run)
    rest, err = proc.communicate()
    cpu = sampler.stop()
    result = {"wall_s": time.time() - t0, "exit": proc.returncode, "cpu_s": cpu}
    try:
        result["summary"] = json.loads((out / "summary.json").read_text())
        result["clock"] = json.loads((out / "lockstep.json").read_text())
    except (OSError, ValueError) as exc:
        result["error"] = f"{exc}; {err[-500:]}"
    return result


def _burners(n: int) -> list[subprocess.Popen]:
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]


def _line(name: str, r: dict) -> str:
    if "error" in r:
        return f"  {name:8s} FAILED: {r['error']}"
    s, c = r["summary"], r["clock"]
    last = next(iter(c.get("last_done_share", {}).items()), ("-", 0.0))
    cpu = ", ".join(f"{k} {v:.0f}" for k, v in list(r["cpu_s"].items())[:6])
    return (
        f"  {name:8s} score {s['score']:.4f}  scoring {s['scoring_duration_s']:7.2f} s  assignments "
        f"{s['assignments']:2d}  collisions {s['collisions']}  {c['sim_s_per_wall_s']:.2f} sim s/wall s "
        f"({r['wall_s']:.0f} s wall)  last done most often: {last[0]} ({100 * last[1]:.0f} %)  CPU s: {cpu}"
    )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scenario", default="mbs")
    p.add_argument("--planners", default="scp,astar")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--conditions", default="1,max,max+2", help="comma-separated: a speed, or max+N (N burners)")
    p.add_argument("--out", default="results/lockstep_speed")
    args = p.parse_args(argv)
    out = Path(args.out)
    code = 0
    for planner in args.planners.split(","):
        print(f"{args.scenario}, planner {planner}, seed {args.seed}:", flush=True)
        results = {}
        for cond in args.conditions.split(","):
            speed, _, burn = cond.partition("+")
            burners = _burners(int(burn)) if burn else []
            try:
                results[cond] = run_mission(args.scenario, planner, speed, args.seed, out / f"{planner}-{cond}")
            finally:
                for b in burners:
                    b.kill()
                    b.wait()
            print(_line(cond, results[cond]), flush=True)
        ok = [r for r in results.values() if "error" not in r and r["exit"] == 0]
        if len(ok) != len(results):
            code = 1
            continue
        base = ok[0]["summary"]
        d_score = max(abs(r["summary"]["score"] - base["score"]) for r in ok)
        d_dur = max(abs(r["summary"]["scoring_duration_s"] / base["scoring_duration_s"] - 1.0) for r in ok)
        d_asg = max(abs(r["summary"]["assignments"] - base["assignments"]) for r in ok)
        print(
            f"  largest difference from {next(iter(results))}: score {d_score:.4f} (line 0.01), scoring duration "
            f"{100 * d_dur:.1f} % (line 3 %), assignments {d_asg} (line 0)",
            flush=True,
        )
    return code


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main())
