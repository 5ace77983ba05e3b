"""Starts a whole mission on this machine as separate processes, watches it, tears it down.

Order: router+relay (on a free port it reports), GCS, every autopilot (on a MAVLink port it binds
and reports), every agent; once every agent reports ready (planners compiled), the world, whose start starts
the sim clock. Every child runs in its own session, so a Ctrl-C at
the terminal reaches only the launcher, which then stops the children in reverse order (SIGTERM,
then SIGKILL after a grace period), by the PIDs it started. If a child dies before the mission
ends, or the router, the agents or the mission take longer than their timeouts, the launcher names
it, tears everything down and fails. Every child carries the run id in its environment
(`protocol.transport.runtime.RUN_ENV`), and so do the processes it starts in turn.
"""

from __future__ import annotations

import json
import logging
import os
import secrets
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from deploy.plots import write_plots
from deploy.stats import median
from protocol import keys
from protocol.errors import ConfigError, FlockSightError
from protocol.keys import RunNamespace
from protocol.messages import AgentReady, MissionStatus
from protocol.scenario import Scenario, poi_id, role_of
from protocol.transport.bus import BusConfig, open_bus
from protocol.transport.ports import udp_endpoint_port
from protocol.transport.runtime import RUN_ENV, write_json_atomic

log = logging.getLogger(__name__)

_TERM_GRACE_S = 8.0  # [wall s] between SIGTERM and SIGKILL


class LaunchError(FlockSightError):
    """The mission could not be run to its end; the message says which part failed."""


@dataclass(frozen=True)
class MissionConfig:
    scenario: Scenario
    poi_set: str | None = None
    speed: float = 1.0
    seed: int = 0
    out_dir: Path = Path("results/latest")
    team: tuple[str, ...] = ()
    mission_timeout_s: float = 3600.0  # [sim s] the GCS winds the mission up after this
    wall_timeout_s: float = 3600.0  # [wall s] the launcher gives up after this
    log_level: str = "warning"
    relay_loss: float = 0.0
    progress: bool = True
    planner: str = "scp"
    endpoint_timeout_s: float = 20.0  # [wall s] for the router or an autopilot to report its endpoint
    agents_ready_timeout_s: float = 300.0  # [wall s] for every agent to prepare (compile its planner)

    def __post_init__(self) -> None:
        if not 0.0 < self.speed <= 100.0:
            raise ConfigError(f"--speed: must be in (0, 100], got {self.speed}")
        if not self.wall_timeout_s > 0:
            raise ConfigError(f"--timeout: must be > 0, got {self.wall_timeout_s}")
        if not self.mission_timeout_s > 0:
            raise ConfigError(f"--mission-timeout: must be > 0, got {self.mission_timeout_s}")
        if not (self.endpoint_timeout_s > 0 and self.agents_ready_timeout_s > 0):
            raise ConfigError(
                f"ready timeouts must be > 0, got endpoint {self.endpoint_timeout_s}, "
                f"agents {self.agents_ready_timeout_s}"
            )


@dataclass
class Child:
    name: str
    popen: subprocess.Popen
    log_file: IO[bytes]
    expected_exit: bool = False


