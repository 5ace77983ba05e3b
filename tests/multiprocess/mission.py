"""A whole mission, `python -m deploy run ...`, as tests start, watch and end it."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

from tests.multiprocess.processes import (
    GONE_WAIT_S,
    LAUNCHER_GRACE_S,
    ROOT,
    assert_nothing_left,
    child_env,
    end_run,
    wait_for,
)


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
                self.proc.wait(timeout=LAUNCHER_GRACE_S)
            except subprocess.TimeoutExpired:  # its session holds it alone: its children have their own
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=GONE_WAIT_S)
        for t in self._readers:
            t.join(10.0)
        if self.run is None:  # its first line may not have been read yet
            self.wait_for_run_id(timeout_s=0.0)
        self._ended = end_run(self.run) if self.run is not None else {}
        if check and self.run is not None:
            assert_nothing_left(self.run)
        return self._ended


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


SMALL_TEAM_PROCESSES = {
    "router",
    "world",
    "gcs",
    "autopilot-explorer-1",
    "explorer-1",
    "autopilot-photographer-1",
    "photographer-1",
    "autopilot-photographer-2",
    "photographer-2",
}  # every process a mission of the small scenario starts


def assert_every_process_exited_cleanly(summary: dict, expected: set[str] = SMALL_TEAM_PROCESSES) -> None:
    """The summary names exactly the processes the launcher started, each exited 0 by itself."""
    assert set(summary["exit_codes"]) == expected
    assert all(code == 0 for code in summary["exit_codes"].values()), summary["exit_codes"]
