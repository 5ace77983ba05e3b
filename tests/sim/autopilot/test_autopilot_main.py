"""sim.autopilot.run hosted in-process, as the world process will host it.

The autopilot listens on a port it binds itself (`mavlink_listen_port=0`): nothing to choose, and
nothing sent anywhere until a client talks to it.
"""

import logging
import threading
import time

import numpy as np
import pytest

from protocol.clock import SimClock
from sim.autopilot.config import AutopilotConfig
from sim.autopilot.core import AutopilotState
from sim.autopilot.main import open_link, run
from sim.autopilot.modes import NavMode

from autopilot_rawlink import RawLink

pytestmark = pytest.mark.timeout(30)


class ManualClock:
    """A sim clock the test sets by hand: the autopilot may follow it, never run ahead of it."""

    speed = 1.0

    def __init__(self, t_s: float = 0.0) -> None:
        self.t_s = t_s

    def now_s(self) -> float:
        return self.t_s


def wait_until(pred, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not pred():
        assert time.monotonic() < deadline, f"not within {timeout_s} s: {what}"
        time.sleep(0.01)


class Hosted:
    """`run` in a thread, with its on_state calls recorded as (t_s, state, clock then, wall then)."""

    def __init__(self, cfg: AutopilotConfig, clock, on_state=None) -> None:
        self.clock = clock
        self.states: list = []
        self.result: list[int] = []
        self.stop = threading.Event()
        self.link = open_link(cfg)

        def record(t, s):
            self.states.append((t, s, clock.now_s(), time.monotonic()))

        self.thread = threading.Thread(
            target=lambda: self.result.append(run(cfg, clock, on_state or record, self.stop, link=self.link))
        )

    def __enter__(self) -> "Hosted":
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop.set()
        self.thread.join(5.0)
        assert not self.thread.is_alive()


def test_the_physics_follow_the_clock_and_never_run_ahead_of_it():
    clock = ManualClock(0.0)
    cfg = AutopilotConfig(mavlink_listen_port=0, start_W=(1.0, 2.0, 0.0), state_rate_hz=40.0)
    with Hosted(cfg, clock) as ap:
        link = RawLink.to(ap.link.local_port)
        try:
            assert link.heartbeat(5.0) is not None  # it serves MAVLink on the port it reported
        finally:
            link.close()
        for target in (3.0, 7.5, 20.0):  # jumps far beyond one iteration's catch-up (0.25 s)
            clock.t_s = target
            wait_until(
                lambda: ap.states and ap.states[-1][0] >= target - 0.005, 10.0, f"a state at the clock's {target} s"
            )
    assert ap.result == [0]
    times = [t for t, *_ in ap.states]
    assert all(b >= a for a, b in zip(times, times[1:]))  # fixed steps forward only
    assert all(t <= clock_then + 1e-9 for t, _s, clock_then, _w in ap.states)  # never ahead of the clock
    t, s, _c, _w = ap.states[-1]
    assert isinstance(s, AutopilotState) and s.t_s == t
    assert s.p_W == pytest.approx((1.0, 2.0, 0.0)) and s.mode is NavMode.AUTO_LOITER
    assert s.armed is False and s.landed is True


@pytest.mark.parametrize("speed", [1.0, 5.0])
def test_on_state_is_called_at_its_wall_rate_never_faster(speed):
    cfg = AutopilotConfig(mavlink_listen_port=0, state_rate_hz=40.0)
    with Hosted(cfg, SimClock.starting_now(speed=speed)) as ap:
        wait_until(lambda: len(ap.states) >= 41, 10.0, "41 on_state calls")
    walls = np.array([w for *_, w in ap.states])
    gaps = np.diff(walls)
    # Never faster: the schedule only moves forward by whole periods, so n calls span at least
    # n - 1 periods whatever the host does (up to the jitter between the schedule's own time stamp
    # and this callback's, a preemption between the two on a loaded host: 2 ms allowed).
    assert (len(walls) - 1) / 40.0 <= walls[-1] - walls[0] + 0.002, (len(walls), walls[-1] - walls[0])
    # About the rate, not much slower: a stall delays a few calls, not the median spacing.
    assert float(np.median(gaps)) <= 2.0 / 40.0, gaps
    # Each state carries the time it was taken at, on the clock it was given (never ahead).
    assert all(t <= clock_then + 1e-9 for t, _s, clock_then, _w in ap.states)


def test_on_state_exceptions_do_not_stop_the_vehicle(caplog):
    calls = []

    def bad(t, s):
        calls.append(t)
        raise RuntimeError("integration bug")

    cfg = AutopilotConfig(mavlink_listen_port=0)
    with caplog.at_level(logging.ERROR, logger="sim.autopilot.main"):
        with Hosted(cfg, SimClock.starting_now(), on_state=bad) as ap:
            wait_until(lambda: len(calls) > 10, 10.0, "on_state called again after raising")
            assert ap.thread.is_alive()
    assert ap.result == [0]
    raised = [r for r in caplog.records if "on_state raised" in r.getMessage()]
    assert len(raised) == 1  # logged once, however often it raised


def test_a_fixed_listen_port_that_is_taken_fails_loudly():
    holder = open_link(AutopilotConfig(mavlink_listen_port=0))
    try:
        port = holder.local_port
        result = run(AutopilotConfig(mavlink_listen_port=port), SimClock.starting_now(), stop=threading.Event())
        assert result == 1  # not a silent second socket on the same port
    finally:
        holder.close()
