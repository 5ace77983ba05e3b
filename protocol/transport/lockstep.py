"""The lockstep clock: sim time advances in ticks, each granted only once every participant is done.

    clock = LockstepClock(bus, "gcs", tick_s)        # a participant (joins by a liveliness token)
    t = clock.advance(stop)                           # done with this tick; block until the next
    with clock.passive(on_tick=link.step): ...        # blocking calls (MAVSDK take-off): a thread
                                                      # answers the ticks meanwhile

    master = TickMaster(bus, tick_s, speed, at_tick_end=relay.step)   # in the router
    master.run(stop)

Ordering (docs/design.md, "The clock"): every message a participant publishes carries the tick it
was sent in (a Zenoh attachment). A receiver's inboxes hand over only messages of earlier ticks, so
a message sent in tick k is seen at the start of tick k + 1 by every receiver, whatever the
scheduling. That it has arrived by then rests on one path: the sender publishes it before its
`done(k)`, both over its one session to the router, which hands a link's messages on in order; the
router's master grants k + 1 only after every `done(k)`, and the grant goes to each receiver behind
what was routed to it before. The relay, in the router, forwards a tick's radio traffic at the end
of the tick, before the grant. A message that still arrives after its receiver has started the
next tick is counted (`late`) and reported: the guarantee is checked on every message.
"""

from __future__ import annotations

import collections
import contextlib
import logging
import math
import os
import struct
import threading
import time
from collections.abc import Callable, Iterator

import zenoh

from protocol import keys, topics
from protocol.codec import decode
from protocol.errors import DecodeError
from protocol.messages import Tick, TickDone

log = logging.getLogger(__name__)

# [s] sim time of one tick: the agents' control period (setpoints, telemetry, core) is 25 Hz; the
# autopilots integrate 8 physics steps of 5 ms per tick. Every tick wakes every process of the run,
# so its size sets the pace: measured on MBS-10 SCP, 2 cores, 1.3-1.9 sim s per wall s at 20 ms,
# 1.9-3.2 at 40 ms (docs/results.md).
TICK_S = 0.04
KEEPALIVE_S = 1.0  # [wall s] how often a participant busy inside one tick says it is alive
DROP_AFTER_S = 15.0  # [wall s] a participant silent this long inside one tick is dropped

_TAG = struct.Struct("<i")


def direct_callback(fn):
    """A subscriber callback run on the thread that received the sample (Zenoh's own), not on a
    Python thread of its own per subscriber (zenoh-python's default): so the samples of one link
    reach every subscriber in the order they came, across keys, which the ordering above rests
    on. It must only store and return."""
    return zenoh.handlers.Callback(fn, indirect=False)


def tag_bytes(k: int) -> bytes:
    return _TAG.pack(k)


def tag_of(attachment) -> int | None:
    """The tick a message was sent in, from its attachment (None: sent outside the lockstep)."""
    if attachment is None:
        return None
    raw = attachment.to_bytes()
    return _TAG.unpack(raw)[0] if len(raw) == _TAG.size else None


def _decoded(bus, sample, cls):
    """The clock message in a sample, or None (rejected and counted, as any inbox would)."""
    try:
        return decode(sample.payload.to_bytes(), cls)
    except DecodeError as err:
        bus.note_reject(str(sample.key_expr), err)
        return None


class TickGate:
    """What a bus needs of the lockstep: the tag for what it sends, the bound for what it hands
    over (messages sent before tick `accept_below`), and the count of messages that came late."""

    def __init__(self) -> None:
        self.tag = -1
        self.accept_below = 0
        self.late = 0
        self.late_keys: dict[str, int] = {}

    def note_arrival(self, key: str, tag: int | None) -> None:
        if tag is not None and tag < self.accept_below:
            # the receiver has already started the tick it was due in
            self.late += 1
            self.late_keys[key] = self.late_keys.get(key, 0) + 1
            if self.late <= 5:
                log.warning("lockstep: message on %s sent in tick %d arrived in tick %d", key, tag, self.accept_below)


