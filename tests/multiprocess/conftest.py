"""Fixtures that start real FlockSight processes and stop exactly the ones they started."""
from __future__ import annotations

import os
import secrets
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "deploy" / "scenarios"


class Processes:
    """Starts processes (each in its own session) and, at teardown, ends every one by PID."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self.started: list[tuple[str, subprocess.Popen]] = []

    def start(self, name: str, module: str, *args: str, stdout_pipe: bool = False) -> subprocess.Popen:
        log = open(self.log_dir / f"{name}.log", "wb")
        env = dict(os.environ, PYTHONUNBUFFERED="1", MAVLINK20="1")
        p = subprocess.Popen([sys.executable, "-m", module, *args], cwd=ROOT, env=env,
                             stdout=subprocess.PIPE if stdout_pipe else log, stderr=log,
                             stdin=subprocess.DEVNULL, start_new_session=True)
        self.started.append((name, p))
        return p

    def start_router(self, run: str, scenario: str = "small.json", *extra: str) -> tuple[subprocess.Popen, str]:
        p = self.start(f"router-{run}", "sim.router", "--run", run, "--scenario", str(SCENARIOS / scenario),
                       "--listen", "tcp/127.0.0.1:0", *extra, stdout_pipe=True)
        line: list[str] = []
        t = threading.Thread(target=lambda: line.append(p.stdout.readline().decode().strip()), daemon=True)
        t.start()
        t.join(20.0)
        assert line and line[0].startswith("READY "), f"router did not start: {line}"
        return p, line[0].split(" ", 1)[1]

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


def pids_mentioning(text: str) -> list[int]:
    """PIDs of live processes whose command line contains `text` (a run id or an out dir)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            state = (entry / "stat").read_text().split()[2]
        except OSError:
            continue
        if text in cmdline and state != "Z":
            found.append(int(entry.name))
    return found
