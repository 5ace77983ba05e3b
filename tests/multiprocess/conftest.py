"""Fixtures that start real FlockSight processes and end every process they are responsible for.

- `procs`: single processes (a router, a world, a GCS ...) started by the test, each in its own
  session; at teardown each is stopped by PID, then whatever it started itself (its process group).
- `mission`: whole missions, `python -m deploy run ...`; see `Mission` for the API.
- `run_processes(run)`: every live process of a run, found by the run id in its environment
  (`protocol.transport.runtime.RUN_ENV`, which the launcher and every entry point set and every child
  inherits) or on its command line. `end_run(run)` ends them all.
"""

from __future__ import annotations

import json
import os
import re
import secrets
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from protocol.transport.ports import udp_endpoint_port
from protocol.transport.runtime import RUN_ENV

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "deploy" / "scenarios"

_LAUNCHER_GRACE_S = 40.0  # [wall s] the launcher stops its children itself (8 s grace each, then SIGKILL)
_RUN_GRACE_S = 10.0  # [wall s] between SIGTERM and SIGKILL for what the launcher left behind
_GONE_WAIT_S = 10.0  # [wall s] for SIGKILLed processes to disappear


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
            sig, deadline = signal.SIGKILL, time.monotonic() + _GONE_WAIT_S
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
    for sig, wait_s in ((signal.SIGTERM, grace_s), (signal.SIGKILL, _GONE_WAIT_S)):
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


@pytest.fixture
def procs(tmp_path):
    group = Processes(tmp_path)
    try:
        yield group
    finally:
        group.stop_all()


@pytest.fixture
def run_id() -> str:
    return f"t{secrets.token_hex(4)}"


