"""What every FlockSight process does the same way: arguments, logging, signals, the sim clock.

Entry points stay thin (parse, load, log, open the bus, call `run`); this module holds the pieces
they share so no process re-derives them.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn, Protocol

from protocol import keys, topics
from protocol.clock import SimClock
from protocol.errors import ConfigError, FlockSightError
from protocol.transport.bus import Bus
from protocol.transport.lockstep import LockstepClock

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_USAGE = 2


class Stopped(FlockSightError):
    """The process was asked to stop (SIGTERM or Ctrl-C) while waiting or flying."""


class OneLineArgumentParser(argparse.ArgumentParser):
    """argparse that reports a bad argument in one line and exits with code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def vec3_arg(text: str) -> tuple[float, float, float]:
    """argparse type for 'x,y,z'."""
    try:
        parts = [float(p) for p in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected x,y,z in metres, got {text!r}") from None
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected three numbers x,y,z, got {text!r}")
    return parts[0], parts[1], parts[2]


def positive_float_arg(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not v > 0.0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return v


def speed_arg(text: str) -> float:
    """--speed: sim seconds per wall second, in (0, 100], or 'max' (0.0: as fast as the run goes)."""
    if text.strip().lower() == "max":
        return 0.0
    v = positive_float_arg(text)
    if v > 100.0:
        raise argparse.ArgumentTypeError(f"must be at most 100 or 'max', got {text}")
    return v


def speed_label(speed: float) -> str:
    """--speed as a user writes it: 'max' for 0 (no cap)."""
    return "max" if speed == 0.0 else f"{speed:g}"


class _SimTimeFilter(logging.Filter):
    def __init__(self, tag: str, clock_ref: ClockRef) -> None:
        super().__init__()
        self._tag = tag
        self._clock_ref = clock_ref

    def filter(self, record: logging.LogRecord) -> bool:
        clock = self._clock_ref.clock
        record.sim_t = f"{clock.now_s():8.2f}" if clock is not None else "     -  "
        record.tag = self._tag
        return True


Clock = SimClock | LockstepClock  # what every process reads sim time from (`now_s()`)


class ReadsSimTime(Protocol):
    def now_s(self) -> float: ...


class ClockRef:
    """The process's clock once known (logging reads it to stamp each line with sim time; the
    router's is the lockstep's master)."""

    clock: ReadsSimTime | None = None


CLOCK = ClockRef()


def setup_logging(level: str, tag: str) -> None:
    """Log to stderr, one line per record, stamped with sim time and the process's id."""
    numeric = getattr(logging, level.upper(), None)
    if not isinstance(numeric, int):
        raise ConfigError(f"--log-level: unknown level {level!r}")
    handler = logging.StreamHandler(sys.stderr)
    handler.addFilter(_SimTimeFilter(tag, CLOCK))
    handler.setFormatter(logging.Formatter("t=%(sim_t)s %(tag)s %(levelname)s %(name)s: %(message)s"))
    root = logging.getLogger()
    root.handlers[:] = [handler]
    root.setLevel(numeric)


def stop_on_signals() -> threading.Event:
    """An event set by SIGTERM or SIGINT, so loops end cleanly and `finally` blocks run."""
    stop = threading.Event()

    def _handler(signum: int, _frame) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, _handler)
    signal.signal(signal.SIGINT, _handler)
    return stop


def wait_for_clock(
    bus: Bus,
    stop: threading.Event,
    timeout_s: float = 600.0,
    while_waiting: Callable[[], None] | None = None,
    member: str | None = None,
) -> Clock:
    """The run's sim clock, from the ClockInfo announcements on the bus (the world's, in real
    time; the router's, under the lockstep).

    Under the lockstep a `member` joins as a participant and the call returns once the first tick
    is granted (the router grants it when the world joins, which the launcher starts once every
    agent is ready, so this can take a while); `while_waiting()` is called every 0.5 wall s until
    then. Without a `member` (a process that only stamps logs) the lockstep clock is not joined."""
    inbox = bus.subscribe(topics.CLOCK, capacity=4)
    deadline = time.monotonic() + timeout_s
    next_call = 0.0
    info = None
    try:
        while info is None and not stop.is_set() and time.monotonic() < deadline:
            for _key, info in inbox.drain():
                break
            if info is None:
                if while_waiting is not None and time.monotonic() >= next_call:
                    next_call = time.monotonic() + 0.5
                    while_waiting()
                time.sleep(0.02)
    finally:
        inbox.close()
    if stop.is_set():
        raise Stopped()
    if info is None:
        raise TimeoutError(f"no sim clock announced on {keys.clock(bus.ns)} within {timeout_s:.0f} s")
    if not info.lockstep:
        CLOCK.clock = SimClock(info.epoch_wall_s, info.speed)
        return CLOCK.clock
    if member is None:
        raise ConfigError("this process cannot run under the lockstep clock")
    clock = LockstepClock(bus, member, info.tick_s, info.speed)
    if not clock.wait_grant(stop, timeout_s=max(1.0, deadline - time.monotonic()), while_waiting=while_waiting):
        clock.close()
        if stop.is_set():
            raise Stopped()
        raise TimeoutError(f"no lockstep tick granted within {timeout_s:.0f} s")
    clock.take()
    CLOCK.clock = clock
    return clock


PROFILE_ENV = "FLOCKSIGHT_PROFILE"  # a folder: every process writes a cProfile of its main thread there


def run_main(body: Callable[[], int], tag: str) -> int:
    """Run an entry point's body, turning expected failures into one line and an exit code.
    With FLOCKSIGHT_PROFILE=DIR the body runs under cProfile (its main thread), written to
    DIR/<tag>-<pid>.prof on the way out (to see what bounds the lockstep's pace)."""
    log = logging.getLogger(tag)
    profile_dir = os.environ.get(PROFILE_ENV)
    if profile_dir:
        import cProfile

        profiler = cProfile.Profile()
        try:
            return _guarded(lambda: profiler.runcall(body), tag, log)
        finally:
            Path(profile_dir).mkdir(parents=True, exist_ok=True)
            profiler.dump_stats(str(Path(profile_dir) / f"{tag}-{os.getpid()}.prof"))
    return _guarded(body, tag, log)


def _guarded(body: Callable[[], int], tag: str, log: logging.Logger) -> int:
    try:
        return body()
    except ConfigError as exc:
        print(f"{tag}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except (KeyboardInterrupt, Stopped):
        return EXIT_OK
    except (ConnectionError, TimeoutError, FlockSightError) as exc:
        log.error("%s", exc)
        print(f"{tag}: error: {exc}", file=sys.stderr)
        return EXIT_FAILURE


RUN_ENV = "FLOCKSIGHT_RUN"  # every process of a run carries the run id in this environment variable


def mark_run(run: str) -> None:
    """Mark this process's future children as processes of `run`: they inherit the environment,
    so the photographer's planning child and multiprocessing's resource tracker, which carry no
    `--run` on their command lines, can still be found (and stopped) as part of the run."""
    os.environ[RUN_ENV] = run


def add_common_args(parser: argparse.ArgumentParser) -> None:
    """--run, --router, --log-level: every bus-attached process takes these."""
    parser.add_argument("--run", required=True, help="run namespace (keys live under flocksight/<run>/)")
    parser.add_argument("--router", default="tcp/127.0.0.1:7447", help="router endpoint, e.g. tcp/127.0.0.1:7447")
    parser.add_argument("--log-level", default="warning", help="debug, info, warning or error")


def write_json_atomic(path: Path, obj: object) -> None:
    """Write JSON so a reader never sees half a file (write a sibling, then rename over).

    Non-finite floats (an infinite separation with one drone) are written as null."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(_finite(obj), indent=1, default=_json_default), encoding="utf-8")
    os.replace(tmp, path)


def _finite(obj: object) -> object:
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def _json_default(obj: object) -> object:
    if hasattr(obj, "tolist"):
        return _finite(obj.tolist())
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