@dataclass
class Launcher:
    cfg: MissionConfig
    run_id: str = field(default_factory=lambda: f"run-{time.strftime('%H%M%S')}-{secrets.token_hex(3)}")
    children: list[Child] = field(default_factory=list)
    router_endpoint: str = ""
    last_status: MissionStatus | None = None
    started_wall_s: float = 0.0

    def _spawn(self, name: str, module: str, args: list[str], capture_stdout: bool = False) -> Child:
        logs = self.cfg.out_dir / "logs"
        logs.mkdir(parents=True, exist_ok=True)
        log_file = open(logs / f"{name}.log", "wb")
        env = dict(os.environ, PYTHONUNBUFFERED="1", MAVLINK20="1", **{RUN_ENV: self.run_id})
        popen = subprocess.Popen(
            [sys.executable, "-m", module, *args],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE if capture_stdout else log_file,
            stderr=log_file,
            env=env,
            start_new_session=True,
        )
        child = Child(name, popen, log_file)
        self.children.append(child)
        return child

    def start(self, stop: threading.Event | None = None) -> None:
        """Start every process; returns early (the world not started) if `stop` is set meanwhile."""
        cfg = self.cfg
        stop = stop if stop is not None else threading.Event()
        scenario_path = cfg.scenario.path
        common = ["--run", self.run_id, "--log-level", cfg.log_level]
        self.started_wall_s = time.time()
        router = self._spawn(
            "router",
            "sim.router",
            [
                "--run",
                self.run_id,
                "--scenario",
                scenario_path,
                "--listen",
                "tcp/127.0.0.1:0",
                "--seed",
                str(cfg.seed),
                "--loss",
                str(cfg.relay_loss),
                "--log-level",
                cfg.log_level,
            ],
            capture_stdout=True,
        )
        self.router_endpoint = self._read_ready(router)
        common += ["--router", self.router_endpoint]
        pois = ["--pois", cfg.poi_set] if cfg.poi_set else []
        team = ",".join(cfg.team)
        self._spawn(
            "gcs",
            "gcs",
            common
            + [
                "--scenario",
                scenario_path,
                "--team",
                team,
                "--out",
                str(cfg.out_dir),
                "--mission-timeout",
                str(cfg.mission_timeout_s),
            ],
        )
        # Each autopilot binds a free MAVLink port itself, keeps it and reports it (READY), and its
        # agent sends to it: a port chosen by binding it cannot be taken before the agent comes.
        autopilots = []
        for index, drone_id in enumerate(cfg.team):
            spec = cfg.scenario.drone(drone_id)
            start = ",".join(f"{c:.3f}" for c in spec.start_W)
            autopilots.append(
                self._spawn(
                    f"autopilot-{drone_id}",
                    "sim.autopilot.node",
                    common
                    + [
                        "--drone-id",
                        drone_id,
                        "--mavlink-listen",
                        "0",
                        f"--start={start}",
                        f"--yaw-rad={spec.yaw_rad:.6f}",
                        f"--sysid={index + 1}",
                    ],
                    capture_stdout=True,
                )
            )
        for drone_id, autopilot in zip(cfg.team, autopilots):
            try:
                port = udp_endpoint_port(self._read_ready(autopilot))
            except ValueError as exc:
                raise LaunchError(f"{autopilot.name}: {exc}") from None
            planner = ["--planner", cfg.planner] if role_of(drone_id) == "photographer" else []
            self._spawn(
                drone_id,
                f"agents.{role_of(drone_id)}",
                common
                + ["--id", drone_id, "--autopilot-port", str(port), "--scenario", scenario_path, "--team", team]
                + planner,
            )
        # The clock starts with the world: only once every agent has prepared (e.g. compiled its
        # planner), so no drone spends mission time getting ready.
        if not self._wait_until_ready(stop):
            return
        self._spawn(
            "world",
            "sim.world",
            common + ["--scenario", scenario_path, "--speed", str(cfg.speed), "--out", str(cfg.out_dir)] + pois,
        )

    def _wait_until_ready(self, stop: threading.Event) -> bool:
        """Wait for every agent's AgentReady; False if stopped first. The wall timeout counts too."""
        waiting = set(self.cfg.team)
        t0 = time.time()
        timeout_s = self.cfg.agents_ready_timeout_s
        with open_bus(BusConfig(router_endpoint=self.router_endpoint), RunNamespace(self.run_id)) as bus:
            inbox = bus.subscribe(keys.ready(bus.ns, "*"), AgentReady, capacity=64)
            while waiting:
                if stop.is_set():
                    return False
                for _key, msg in inbox.drain():
                    waiting.discard(msg.drone_id)
                self._check_children()
                self._check_wall_time(f"; {', '.join(sorted(waiting))} still preparing")
                if time.time() - t0 > timeout_s:
                    raise LaunchError(
                        f"{', '.join(sorted(waiting))} not ready after {timeout_s:g} s "
                        f"(logs: {self.cfg.out_dir / 'logs'})"
                    )
                time.sleep(0.1)
        if self.cfg.progress:
            print(f"  every agent ready after {time.time() - t0:.1f} s; starting the clock", flush=True)
        return True

    def _check_wall_time(self, detail: str = "") -> None:
        if time.time() > self.started_wall_s + self.cfg.wall_timeout_s:
            raise LaunchError(f"the mission did not end within {self.cfg.wall_timeout_s:g} s of wall time{detail}")

    def _read_ready(self, child: Child) -> str:
        assert child.popen.stdout is not None
        result: list[str] = []

        def reader() -> None:
            line = child.popen.stdout.readline().decode(errors="replace").strip()
            result.append(line)

        t = threading.Thread(target=reader, daemon=True)
        t.start()
        t.join(self.cfg.endpoint_timeout_s)
        log_path = self.cfg.out_dir / "logs" / f"{child.name}.log"
        if not result:
            raise LaunchError(
                f"{child.name} did not report its endpoint within {self.cfg.endpoint_timeout_s:g} s (log: {log_path})"
            )
        if not result[0].startswith("READY "):
            raise LaunchError(f"{child.name} did not start (see {log_path})")
        return result[0].split(" ", 1)[1]

    def _check_children(self) -> None:
        for child in self.children:
            code = child.popen.poll()
            if code is not None and not child.expected_exit:
                raise LaunchError(
                    f"{child.name} exited with code {code} before the mission ended "
                    f"(log: {self.cfg.out_dir / 'logs' / (child.name + '.log')})"
                )

    def watch(self, stop: threading.Event) -> MissionStatus | None:
        """Follow the GCS's status until the mission ends; raise LaunchError if a child dies."""
        cfg = self.cfg
        with open_bus(BusConfig(router_endpoint=self.router_endpoint), RunNamespace(self.run_id)) as bus:
            inbox = bus.subscribe(keys.gcs_status(bus.ns), MissionStatus, capacity=8)
            next_print = 0.0
            while not stop.is_set():
                for _key, status in inbox.drain():
                    self.last_status = status
                self._check_children()
                st = self.last_status
                now = time.time()
                if cfg.progress and st is not None and now >= next_print:
                    next_print = now + 5.0
                    print(
                        f"  t={st.t_s:7.1f}s  {st.state:8s} detected {st.pois_detected:3d}  credited "
                        f"{st.pois_credited:3d}  active assignments {st.assignments_active}  in comm "
                        f"{len(st.drones_in_comm)}",
                        flush=True,
                    )
                if st is not None and st.state == "ended":
                    return st
                self._check_wall_time()
                time.sleep(0.2)
        return self.last_status

    def stop_all(self) -> dict[str, int | None]:
        """Stop every child started, agents first, router last; returns their exit codes."""
        for child in self.children:
            child.expected_exit = True
        for child in reversed(self.children):
            if child.popen.poll() is None:
                try:
                    child.popen.send_signal(signal.SIGTERM)
                except ProcessLookupError:
                    pass
        deadline = time.time() + _TERM_GRACE_S
        for child in reversed(self.children):
            try:
                child.popen.wait(timeout=max(0.1, deadline - time.time()))
            except subprocess.TimeoutExpired:
                log.warning("%s did not stop on SIGTERM; killing it", child.name)
                child.popen.kill()
                child.popen.wait(timeout=5.0)
        codes = {}
        for child in self.children:
            codes[child.name] = child.popen.returncode
            child.log_file.close()
            if child.popen.stdout is not None:
                child.popen.stdout.close()
        return codes