class Mission:
    """A whole mission, `python -m <module> run --out OUT ARGS...`, in a session of its own.

    Start one with the `mission` fixture, or as a context manager (e.g. in a module-scoped
    fixture); both end it the same way::

        def test_something(mission):
            m = mission("--scenario", "small", "--speed", "4", "--timeout", "200")
            m.wait_for_line(r"every agent ready", timeout_s=300)  # a launcher stdout line (regex)
            m.wait_for(lambda: m.flying("photographer-2"), 120, "photographer-2 flying")
            assert m.wait(timeout_s=250) == 0                     # the launcher's exit code
            assert m.summary()["collisions"] == 0                 # OUT/summary.json
            assert_nothing_left(m.run, within_s=10)              # the launcher's own teardown

        with Mission(tmp / "results", "--scenario", "small") as m:
            ...

    The fixture passes `--out` (a fresh folder under tmp_path, or `out=`); give the other launcher
    arguments (`--planner astar`, `--scenario FILE` ...). Outside tests/multiprocess, import the
    fixture: `from tests.multiprocess.conftest import mission  # noqa: F401`.

    Attributes: `proc` (the launcher's Popen), `run` (the run id of its first line), `out` (the
    results folder), `stdout_lines` / `stderr_lines` (read while it runs; `stdout` / `stderr` join
    them), `returncode`; `recording()` is the world's recording so far, `flying(drone)` whether it
    has recorded that drone in the air, `summary()` OUT/summary.json. `module` and `env` let a test
    run the launcher with some children faked (tests/deploy/launcher_driver.py).

    `end()` is what teardown does whether the test passed, failed or timed out: it ends the
    launcher (SIGTERM, which lets it stop its children itself; SIGKILL after a grace), then every
    process still marked with the run id (the launcher's children, their planning children and
    resource trackers: SIGTERM, then SIGKILL, by PID), and then fails if any process of the run is
    still alive, naming each PID and command line. It returns the processes it had to end once
    the launcher was gone ({pid: command line}); a second call returns the same and does nothing.
    """

    def __init__(self, out: Path, *args: str, module: str = "deploy", env: dict[str, str] | None = None) -> None:
        self.out = Path(out)
        self.run: str | None = None
        self.stdout_lines: list[str] = []
        self.stderr_lines: list[str] = []
        self._changed = threading.Condition()
        self._ended: dict[int, str] | None = None
        self.proc = subprocess.Popen(
            [sys.executable, "-m", module, "run", "--out", str(self.out), *args],
            cwd=ROOT,
            env=child_env(**(env or {})),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        self._readers = [
            threading.Thread(target=self._read, args=(stream, lines), daemon=True)
            for stream, lines in ((self.proc.stdout, self.stdout_lines), (self.proc.stderr, self.stderr_lines))
        ]
        for t in self._readers:
            t.start()

    def __enter__(self) -> Mission:
        try:
            self.wait_for_run_id()
        except BaseException:
            self.end(check=False)
            raise
        return self

    def __exit__(self, *_exc) -> None:
        self.end()

    # ---- while it runs ----------------------------------------------------------------------------
    def _read(self, stream, lines: list[str]) -> None:
        for line in stream:
            with self._changed:
                lines.append(line.rstrip("\n"))
                self._changed.notify_all()
        with self._changed:
            self._changed.notify_all()

    @property
    def stdout(self) -> str:
        return "\n".join(self.stdout_lines)

    @property
    def stderr(self) -> str:
        return "\n".join(self.stderr_lines)

    @property
    def returncode(self) -> int | None:
        return self.proc.poll()

    def wait_for_run_id(self, timeout_s: float = 120.0) -> str | None:
        """The run id from the launcher's first line (None if it exited without one, e.g. bad input)."""
        match = self.wait_for_line(r"^FlockSight run (\S+):", timeout_s, fail_on_exit=False)
        self.run = match.group(1) if match else None
        return self.run

    def wait_for_line(self, pattern: str, timeout_s: float, fail_on_exit: bool = True) -> re.Match | None:
        """The first launcher stdout line matching `pattern`, waiting for it up to `timeout_s`.
        Fails if it does not come in time or the launcher's output ends first (unless
        `fail_on_exit` is false: then None)."""
        regex = re.compile(pattern)
        end = time.monotonic() + timeout_s
        with self._changed:
            while True:
                match = next((m for m in map(regex.search, self.stdout_lines) if m), None)
                if match:
                    return match
                if not self._readers[0].is_alive():
                    if not fail_on_exit:
                        return None
                    raise AssertionError(
                        f"the launcher's output ended without a line matching {pattern!r}:\n"
                        f"{self.stdout[-2000:]}\n{self.stderr[-2000:]}"
                    )
                if time.monotonic() > end:
                    raise AssertionError(
                        f"no launcher line matching {pattern!r} within {timeout_s:g} s:\n{self.stdout[-2000:]}"
                    )
                self._changed.wait(min(1.0, max(0.01, end - time.monotonic())))

    def wait_for(self, pred: Callable[[], object], timeout_s: float, what: str, while_running: bool = True):
        """Poll `pred` until truthy (returned); fail after `timeout_s`, or at once if the launcher
        exits first while `while_running`."""

        def check():
            value = pred()
            if not value and while_running and self.proc.poll() is not None:
                raise AssertionError(
                    f"{what}: the launcher exited ({self.proc.returncode}) first:\n{self.stderr[-2000:]}"
                )
            return value

        return wait_for(check, timeout_s, what)

    def wait(self, timeout_s: float) -> int:
        """The launcher's exit code, waiting up to `timeout_s` for it to exit by itself."""
        try:
            code = self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"the launcher did not exit within {timeout_s:g} s:\n{self.stdout[-2000:]}") from None
        for t in self._readers:
            t.join(10.0)
        return code

    def recording(self) -> list[dict]:
        """The world's recording so far (OUT/recording.jsonl, streamed while it runs)."""
        try:
            text = (self.out / "recording.jsonl").read_text()
        except FileNotFoundError:
            return []
        rows = []
        for line in text.splitlines():
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:  # the line being written
                pass
        return rows

    def flying(self, drone_id: str) -> bool:
        """Whether the world has recorded `drone_id` in the air."""
        return any(
            r.get("kind") == "state" and r.get("drone_id") == drone_id and r.get("in_air") for r in self.recording()
        )

    def summary(self) -> dict:
        return json.loads((self.out / "summary.json").read_text())

    # ---- teardown -------------------------------------------------------------------------------
    def end(self, check: bool = True) -> dict[int, str]:
        if self._ended is not None:
            return self._ended
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)  # lets the launcher stop its children in order
            try:
                self.proc.wait(timeout=_LAUNCHER_GRACE_S)
            except subprocess.TimeoutExpired:  # its session holds it alone: its children have their own
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=_GONE_WAIT_S)
        for t in self._readers:
            t.join(10.0)
        if self.run is None:  # its first line may not have been read yet
            self.wait_for_run_id(timeout_s=0.0)
        self._ended = end_run(self.run) if self.run is not None else {}
        if check and self.run is not None:
            assert_nothing_left(self.run)
        return self._ended


@pytest.fixture
def mission(tmp_path):
    """Start missions: `mission(*launcher_args, out=None, module="deploy", env=None) -> Mission`.
    Each is ended at teardown (see `Mission.end`), which fails the test if anything of it is left."""
    started: list[Mission] = []

    def start(
        *args: str, out: Path | None = None, module: str = "deploy", env: dict[str, str] | None = None
    ) -> Mission:
        m = Mission(out or tmp_path / f"results-{len(started)}", *args, module=module, env=env)
        started.append(m)
        m.wait_for_run_id()
        return m

    yield start
    problems = []
    for m in started:
        try:
            m.end()
        except AssertionError as exc:
            problems.append(str(exc))
    assert not problems, "\n".join(problems)


def finished_mission(out: Path, *args: str, timeout_s: float = 280.0):
    """A module-scoped fixture's body: run the mission to its end, yield it, end whatever is left.

    @pytest.fixture(scope="module")
    def mission(tmp_path_factory):
        yield from finished_mission(tmp_path_factory.mktemp("small") / "results", "--scenario", "small")
    """
    with Mission(out, *args) as m:
        m.wait(timeout_s=timeout_s)
        yield m


def load_result(out: Path, name: str) -> dict:
    """A JSON file of a results folder (summary.json, gcs_ledger.json, world_report.json)."""
    return json.loads((out / name).read_text())
