"""Starting real FlockSight processes and ending every process a test is responsible for (by PID,
by process group, or by the run id every process of a run carries in its environment).

Used by the fixtures of conftest.py and by tests elsewhere."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

from protocol.transport.ports import udp_endpoint_port
from protocol.transport.runtime import RUN_ENV

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "deploy" / "scenarios"

LAUNCHER_GRACE_S = 40.0  # [wall s] the launcher stops its children itself (8 s grace each, then SIGKILL)
_RUN_GRACE_S = 10.0  # [wall s] between SIGTERM and SIGKILL for what the launcher left behind
GONE_WAIT_S = 10.0  # [wall s] for SIGKILLed processes to disappear


def child_env(**extra: str) -> dict[str, str]:
    """The environment of a process a test starts: unbuffered, and without a run mark this test
    process may have inherited (a started process is marked by its own `--run`)."""
    env = {k: v for k, v in os.environ.items() if k != RUN_ENV}
    env.update(PYTHONUNBUFFERED="1", MAVLINK20="1", **extra)
    return env


def run_processes(run: str) -> dict[int, str]:
    """Every live process of run `run`: {pid: command line}.

    A process belongs to the run if its environment holds RUN_ENV=<run> (the launcher's children
    and everything they start: the photographer's planning child, multiprocessing's resource
    tracker) or its command line has `--run <run>` (a process started by hand: /proc shows the
    environment it was started with, not the mark it set itself). Zombies are not counted."""
    marker = f"{RUN_ENV}={run}".encode()
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]  # the name may hold spaces
            args = (entry / "cmdline").read_bytes().split(b"\0")
            environ = (entry / "environ").read_bytes().split(b"\0")
        except (OSError, IndexError):  # gone meanwhile, or not ours to read
            continue
        names_run = (
            any(a == b"--run" and b == run.encode() for a, b in zip(args, args[1:])) or f"--run={run}".encode() in args
        )
        if state != "Z" and (marker in environ or names_run):
            found[int(entry.name)] = b" ".join(args).decode(errors="replace").strip()
    return found


def pids_mentioning(run: str) -> list[int]:
    """PIDs of every live process of `run` (tests written before `run_processes` use this)."""
    return sorted(run_processes(run))


def end_run(run: str, grace_s: float = _RUN_GRACE_S) -> dict[int, str]:
    """End every process of `run`: SIGTERM by PID (again for any that appears meanwhile), SIGKILL
    after `grace_s` for those still alive. Returns every process it signalled: {pid: command line}."""
    signalled: dict[int, str] = {}
    deadline = time.monotonic() + grace_s
    sig = signal.SIGTERM
    while found := run_processes(run):
        if time.monotonic() > deadline:
            if sig == signal.SIGKILL:
                break  # the caller's check names what is left
            sig, deadline = signal.SIGKILL, time.monotonic() + GONE_WAIT_S
            signalled.update(found)
            for pid in found:
                _signal(pid, sig)
        for pid in found.keys() - signalled.keys():
            signalled[pid] = found[pid]
            _signal(pid, sig)
        time.sleep(0.1)
    return signalled


def _signal(pid: int, sig: int) -> None:
    try:
        os.kill(pid, sig)
    except ProcessLookupError:
        pass


def end_group(pgid: int, grace_s: float = 5.0) -> None:
    """End what is left of a process group (e.g. a planning child whose parent was stopped):
    SIGTERM, then SIGKILL after `grace_s`."""
    for sig, wait_s in ((signal.SIGTERM, grace_s), (signal.SIGKILL, GONE_WAIT_S)):
        try:
            os.killpg(pgid, sig)
        except ProcessLookupError:
            return
        end = time.monotonic() + wait_s
        while time.monotonic() < end:
            try:
                os.killpg(pgid, 0)
            except ProcessLookupError:
                return
            time.sleep(0.05)


def assert_nothing_left(run: str, within_s: float = 0.0) -> None:
    """Fail, naming each PID and command line, if a process of `run` is still alive after `within_s`
    (a process that is ending, e.g. a resource tracker whose last user just exited, gets that long)."""
    end = time.monotonic() + within_s
    while (left := run_processes(run)) and time.monotonic() < end:
        time.sleep(0.1)
    assert not left, f"processes of run {run} left behind: {describe(left)}"


def describe(processes: dict[int, str]) -> str:
    return "; ".join(f"{pid}: {cmd[:200]}" for pid, cmd in sorted(processes.items()))


def wait_for(pred: Callable[[], object], timeout_s: float, what: str, period_s: float = 0.2) -> object:
    """Poll `pred` until it returns something truthy (returned) or fail after `timeout_s`."""
    end = time.monotonic() + timeout_s
    while True:
        value = pred()
        if value:
            return value
        if time.monotonic() > end:
            raise AssertionError(f"{what}: not within {timeout_s:g} s")
        time.sleep(period_s)


def read_ready(p: subprocess.Popen, what: str, timeout_s: float = 30.0) -> str:
    """The endpoint of the `READY <endpoint>` line a router or autopilot prints first on stdout."""
    line: list[str] = []
    t = threading.Thread(target=lambda: line.append(p.stdout.readline().decode().strip()), daemon=True)
    t.start()
    t.join(timeout_s)
    assert line and line[0].startswith("READY "), f"{what} did not report READY: {line}"
    return line[0].split(" ", 1)[1]


class Processes:
    """Starts processes (each in its own session) and, at teardown, ends every one by PID, then
    whatever each left in its process group (what it started itself, e.g. a planning child)."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self.started: list[tuple[str, subprocess.Popen]] = []

    def start(self, name: str, module: str, *args: str, stdout_pipe: bool = False) -> subprocess.Popen:
        log = open(self.log_dir / f"{name}.log", "wb")
        p = subprocess.Popen(
            [sys.executable, "-m", module, *args],
            cwd=ROOT,
            env=child_env(),
            stdout=subprocess.PIPE if stdout_pipe else log,
            stderr=log,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
        self.started.append((name, p))
        return p

    def start_router(self, run: str, scenario: str = "small.json", *extra: str) -> tuple[subprocess.Popen, str]:
        p = self.start(
            f"router-{run}",
            "sim.router",
            "--run",
            run,
            "--scenario",
            str(SCENARIOS / scenario),
            "--listen",
            "tcp/127.0.0.1:0",
            *extra,
            stdout_pipe=True,
        )
        return p, read_ready(p, "the router")

    def start_autopilot(self, drone_id: str, *args: str) -> tuple[subprocess.Popen, int]:
        """An attached autopilot (`sim.autopilot.node`) on a MAVLink port it binds and reports, as the
        launcher starts it; returns it and that port (for the agent's `--autopilot-port`)."""
        p = self.start(
            f"autopilot-{drone_id}",
            "sim.autopilot.node",
            "--drone-id",
            drone_id,
            "--mavlink-listen",
            "0",
            *args,
            stdout_pipe=True,
        )
        return p, udp_endpoint_port(read_ready(p, f"autopilot-{drone_id}"))

    def stop_all(self) -> None:
        for _name, p in reversed(self.started):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        deadline = time.time() + 10.0
        for _name, p in self.started:
            try:
                p.wait(timeout=max(0.1, deadline - time.time()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5.0)
            if p.stdout is not None:
                p.stdout.close()
        for _name, p in self.started:  # each was a session leader: its group id is its PID
            end_group(p.pid)
