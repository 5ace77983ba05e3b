"""The launcher tears a mission down cleanly when a process dies or the user presses Ctrl-C."""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import pytest

from tests.multiprocess.conftest import ROOT, pids_mentioning


def _start_mission(out) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen([sys.executable, "-m", "deploy", "run", "--scenario", "small", "--speed", "4",
                             "--out", str(out), "--timeout", "200"], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    first = proc.stdout.readline()
    match = re.search(r"FlockSight run (\S+):", first)
    assert match, first
    return proc, match.group(1)


def _wait_for(pred, timeout_s: float) -> bool:
    end = time.time() + timeout_s
    while time.time() < end:
        if pred():
            return True
        time.sleep(0.2)
    return False


@pytest.mark.timeout(120)
def test_a_killed_agent_is_named_and_everything_stops(tmp_path):
    proc, run = _start_mission(tmp_path / "r")
    try:
        def victim() -> list[int]:
            return [p for p in pids_mentioning(run) if b"--id\0photographer-2" in open(f"/proc/{p}/cmdline", "rb").read()]
        assert _wait_for(lambda: victim() != [], 30.0), "photographer-2 never started"
        time.sleep(3.0)
        os.kill(victim()[0], signal.SIGKILL)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1
    assert "photographer-2 exited with code -9 before the mission ended" in err
    assert "Traceback" not in err
    assert pids_mentioning(run) == []


@pytest.mark.timeout(120)
def test_ctrl_c_stops_every_process(tmp_path):
    proc, run = _start_mission(tmp_path / "r")
    try:
        assert _wait_for(lambda: len(pids_mentioning(run)) >= 9, 30.0), "the mission never fully started"
        time.sleep(2.0)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1
    assert "interrupted" in err
    assert "Traceback" not in err + out
    assert pids_mentioning(run) == []
    assert (tmp_path / "r" / "summary.json").exists()
