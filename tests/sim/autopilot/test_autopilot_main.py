"""sim.autopilot.run hosted in-process, as the world process will host it."""
import threading
import time

import pytest

from protocol.clock import SimClock
from autopilot_rawlink import RawLink
from sim.autopilot.config import AutopilotConfig
from sim.autopilot.core import AutopilotState
from sim.autopilot.launch import free_udp_port
from sim.autopilot.main import run
from sim.autopilot.modes import NavMode

pytestmark = pytest.mark.timeout(30)


@pytest.mark.parametrize("speed", [1.0, 5.0])
def test_run_calls_on_state_at_its_rate_and_follows_the_clock(speed):
    port = free_udp_port()
    cfg = AutopilotConfig(mavlink_port=port, start_W=(1.0, 2.0, 0.0), state_rate_hz=40.0)
    clock = SimClock.starting_now(speed=speed)
    states = []
    stop = threading.Event()
    result = []
    def on_state(t, s):
        states.append((t, s, time.monotonic()))

    th = threading.Thread(target=lambda: result.append(run(cfg, clock, on_state, stop)))
    th.start()
    try:
        link = RawLink(port)
        assert link.heartbeat(5.0) is not None
        link.close()
        time.sleep(2.0)
    finally:
        stop.set()
        th.join(5.0)
    assert result == [0]
    assert not th.is_alive()
    n = len(states)
    wall = states[-1][2] - states[0][2]
    # ~40 Hz wall: never faster, and not much slower even on a loaded 2-core machine.
    assert 0.6 * 40.0 * wall <= n <= 1.1 * 40.0 * wall + 1
    sim = states[-1][0] - states[0][0]
    assert sim == pytest.approx(speed * wall, abs=0.3 * speed)  # sim time runs at the speed factor
    t, s, _ = states[-1]
    assert isinstance(s, AutopilotState) and s.t_s == t
    assert s.p_W == pytest.approx((1.0, 2.0, 0.0)) and s.mode is NavMode.AUTO_LOITER
    assert s.armed is False and s.landed is True
    assert abs(t - clock.now_s()) < 0.5 * speed  # close to the clock


def test_on_state_exceptions_do_not_stop_the_vehicle():
    port = free_udp_port()
    cfg = AutopilotConfig(mavlink_port=port)
    calls = []
    stop = threading.Event()

    def bad(t, s):
        calls.append(t)
        raise RuntimeError("integration bug")

    th = threading.Thread(target=run, args=(cfg, SimClock.starting_now(), bad, stop))
    th.start()
    time.sleep(0.5)
    stop.set()
    th.join(5.0)
    assert not th.is_alive() and len(calls) > 10
