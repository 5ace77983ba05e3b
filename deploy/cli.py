"""The `flocksight` command.

    flocksight run --scenario mbs|powerline|small|FILE [--pois SET] [--speed X] [--seed N] [--out DIR]
    flocksight scenarios                      list the bundled scenarios
    flocksight router|world|gcs|explorer|photographer|autopilot ...   one process (see --help)

`run` starts a whole mission on this machine; the single-role forms attach one process to a
router somewhere else (`--router tcp/HOST:PORT`), e.g. a new photographer joining a mission.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from agents.node import PLANNERS
from protocol.errors import ConfigError
from protocol.scenario import Scenario, load_scenario
from protocol.transport.runtime import EXIT_USAGE, OneLineArgumentParser, positive_float_arg, speed_arg

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"

_ROLES = {
    "router": "sim.router",
    "world": "sim.world.main",
    "gcs": "gcs.node",
    "explorer": "agents.explorer",
    "photographer": "agents.photographer",
    "autopilot": "sim.autopilot.node",
}


def resolve_scenario(name_or_path: str) -> Scenario:
    """A bundled scenario by name, or a scenario file by path."""
    bundled = SCENARIO_DIR / f"{name_or_path}.json"
    if "/" not in name_or_path and not name_or_path.endswith(".json"):
        if not bundled.exists():
            names = ", ".join(sorted(p.stem for p in SCENARIO_DIR.glob("*.json")))
            raise ConfigError(f"--scenario: no bundled scenario {name_or_path!r} (have: {names}; or give a file)")
        return load_scenario(bundled)
    return load_scenario(name_or_path)


def _run(argv: Sequence[str]) -> int:
    from deploy.launcher import CLOCKS, MissionConfig, run_mission

    p = OneLineArgumentParser(prog="flocksight run", description="Run a whole mission on this machine.")
    p.add_argument("--scenario", default="mbs", help="bundled name (mbs, powerline, small) or a scenario file")
    p.add_argument("--pois", default=None, help="POI set of the scenario, e.g. 10 or 50")
    p.add_argument(
        "--planner",
        choices=PLANNERS,
        default="scp",
        help="photographer trajectory planner: scp (default) or astar (stop-and-go baseline)",
    )
    p.add_argument(
        "--speed",
        type=speed_arg,
        default="max",
        help="at most this many sim seconds per wall second, or max (default): results do not depend on it",
    )
    p.add_argument(
        "--clock",
        choices=CLOCKS,
        default="lockstep",
        help="lockstep (default): sim time waits for every process; realtime: sim time = wall time x speed",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of every random choice (relay loss, wind gusts)")
    p.add_argument("--out", default="results/latest", help="results folder (default results/latest)")
    p.add_argument("--explorers", type=int, default=None, help="use the first N explorers of the scenario")
    p.add_argument("--photographers", type=int, default=None, help="use the first N photographers")
    p.add_argument("--mission-timeout", type=positive_float_arg, default=3600.0, help="[sim s] wind up after this")
    p.add_argument("--timeout", type=positive_float_arg, default=3600.0, help="[wall s] give up after this")
    p.add_argument("--log-level", default="warning", help="child processes' log level")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument(
        "--approve-plans",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="photographers fly only flights the GCS approved against every other (default on)",
    )
    args = p.parse_args(argv)
    scenario = resolve_scenario(args.scenario)
    scenario.pois(args.pois)
    team = []
    for role, n in (("explorer", args.explorers), ("photographer", args.photographers)):
        ids = [d.drone_id for d in scenario.drones_of(role)]
        if n is not None:
            if not 1 <= n <= len(ids):
                raise ConfigError(f"--{role}s: scenario {scenario.name!r} has {len(ids)} {role}s, asked for {n}")
            ids = ids[:n]
        if not ids:
            raise ConfigError(f"scenario {scenario.name!r} has no {role}")
        team += ids
    cfg = MissionConfig(
        scenario=scenario,
        poi_set=args.pois,
        speed=args.speed,
        clock=args.clock,
        seed=args.seed,
        out_dir=Path(args.out),
        team=tuple(team),
        mission_timeout_s=args.mission_timeout,
        approve_plans=args.approve_plans,
        wall_timeout_s=args.timeout,
        log_level=args.log_level,
        progress=not args.quiet,
        planner=args.planner,
    )
    return run_mission(cfg)


def _scenarios() -> int:
    for path in sorted(SCENARIO_DIR.glob("*.json")):
        s = load_scenario(path)
        sets = ", ".join(f"{k} ({len(v)} POIs)" for k, v in s.poi_sets.items())
        print(f"{s.name:10s} {len(s.obstacles)} boxes, {len(s.drones)} drones, POI sets {sets}: {s.description}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0 if argv else EXIT_USAGE
    command, rest = argv[0], argv[1:]
    try:
        if command == "run":
            return _run(rest)
        if command == "scenarios":
            return _scenarios()
        if command in _ROLES:
            import importlib

            return importlib.import_module(_ROLES[command]).main(rest)
    except ConfigError as exc:
        print(f"flocksight {command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    print(f"flocksight: error: unknown command {command!r} (run, scenarios, {', '.join(_ROLES)})", file=sys.stderr)
    return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