def read_json(path: Path) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):  # missing, not UTF-8, not JSON
        return {}
    return data if isinstance(data, dict) else {}


def read_world_report(path: Path) -> tuple[dict | None, str]:
    """(the world's report, "") or (None, one line saying why it cannot be used)."""
    try:
        report = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None, f"world report missing: {path}"
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        return None, f"world report unreadable: {path} ({type(exc).__name__})"
    if not isinstance(report, dict) or not isinstance(report.get("collisions"), list):
        return None, f"world report unreadable: {path} (no list of collisions)"
    return report, ""


def summarize(
    cfg: MissionConfig, run_id: str, exit_codes: dict[str, int | None], wall_s: float, error: str = ""
) -> dict:
    """summary.json from the GCS ledger (what was delivered) and the world report (what happened).

    Without a usable world report nothing is known of collisions and separation: those figures are
    None (never 0) and `error` says why, so the run fails."""
    ledger = read_json(cfg.out_dir / "gcs_ledger.json")
    report, problem = read_world_report(cfg.out_dir / "world_report.json")
    world = report or {}
    if error and "world" not in exit_codes:
        problem = ""  # the run failed before the world started: no report is its consequence, not news
    error = "; ".join(e for e in (error, problem) if e)
    truth = cfg.scenario.pois(cfg.poi_set)
    credited = {p["poi_id"]: p for p in ledger.get("pois", [])}
    pois = []
    for i, p in enumerate(truth):
        rec = credited.get(poi_id(i), {})
        pois.append(
            {
                "id": poi_id(i),
                "position": list(p),
                "best_q": rec.get("best_q", 0.0),
                "credited_at": rec.get("credited_s"),
            }
        )
    quality = sum(p["best_q"] for p in pois)
    first_det, first_to, last_ret = (
        ledger.get("first_detection_s"),
        ledger.get("first_takeoff_s"),
        ledger.get("last_return_s"),
    )
    last_photo = ledger.get("last_photographer_return_s")
    assignments = ledger.get("assignments", [])
    series = world.get("separation_series", [])
    means = [row[2] for row in series if row[2] is not None]
    per_drone = {}
    for drone in cfg.team:
        rec = ledger.get("drones", {}).get(drone, {})
        per_drone[drone] = {
            "work_s": rec.get("work_s", {}),
            "assignments": rec.get("assignments", 0),
            "distance_m": world.get("distance_m", {}).get(drone),
            "takeoff_s": world.get("takeoff_s", {}).get(drone),
            "landing_s": world.get("landing_s", {}).get(drone),
        }
    return {
        "run": run_id,
        "scenario": cfg.scenario.name,
        "poi_set": cfg.poi_set or cfg.scenario.default_poi_set,
        "planner": cfg.planner,
        "pois_total": len(truth),
        "team": list(cfg.team),
        "speed": cfg.speed,
        "seed": cfg.seed,
        "score": quality / len(truth) if truth else 0.0,
        "pois_credited": sum(1 for p in pois if p["best_q"] > 0),
        # Scoring: first detection -> the photographers' last return home (the score is final then).
        # Mission: first take-off -> the last drone home, explorers included.
        "scoring_duration_s": (last_photo - first_det) if first_det is not None and last_photo is not None else None,
        "mission_duration_s": (last_ret - first_to) if first_to is not None and last_ret is not None else None,
        "collisions": None if report is None else len(report["collisions"]),
        "collision_events": None if report is None else report["collisions"],
        "min_separation_m": world.get("min_separation_m"),
        "min_photographer_separation_m": world.get("min_photographer_separation_m"),
        "mean_separation_m": sum(means) / len(means) if means else None,
        "compute_per_assignment_s": [a.get("compute_s", 0.0) for a in assignments],
        "assignments": len(assignments),
        "assignments_failed": sum(1 for a in assignments if a.get("state") == "failed"),
        "per_drone": per_drone,
        "photos_taken": world.get("photos_taken"),
        "end_reason": ledger.get("end_reason", ""),
        "error": error,
        "wall_time_s": round(wall_s, 1),
        "exit_codes": exit_codes,
        "pois": pois,
    }