class LockstepClock:
    """One participant's clock: `now_s()` is the granted tick's sim time; nothing moves it but the
    router's grants. The same reading interface as protocol.clock.SimClock."""

    def __init__(self, bus, name: str, tick_s: float, speed: float = 0.0) -> None:
        self.bus, self.name, self.tick_s = bus, name, tick_s
        self.speed = speed if speed > 0.0 else math.inf  # [-] the cap (inf: as fast as the processes go)
        self.k = -1  # the tick this participant works on (-1: none granted yet)
        self._granted = -1
        self._cond = threading.Condition()
        self._wake_r, self._wake_w = os.pipe()  # readable when a grant came (select on it with a socket)
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)
        self._done_key = keys.lockstep_done(bus.ns, name)
        self._passive: threading.Thread | None = None
        self._passive_stop = threading.Event()
        self.gate = TickGate()
        bus.gate = self.gate
        self._sub = bus.session.declare_subscriber(keys.lockstep_tick(bus.ns), direct_callback(self._on_tick))
        self._token = bus.session.liveliness().declare_token(keys.lockstep_member(bus.ns, name))

    # ---- reading -------------------------------------------------------------------------
    def now_s(self) -> float:
        return max(self.k, 0) * self.tick_s

    @property
    def wake_fd(self) -> int:
        return self._wake_r

    def granted(self) -> bool:
        """A tick after the current one has been granted."""
        return self._granted > self.k

    # ---- grants --------------------------------------------------------------------------
    def _on_tick(self, sample) -> None:
        tick = _decoded(self.bus, sample, Tick)
        if tick is None:
            return
        with self._cond:
            if tick.k > self._granted:
                self._granted = tick.k
                self._cond.notify_all()
        with contextlib.suppress(BlockingIOError):
            os.write(self._wake_w, b"t")

    def take(self) -> float:
        """Move to the newest granted tick; its sim time."""
        with contextlib.suppress(BlockingIOError):
            while os.read(self._wake_r, 64):
                pass
        with self._cond:
            self.k = self._granted
        self.gate.tag = self.k
        self.gate.accept_below = self.k
        return self.now_s()

    def wait_grant(self, stop: threading.Event, timeout_s: float | None = None, while_waiting=None) -> bool:
        """Block until a tick after the current one is granted (True), `stop` is set or the
        timeout passes (False). `while_waiting()` is called every 0.5 wall s meanwhile."""
        deadline = math.inf if timeout_s is None else time.monotonic() + timeout_s
        next_call = time.monotonic()
        with self._cond:
            while self._granted <= self.k:
                if stop.is_set() or time.monotonic() >= deadline:
                    return False
                if while_waiting is not None and time.monotonic() >= next_call:
                    next_call = time.monotonic() + 0.5
                    self._cond.release()
                    try:
                        while_waiting()
                    finally:
                        self._cond.acquire()
                self._cond.wait(0.05)
        return True

    def done(self) -> None:
        """Done with the current tick: everything it sent has been published."""
        if self.k >= 0:
            self.bus.publish(self._done_key, TickDone(t_s=self.now_s(), name=self.name, k=self.k, late=self.gate.late))

    def keep_alive(self) -> None:
        """Still working inside the current tick (a long computation the sim waits for)."""
        self.bus.publish(self._done_key, TickDone(t_s=self.now_s(), name=self.name, k=-1))

    def advance(self, stop: threading.Event) -> float:
        """Done with this tick; block until the next is granted; its sim time. Raises Stopped."""
        from protocol.transport.runtime import Stopped

        self.done()
        if not self.wait_grant(stop):
            raise Stopped()
        return self.take()

    # ---- blocking calls ------------------------------------------------------------------
    @contextlib.contextmanager
    def passive(self, stop: threading.Event, on_tick: Callable[[float], None] | None = None) -> Iterator[None]:
        """While the caller blocks (a MAVSDK command that waits for the vehicle), a thread answers
        every tick: `on_tick(t)` and done. On leaving, the caller owns the next granted tick (not
        yet done), as after `advance`."""
        self._passive_stop.clear()
        thread = threading.Thread(target=self._answer_ticks, args=(stop, on_tick), name="lockstep-passive", daemon=True)
        self._passive = thread
        if self.k >= 0:
            self.done()  # the caller's current tick: nothing more comes from it
        thread.start()
        try:
            yield
        finally:
            self._passive_stop.set()
            thread.join()
            self._passive = None

    def _answer_ticks(self, stop: threading.Event, on_tick) -> None:
        while not stop.is_set():
            if not self.wait_grant(stop, timeout_s=0.1):
                if self._passive_stop.is_set():
                    return
                continue
            if self._passive_stop.is_set():
                self.take()  # the caller's, from here on
                return
            t = self.take()
            if on_tick is not None:
                try:
                    on_tick(t)
                except Exception:  # a failed step must not freeze the run
                    log.exception("passive tick step failed")
            self.done()

    def close(self) -> None:
        for thing in (self._sub, self._token):
            with contextlib.suppress(zenoh.ZError):
                thing.undeclare()
        for fd in (self._wake_r, self._wake_w):
            with contextlib.suppress(OSError):
                os.close(fd)


