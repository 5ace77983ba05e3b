"""Start and stop standalone autopilot processes (tests, benchmarks, local tools).

Processes are started with `subprocess` (never fork) and stopped by their own PID only.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from protocol.ports import free_udp_port, udp_port_is_free  # noqa: F401  (re-exported for tests and tools)

REPO_ROOT = Path(__file__).resolve().parents[2]


class StandaloneAutopilot:
    """``python -m sim.autopilot --standalone`` as a context manager; stderr goes to a file."""

    def __init__(self, port: int, *, speed: float = 1.0, model: str | None = None,
                 start: tuple[float, float, float] | None = None, yaw_deg: float | None = None,
                 sysid: int = 1, drone_id: str | None = None, log_level: str = "INFO",
                 epoch_wall_s: float | None = None,
                 extra_args: tuple[str, ...] = ()) -> None:
        self.port = port
        args = [sys.executable, "-m", "sim.autopilot", "--standalone", "--mavlink-port", str(port),
                "--speed", repr(float(speed)), "--sysid", str(sysid), "--log-level", log_level]
        if model:
            args += ["--model", model]
        if start is not None:
            args += ["--start", ",".join(repr(float(c)) for c in start)]
        if yaw_deg is not None:
            args += ["--yaw-deg", repr(float(yaw_deg))]
        if drone_id:
            args += ["--drone-id", drone_id]
        if epoch_wall_s is not None:
            args += ["--epoch-wall-s", repr(float(epoch_wall_s))]
        self.args = args + list(extra_args)
        self.proc: subprocess.Popen | None = None
        self._err = tempfile.TemporaryFile(mode="w+b")

    @property
    def pid(self) -> int:
        assert self.proc is not None
        return self.proc.pid

    def start(self) -> "StandaloneAutopilot":
        env = dict(os.environ)
        env["PYTHONPATH"] = str(REPO_ROOT) + os.pathsep + env.get("PYTHONPATH", "")
        env["MAVLINK20"] = "1"
        self.proc = subprocess.Popen(self.args, cwd=str(REPO_ROOT), env=env,
                                     stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                     stderr=self._err)
        return self

    def stop(self, timeout_s: float = 5.0) -> int | None:
        """SIGTERM this process (by PID), wait, SIGKILL if it does not exit; returns its code."""
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            try:
                os.kill(self.proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                os.kill(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout_s)
        return self.proc.returncode

    def stderr_text(self) -> str:
        self._err.flush()
        self._err.seek(0)
        return self._err.read().decode("utf-8", "replace")

    def __enter__(self) -> "StandaloneAutopilot":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
        self._err.close()