def print_summary(summary: dict) -> None:
    def fmt(v, unit="") -> str:
        return "n/a" if v is None else (f"{v:.2f}{unit}" if isinstance(v, float) else f"{v}{unit}")

    print(f"\nFlockSight mission {summary['run']} — {summary['scenario']} ({summary['pois_total']} POIs)")
    credited = f"{summary['pois_credited']}/{summary['pois_total']} POIs credited"
    print(f"  score               {summary['score']:.3f}  ({credited})")
    print(f"  scoring duration    {fmt(summary['scoring_duration_s'], ' s')}")
    print(f"  mission duration    {fmt(summary['mission_duration_s'], ' s')}")
    print(f"  collisions          {'unknown' if summary['collisions'] is None else summary['collisions']}")
    print(
        f"  min separation      {fmt(summary['min_separation_m'], ' m')} (photographers "
        f"{fmt(summary['min_photographer_separation_m'], ' m')})"
    )
    compute = summary["compute_per_assignment_s"]
    print(
        f"  assignments         {summary['assignments']} ({summary['assignments_failed']} failed), planner "
        f"{summary['planner']}, compute per assignment "
        f"{'n/a' if not compute else f'median {median(compute):.3f} s'}"
    )
    print(f"  ended because       {summary['end_reason'] or 'n/a'}")
    if summary["error"]:
        print(f"  error               {summary['error']}")
    bad = {k: v for k, v in summary["exit_codes"].items() if v not in (0, None)}
    print(
        f"  processes           {len(summary['exit_codes'])} started, "
        f"{'all exited cleanly' if not bad else 'non-zero exits: ' + ', '.join(f'{k}={v}' for k, v in bad.items())}"
    )
    print(f"  wall time           {summary['wall_time_s']} s")


