"""Start and stop standalone autopilot processes (tests, benchmarks, local tools).

Processes are started with `subprocess` (never fork) and stopped by their own PID only.
"""

from __future__ import annotations

import os
import re
import select
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from protocol.transport.ports import udp_endpoint_port, udp_port_is_free  # noqa: F401  (re-exported for tests and tools)

REPO_ROOT = Path(__file__).resolve().parents[2]
READY_TIMEOUT_S = 20.0  # [wall s] for a listening autopilot to report its port


class StandaloneAutopilot:
    """``python -m sim.autopilot --standalone`` as a context manager; stderr goes to a file.

    ``StandaloneAutopilot()`` (no port): the autopilot binds a free port itself and reports it;
    once started, `port` is that port and a client sends to it (``Vehicle.connect(
    autopilot_port=ap.port)``, pymavlink ``udpout``). ``StandaloneAutopilot(P)``: the PX4
    convention, the client listens on P and the autopilot sends there.
    """

    def __init__(
        self,
        port: int | None = None,
        *,
        speed: float = 1.0,
        model: str | None = None,
        start: tuple[float, float, float] | None = None,
        yaw_deg: float | None = None,
        sysid: int = 1,
        drone_id: str | None = None,
        log_level: str = "INFO",
        epoch_wall_s: float | None = None,
        extra_args: tuple[str, ...] = (),
    ) -> None:
        self.listens = port is None
        self.port: int | None = port
        where = ["--mavlink-listen", "0"] if self.listens else ["--mavlink-port", str(port)]
        args = [
            sys.executable,
            "-m",
            "sim.autopilot",
            "--standalone",
            *where,
            "--speed",
            repr(float(speed)),
            "--sysid",
            str(sysid),
            "--log-level",
            log_level,
        ]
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

    def start(self) -> StandaloneAutopilot:
        """Start the process; a listening one is waited for until it reports its port."""
        self.spawn()
        if self.listens:
            self.wait_port()
        return self

    def spawn(self) -> StandaloneAutopilot:
        """Start the process and return at once (`wait_port` then reads a listening one's port)."""
        env = dict(os.environ)
        env["PYTHONPATH"] = str(REPO_ROOT) + os.pathsep + env.get("PYTHONPATH", "")
        env["MAVLINK20"] = "1"
        self.proc = subprocess.Popen(
            self.args,
            cwd=str(REPO_ROOT),
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE if self.listens else subprocess.DEVNULL,
            stderr=self._err,
        )
        return self

    def wait_port(self, timeout_s: float = READY_TIMEOUT_S) -> int:
        """The port a listening autopilot bound, from its READY line; RuntimeError (and the
        process stopped) if it does not report one in time."""
        try:
            self.port = udp_endpoint_port(self._ready_line(timeout_s).removeprefix("READY "))
        except (RuntimeError, ValueError) as exc:
            self.stop()
            raise RuntimeError(f"standalone autopilot: {exc}; stderr: {self.stderr_text()[-1500:]}") from None
        return self.port

    def _ready_line(self, timeout_s: float) -> str:
        assert self.proc is not None and self.proc.stdout is not None
        fd = self.proc.stdout.fileno()
        deadline = time.monotonic() + timeout_s
        line = b""
        while not line.endswith(b"\n"):
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([fd], [], [], left)[0]:
                raise RuntimeError(f"no READY line within {timeout_s:.0f} s")
            chunk = os.read(fd, 256)
            if not chunk:
                raise RuntimeError(f"exited with code {self.proc.wait()} before reporting its port")
            line += chunk
        text = line.decode(errors="replace").strip()
        if not text.startswith("READY "):
            raise RuntimeError(f"expected 'READY udp://HOST:PORT' on stdout, got {text!r}")
        return text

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
        if self.proc.stdout is not None:
            self.proc.stdout.close()
        return self.proc.returncode

    def stderr_text(self) -> str:
        self._err.flush()
        self._err.seek(0)
        return self._err.read().decode("utf-8", "replace")

    def event_times(self, pattern: str) -> list[float]:
        """Sim times [s] of the autopilot's logged events whose text matches `pattern` (a regex),
        from its ``[<drone> t=<sim s>] <text>`` lines (mode changes need log level INFO; failsafes
        are logged at WARNING too): when something happened on the vehicle's own clock."""
        found = []
        for m in re.finditer(r"\[\S+ t=(-?[0-9.]+)\] (.*)", self.stderr_text()):
            if re.search(pattern, m.group(2)):
                found.append(float(m.group(1)))
        return found

    def __enter__(self) -> StandaloneAutopilot:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
        self._err.close()