class TickMaster:
    """Grants ticks: k + 1 once every participant known at grant k has said done(k) (or left, or
    stayed silent `drop_after_s` wall seconds: named and dropped), `at_tick_end(k)` has run, and
    the speed cap allows. Runs in the router, on the caller's thread."""

    def __init__(
        self,
        bus,
        tick_s: float,
        speed: float,
        start_when: str,
        at_tick_end: Callable[[int], None] | None = None,
        drop_after_s: float = DROP_AFTER_S,
    ) -> None:
        self.bus, self.tick_s = bus, tick_s
        self.speed = speed if speed > 0.0 else math.inf  # [-] sim s per wall s at most
        self.start_when = start_when
        self.at_tick_end = at_tick_end
        self.drop_after_s = drop_after_s
        self.k = -1
        self.members: set[str] = set()
        self.dropped: list[str] = []
        self.late: dict[str, int] = {}  # participant -> messages that reached it after their tick
        self.last_done: collections.Counter[str] = collections.Counter()  # who the ticks waited for, last
        self._last_done = ""
        self.gate = TickGate()
        bus.gate = self.gate
        self._cond = threading.Condition()
        self._done: dict[str, int] = {}
        self._heard: dict[str, float] = {}
        prefix = keys.lockstep_member(bus.ns, "")
        self._prefix_len = len(prefix)
        self._members_sub = bus.session.liveliness().declare_subscriber(
            prefix + "*", direct_callback(self._on_member), history=True
        )
        self._done_sub = bus.session.declare_subscriber(
            topics.LOCKSTEP_DONE.sub_key(bus.ns), direct_callback(self._on_done)
        )
        self.wall_s = 0.0  # [wall s] from the first grant to the last

    def now_s(self) -> float:
        """Sim time of the tick granted last (the router's logs and stats read it)."""
        return max(self.k, 0) * self.tick_s

    def _on_member(self, sample) -> None:
        name = str(sample.key_expr)[self._prefix_len :]
        with self._cond:
            if sample.kind == zenoh.SampleKind.PUT:
                self.members.add(name)
            else:
                self.members.discard(name)
                log.warning("lockstep: %s left the run at tick %d", name, self.k)
            self._cond.notify_all()

    def _on_done(self, sample) -> None:
        msg = _decoded(self.bus, sample, TickDone)
        if msg is None:
            return
        with self._cond:
            self._heard[msg.name] = time.monotonic()
            self.late[msg.name] = msg.late
            if msg.k >= 0:
                self._done[msg.name] = max(msg.k, self._done.get(msg.name, -1))
                if msg.k == self.k:
                    self._last_done = msg.name
            self._cond.notify_all()

    def run(self, stop: threading.Event) -> None:
        if not self._wait_start(stop):
            return
        wall0 = time.monotonic()
        waiting = self._grant(0)
        while not stop.is_set():
            if not self._wait_done(waiting, stop):
                return
            self.gate.accept_below = self.k + 1  # the tick's messages are in: the relay forwards them
            if self.at_tick_end is not None:
                self.at_tick_end(self.k)
            if math.isfinite(self.speed):
                lag = wall0 + (self.k + 1) * self.tick_s / self.speed - time.monotonic()
                if lag > 0.0:
                    time.sleep(lag)
            self.wall_s = time.monotonic() - wall0
            waiting = self._grant(self.k + 1)

    def _wait_start(self, stop: threading.Event) -> bool:
        with self._cond:
            while self.start_when not in self.members:
                if stop.is_set():
                    return False
                self._cond.wait(0.1)
        return True

    def _grant(self, k: int) -> set[str]:
        with self._cond:
            self.k = k
            self.gate.tag = k
            waiting = set(self.members)
            now = time.monotonic()
            for name in waiting:
                self._heard[name] = now
        self.bus.publish(topics.LOCKSTEP_TICK, Tick(t_s=k * self.tick_s, k=k))
        return waiting

    def _wait_done(self, waiting: set[str], stop: threading.Event) -> bool:
        with self._cond:
            while True:
                waiting &= self.members  # one that left is not waited for
                pending = [n for n in waiting if self._done.get(n, -1) < self.k]
                if not pending:
                    self.last_done[self._last_done] += 1
                    return True
                if stop.is_set():
                    return False
                now = time.monotonic()
                for name in pending:
                    if now - self._heard.get(name, now) > self.drop_after_s:
                        log.error(
                            "lockstep: %s did not finish tick %d (t=%.2f s) within %.0f s of wall time; "
                            "dropped: the run goes on without waiting for it",
                            name,
                            self.k,
                            self.k * self.tick_s,
                            self.drop_after_s,
                        )
                        self.members.discard(name)
                        self.dropped.append(name)
                self._cond.wait(0.05)

    def report(self) -> dict:
        """What the run's clock did: lockstep.json."""
        sim_s = self.now_s()
        return {
            "tick_s": self.tick_s,
            "speed_cap": self.speed if math.isfinite(self.speed) and self.speed > 0 else "max",
            "ticks": self.k + 1,
            "sim_s": sim_s,
            "wall_s": round(self.wall_s, 3),
            "sim_s_per_wall_s": round(sim_s / self.wall_s, 3) if self.wall_s > 0 else None,
            "dropped": list(self.dropped),
            # what bounds the pace: how often each participant was the last one a tick waited for
            "last_done_share": {n: round(c / max(1, self.k + 1), 3) for n, c in self.last_done.most_common()},
            "late_messages": dict(self.late, router=self.gate.late),
        }

    def close(self) -> None:
        for sub in (self._members_sub, self._done_sub):
            with contextlib.suppress(zenoh.ZError):
                sub.undeclare()