def run_mission(cfg: MissionConfig) -> int:
    """Run one mission end to end; writes summary.json and prints the summary. Returns an exit code."""
    cfg.out_dir.mkdir(parents=True, exist_ok=True)
    for stale in (
        "gcs_ledger.json",
        "world_report.json",
        "recording.jsonl",
        "events.jsonl",
        "summary.json",
        "score.png",
        "utilization.png",
        "separation.png",
    ):
        (cfg.out_dir / stale).unlink(missing_ok=True)
    launcher = Launcher(cfg)
    stop = threading.Event()
    previous = signal.signal(signal.SIGINT, lambda *_: stop.set())
    previous_term = signal.signal(signal.SIGTERM, lambda *_: stop.set())
    error = ""
    t0 = time.time()
    try:
        print(
            f"FlockSight run {launcher.run_id}: {cfg.scenario.name}, team {', '.join(cfg.team)}, speed x{cfg.speed:g}, "
            f"results in {cfg.out_dir}",
            flush=True,
        )
        launcher.start(stop)
        final = launcher.watch(stop)
        if stop.is_set():
            error = "interrupted"
        elif final is None or final.state != "ended":
            error = "the mission did not end"
    except LaunchError as exc:
        error = str(exc)
    finally:
        codes = launcher.stop_all()
        signal.signal(signal.SIGINT, previous)
        signal.signal(signal.SIGTERM, previous_term)
    summary = summarize(cfg, launcher.run_id, codes, time.time() - t0, error)
    write_json_atomic(cfg.out_dir / "summary.json", summary)
    try:
        write_plots(
            cfg.out_dir,
            read_json(cfg.out_dir / "gcs_ledger.json"),
            read_json(cfg.out_dir / "world_report.json"),
            summary["pois_total"],
            f"{cfg.scenario.name}-{summary['poi_set']} {cfg.planner}",
        )
    except Exception as exc:  # plots are a convenience: a failure must not cost the summary
        print(f"flocksight run: warning: plots not written: {exc}", file=sys.stderr)
    print_summary(summary)
    if summary["error"]:  # the run's own, or a world report that could not be read
        print(f"flocksight run: error: {summary['error']}", file=sys.stderr)
        return 1
    return 0
