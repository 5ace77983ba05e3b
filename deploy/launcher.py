"""Starts a whole mission on this machine as separate processes, watches it, tears it down.

Order: router+relay (on a free port it reports), GCS, every autopilot (on a MAVLink port it binds
and reports), every agent; once every agent reports ready (planners compiled), the world, whose start starts
the sim clock. Every child runs in its own session, so a Ctrl-C at
the terminal reaches only the launcher, which then stops the children in reverse order (SIGTERM,
then SIGKILL after a grace period), by the PIDs it started. If a child dies before the mission
ends, or the router, the agents or the mission take longer than their timeouts, the launcher names
it, tears everything down and fails. Every child carries the run id in its environment
(`protocol.transport.runtime.RUN_ENV`), and so do the processes it starts in turn.
`run_mission` then writes the results folder's summary (deploy/summary.py) and plots.
"""

from __future__ import annotations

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
from deploy.summary import print_summary, read_json, summarize
from protocol import keys
from protocol.errors import ConfigError, FlockSightError
from protocol.keys import RunNamespace
from protocol.messages import AgentReady, MissionStatus
from protocol.scenario import Scenario, role_of
from protocol.transport.bus import BusConfig, open_bus
from protocol.transport.ports import udp_endpoint_port
from protocol.transport.runtime import RUN_ENV, speed_label, write_json_atomic

log = logging.getLogger(__name__)

_TERM_GRACE_S = 8.0  # [wall s] between SIGTERM and SIGKILL
CLOCKS = ("lockstep", "realtime")


class LaunchError(FlockSightError):
    """The mission could not be run to its end; the message says which part failed."""


@dataclass(frozen=True)
class MissionConfig:
    scenario: Scenario
    poi_set: str | None = None
    speed: float = 0.0  # [-] at most this many sim s per wall s; 0: as fast as the processes go (lockstep only)
    clock: str = "lockstep"  # "lockstep": results independent of host and speed; "realtime": sim = wall x speed
    seed: int = 0
    out_dir: Path = Path("results/latest")
    team: tuple[str, ...] = ()
    mission_timeout_s: float = 3600.0  # [sim s] the GCS winds the mission up after this
    wall_timeout_s: float = 3600.0  # [wall s] the launcher gives up after this
    log_level: str = "warning"
    relay_loss: float = 0.0
    progress: bool = True
    planner: str = "scp"
    approve_plans: bool = True  # photographers fly only flights the GCS approved (strategic deconfliction)
    endpoint_timeout_s: float = 20.0  # [wall s] for the router or an autopilot to report its endpoint
    agents_ready_timeout_s: float = 300.0  # [wall s] for every agent to prepare (compile its planner)

    def __post_init__(self) -> None:
        if self.clock not in CLOCKS:
            raise ConfigError(f"--clock: must be one of {', '.join(CLOCKS)}, got {self.clock!r}")
        if not 0.0 <= self.speed <= 100.0 or (self.speed == 0.0 and self.clock == "realtime"):
            raise ConfigError(f"--speed: must be in (0, 100] (or max, under the lockstep clock), got {self.speed}")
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
        stop = stop if stop is not None else threading.Event()
        self.started_wall_s = time.time()
        self.router_endpoint = self._read_ready(self._start_router())
        common = ["--run", self.run_id, "--log-level", self.cfg.log_level, "--router", self.router_endpoint]
        self._start_gcs(common)
        # Each autopilot binds a free MAVLink port itself, keeps it and reports it (READY), and its
        # agent sends to it: a port chosen by binding it cannot be taken before the agent comes.
        autopilots = [self._start_autopilot(common, index, drone_id) for index, drone_id in enumerate(self.cfg.team)]
        for drone_id, autopilot in zip(self.cfg.team, autopilots):
            try:
                port = udp_endpoint_port(self._read_ready(autopilot))
            except ValueError as exc:
                raise LaunchError(f"{autopilot.name}: {exc}") from None
            self._start_agent(common, drone_id, port)
        # The clock starts with the world: only once every agent has prepared (e.g. compiled its
        # planner), so no drone spends mission time getting ready.
        if not self._wait_until_ready(stop):
            return
        self._start_world(common)

    def _start_router(self) -> Child:
        cfg = self.cfg
        args = ["--run", self.run_id, "--scenario", cfg.scenario.path, "--listen", "tcp/127.0.0.1:0"]
        args += ["--seed", str(cfg.seed), "--loss", str(cfg.relay_loss), "--log-level", cfg.log_level]
        if cfg.clock == "lockstep":
            args += ["--lockstep", speed_label(cfg.speed), "--out", str(cfg.out_dir)]
        return self._spawn("router", "sim.router", args, capture_stdout=True)

    def _start_gcs(self, common: list[str]) -> Child:
        cfg = self.cfg
        args = ["--scenario", cfg.scenario.path, "--team", ",".join(cfg.team), "--out", str(cfg.out_dir)]
        args += ["--mission-timeout", str(cfg.mission_timeout_s)] + (
            ["--approve-plans"] if cfg.approve_plans else ["--no-approve-plans"]
        )
        return self._spawn("gcs", "gcs", common + args)

    def _start_autopilot(self, common: list[str], index: int, drone_id: str) -> Child:
        spec = self.cfg.scenario.drone(drone_id)
        start = ",".join(f"{c:.3f}" for c in spec.start_W)
        args = ["--drone-id", drone_id, "--mavlink-listen", "0", f"--start={start}"]
        args += [f"--yaw-rad={spec.yaw_rad:.6f}", f"--sysid={index + 1}", "--seed", str(self.cfg.seed)]
        return self._spawn(f"autopilot-{drone_id}", "sim.autopilot.node", common + args, capture_stdout=True)

    def _start_agent(self, common: list[str], drone_id: str, autopilot_port: int) -> Child:
        cfg = self.cfg
        args = ["--id", drone_id, "--autopilot-port", str(autopilot_port), "--scenario", cfg.scenario.path]
        args += ["--team", ",".join(cfg.team)]
        if role_of(drone_id) == "photographer":
            args += ["--planner", cfg.planner]
        return self._spawn(drone_id, f"agents.{role_of(drone_id)}", common + args)

    def _start_world(self, common: list[str]) -> Child:
        cfg = self.cfg
        args = ["--scenario", cfg.scenario.path, "--out", str(cfg.out_dir)]
        args += ["--lockstep"] if cfg.clock == "lockstep" else ["--speed", str(cfg.speed)]
        pois = ["--pois", cfg.poi_set] if cfg.poi_set else []
        return self._spawn("world", "sim.world", common + args + pois)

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
            f"FlockSight run {launcher.run_id}: {cfg.scenario.name}, team {', '.join(cfg.team)}, "
            f"{cfg.clock} clock, speed {speed_label(cfg.speed)}, results in {cfg.out_dir}",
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
