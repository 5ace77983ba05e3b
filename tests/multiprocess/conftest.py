"""Fixtures that start real FlockSight processes and end every process they are responsible for.

- `procs`: single processes (a router, a world, a GCS ...) started by the test, each in its own
  session; at teardown each is stopped by PID, then whatever it started itself (its process group).
- `mission`: whole missions, `python -m deploy run ...`; see `Mission` for the API.
- `run_processes(run)`: every live process of a run, found by the run id in its environment
  (`protocol.transport.runtime.RUN_ENV`, which the launcher and every entry point set and every child
  inherits) or on its command line. `end_run(run)` ends them all.
"""

from __future__ import annotations

import secrets
from pathlib import Path

import pytest

from tests.multiprocess.mission import Mission, finished_mission, load_result
from tests.multiprocess.processes import (
    SCENARIOS,
    Processes,
    assert_nothing_left,
    end_run,
    read_ready,
    run_processes,
    wait_for,
)

__all__ = [
    "SCENARIOS",
    "Mission",
    "Processes",
    "assert_nothing_left",
    "end_run",
    "finished_mission",
    "load_result",
    "read_ready",
    "run_processes",
    "wait_for",
]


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
