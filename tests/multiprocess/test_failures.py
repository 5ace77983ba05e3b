"""The launcher tears a mission down cleanly when a process dies or the user presses Ctrl-C."""

from __future__ import annotations

import os
import signal

import pytest

from tests.multiprocess.conftest import assert_nothing_left, run_processes

MISSION = ("--scenario", "small", "--speed", "4", "--timeout", "200")


def _agent_pid(run: str, drone_id: str) -> int | None:
    """The agent process itself (its planning child has no --id on its command line)."""
    return next((pid for pid, cmd in run_processes(run).items() if f" --id {drone_id} " in f" {cmd} "), None)


@pytest.mark.timeout(300)
def test_a_killed_agent_is_named_and_everything_stops(mission):
    m = mission(*MISSION)
    m.wait_for(lambda: m.flying("photographer-2"), 240, "photographer-2 in the air")
    victim = _agent_pid(m.run, "photographer-2")
    assert victim is not None, run_processes(m.run)
    os.kill(victim, signal.SIGKILL)
    assert m.wait(timeout_s=60) == 1
    assert "photographer-2 exited with code -9 before the mission ended" in m.stderr
    assert "Traceback" not in m.stderr
    assert_nothing_left(m.run, within_s=10.0)  # its planning child ends with it, the others by the launcher


@pytest.mark.timeout(300)
def test_ctrl_c_stops_every_process(mission):
    m = mission(*MISSION)
    m.wait_for(lambda: m.flying("photographer-1") and m.flying("explorer-1"), 240, "the mission in flight")
    m.proc.send_signal(signal.SIGINT)
    assert m.wait(timeout_s=60) == 1
    assert "interrupted" in m.stderr
    assert "Traceback" not in m.stderr + m.stdout
    assert_nothing_left(m.run, within_s=10.0)
    assert (m.out / "summary.json").exists()
