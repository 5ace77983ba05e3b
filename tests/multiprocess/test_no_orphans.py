"""A mission abandoned mid-flight leaves no process of its run behind: the `mission` fixture ends
the launcher, then every process marked with the run id, and fails if any is left. These tests
stop waiting half-way, as a test that times out or fails does, and let the fixture prove it."""

from __future__ import annotations

import os
import signal

import pytest

from protocol.transport.runtime import RUN_ENV
from tests.multiprocess.conftest import SCENARIOS, assert_nothing_left, run_processes, wait_for

MISSION = ("--scenario", "small", "--speed", "4", "--timeout", "200")
PHOTOGRAPHERS = ("photographer-1", "photographer-2")


def _in_flight(m) -> None:
    m.wait_for(lambda: all(m.flying(d) for d in PHOTOGRAPHERS), 240, "both photographers in the air")


def _helpers(processes: dict[int, str]) -> tuple[list[int], list[int]]:
    """The planning children and resource trackers among `processes` (they carry no --run)."""
    planning = [pid for pid, cmd in processes.items() if "multiprocessing.spawn import spawn_main" in cmd]
    trackers = [pid for pid, cmd in processes.items() if "multiprocessing.resource_tracker" in cmd]
    return planning, trackers


@pytest.mark.timeout(300)
def test_a_mission_abandoned_in_flight_is_ended_by_the_fixture(mission):
    m = mission(*MISSION)
    _in_flight(m)
    planning, trackers = _helpers(run_processes(m.run))
    assert len(planning) == len(PHOTOGRAPHERS) and trackers, "every planning child and tracker is marked"
    for pid in planning + trackers:
        assert f"{RUN_ENV}={m.run}".encode() in open(f"/proc/{pid}/environ", "rb").read().split(b"\0")
    # The test stops here, as one that fails or times out would: the fixture's teardown must end
    # the launcher, its children, their planning children and trackers, and check none is left.


@pytest.mark.timeout(300)
def test_a_launcher_killed_outright_leaves_orphans_that_the_fixture_ends(mission):
    m = mission(*MISSION)
    _in_flight(m)
    os.kill(m.proc.pid, signal.SIGKILL)  # no clean-up of its own runs: its children live on
    assert m.wait(timeout_s=30) == -signal.SIGKILL
    orphans = run_processes(m.run)
    names = " ".join(orphans.values())
    assert all(f"--id {d}" in names for d in PHOTOGRAPHERS) and "-m sim.world" in names and "-m gcs" in names, names
    planning, trackers = _helpers(orphans)
    assert len(planning) == len(PHOTOGRAPHERS) and trackers, names
    ended = m.end()  # what the fixture's teardown does; it fails if anything of the run is left
    assert set(orphans) <= set(ended), "the fixture ended every orphan itself"
    assert run_processes(m.run) == {}


def _environ(pid: int) -> list[bytes]:
    return open(f"/proc/{pid}/environ", "rb").read().split(b"\0")


@pytest.mark.timeout(240)
def test_a_photographer_started_alone_marks_its_planning_child_and_procs_ends_its_group(procs, run_id):
    _router, endpoint = procs.start_router(run_id)
    photographer = procs.start(
        "photographer-1",
        "agents.photographer",
        "--run",
        run_id,
        "--router",
        endpoint,
        "--id",
        "photographer-1",
        "--mavlink-port",
        "14590",  # not bound before a clock
        "--scenario",
        str(SCENARIOS / "small.json"),
    )
    planning = wait_for(lambda: _helpers(run_processes(run_id))[0], 180, "the photographer's planning child")
    marker = f"{RUN_ENV}={run_id}".encode()
    # Marked by the photographer itself (`flocksight photographer --run ...`): its own /proc environ
    # predates the mark, its children inherit it.
    assert marker in _environ(planning[0]) and marker not in _environ(photographer.pid)
    os.kill(photographer.pid, signal.SIGKILL)  # it cannot close its planning process
    photographer.wait(timeout=10)
    procs.stop_all()  # ends what is left in each started process's group
    assert_nothing_left(run_id)
