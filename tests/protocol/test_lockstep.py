"""The lockstep clock over a real Zenoh router (in this process): ticks wait for every participant,
a message sent in tick k is handed over in tick k + 1 exactly, leavers and silent members do not
freeze the run."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import pytest

from protocol import topics
from protocol.keys import RunNamespace
from protocol.messages import Traffic
from protocol.transport.bus import Bus, BusConfig, open_bus, open_router_bus, router_locators
from protocol.transport.lockstep import TickMaster
from protocol.transport.runtime import wait_for_clock

NS = RunNamespace("lockstep")
TICK = 0.02


class Router:
    """The router's bus and a master on a thread, granting from when `start_when` joins."""

    def __init__(self, bus: Bus, drop_after_s: float = 15.0, at_tick_end=None) -> None:
        self.bus = bus
        self.stop = threading.Event()
        self.master = TickMaster(bus, TICK, 0.0, start_when="world", at_tick_end=at_tick_end, drop_after_s=drop_after_s)
        self.endpoint = router_locators(bus.session)[0]
        self._announcer = threading.Thread(target=self._announce, daemon=True)
        self._thread = threading.Thread(target=self.master.run, args=(self.stop,), daemon=True)

    def _announce(self) -> None:
        from protocol.messages import ClockInfo

        while not self.stop.is_set():
            info = ClockInfo(t_s=0.0, run=NS.run, epoch_wall_s=time.time(), speed=0.0, lockstep=True, tick_s=TICK)
            self.bus.publish(topics.CLOCK, info)
            self.stop.wait(0.1)

    def start(self) -> Router:
        self._announcer.start()
        self._thread.start()
        return self

    def close(self) -> None:
        self.stop.set()
        self._thread.join(timeout=5.0)
        self._announcer.join(timeout=5.0)
        self.master.close()


@pytest.fixture
def router() -> Iterator[Router]:
    with open_router_bus("tcp/127.0.0.1:0", NS) as bus:
        r = Router(bus).start()
        try:
            yield r
        finally:
            r.close()


def _member(endpoint: str, name: str, stop: threading.Event, body, before_join=None) -> threading.Thread:
    """A participant on a thread of its own: `before_join(bus)` (e.g. its subscriptions: one
    declared during a tick hears what is sent from the next tick on), joins, then
    `body(bus, clock, *what before_join returned)` until it returns."""

    def run() -> None:
        with open_bus(BusConfig(router_endpoint=endpoint), NS) as bus:
            ready = () if before_join is None else (before_join(bus),)
            clock = wait_for_clock(bus, stop, timeout_s=20.0, member=name)
            try:
                body(bus, clock, *ready)
            finally:
                clock.close()

    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t


def _traffic(drone: str, k: int) -> Traffic:
    return Traffic(t_s=k * TICK, drone_id=drone, others=())


@pytest.mark.timeout(60)
def test_a_message_sent_in_tick_k_is_handed_over_in_tick_k_plus_1_on_every_tick(router):
    """The world sends a message every tick; the GCS, slowed on odd ticks, drains it every tick:
    each drain holds exactly the message of the tick before, and nothing arrives late."""
    stop = threading.Event()
    seen: dict[int, list[int]] = {}
    n_ticks = 200

    def sender(bus, clock):
        while clock.k < n_ticks and not stop.is_set():
            bus.publish(topics.TRAFFIC.sub_key(NS, "explorer-1"), _traffic("explorer-1", clock.k))
            clock.advance(stop)

    def receiver(bus, clock, inbox):
        while clock.k < n_ticks and not stop.is_set():
            seen[clock.k] = [round(msg.t_s / TICK) for _key, msg in inbox.drain()]
            if clock.k % 2:
                time.sleep(0.003)  # a slow tick: the sender is long done with the next one's message
            clock.advance(stop)
        seen[-1] = [clock.gate.late]

    threads = [_member(router.endpoint, "gcs", stop, receiver, lambda bus: bus.subscribe(topics.TRAFFIC, capacity=64))]
    time.sleep(0.5)  # the GCS is a member before the world starts the ticks
    threads.append(_member(router.endpoint, "world", stop, sender))
    for t in threads:
        t.join(timeout=50.0)
    stop.set()
    assert seen[-1] == [0], "messages arrived after their receiver had started the next tick"
    for k in range(1, n_ticks):
        assert seen[k] == [k - 1], f"tick {k}: handed over {seen[k]}"
    assert router.master.late.get("gcs") == 0 and router.master.gate.late == 0


@pytest.mark.timeout(60)
def test_ticks_wait_for_the_slowest_participant(router):
    stop = threading.Event()
    marks: list[tuple[int, float]] = []

    def slow(bus, clock):
        while clock.k < 10 and not stop.is_set():
            time.sleep(0.2)  # 0.2 wall s per tick of 0.02 sim s
            clock.advance(stop)

    def fast(bus, clock):
        while clock.k < 10 and not stop.is_set():
            marks.append((clock.k, time.monotonic()))
            clock.advance(stop)

    threads = [_member(router.endpoint, "gcs", stop, slow)]
    time.sleep(0.5)
    threads.append(_member(router.endpoint, "world", stop, fast))
    for t in threads:
        t.join(timeout=30.0)
    stop.set()
    assert [k for k, _ in marks] == list(range(10)), "no tick skipped or repeated"
    gaps = [b - a for (_, a), (_, b) in zip(marks, marks[1:])]
    assert min(gaps) > 0.15, f"a tick came before the slow participant was done: {gaps}"


@pytest.mark.timeout(60)
def test_a_participant_that_leaves_or_goes_silent_does_not_freeze_the_run():
    with open_router_bus("tcp/127.0.0.1:0", NS) as bus:
        router = Router(bus, drop_after_s=1.0).start()
        try:
            stop = threading.Event()
            reached: list[int] = []

            def silent(bus, clock):
                stop.wait(30.0)  # joined, never done with a tick

            def leaver(bus, clock):
                for _ in range(5):
                    clock.advance(stop)  # then returns: its token goes

            def world(bus, clock):
                while clock.k < 150 and not stop.is_set():
                    clock.advance(stop)
                reached.append(clock.k)

            threads = [
                _member(router.endpoint, "gcs", stop, silent),
                _member(router.endpoint, "photographer-1", stop, leaver),
            ]
            time.sleep(0.5)
            threads.append(_member(router.endpoint, "world", stop, world))
            threads[-1].join(timeout=30.0)
            stop.set()
            assert reached == [150], "the run froze"
            assert router.master.dropped == ["gcs"], "the silent member is named and dropped"
        finally:
            router.close()
