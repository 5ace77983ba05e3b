"""An in-memory stand-in for `protocol.transport.bus.Bus`, for unit tests of a node's bus side without Zenoh.

Every message is encoded on the way in and decoded by each subscription whose key expression
matches, as over Zenoh, so a test's message must be a valid one, on a key of a topic that carries
it (`protocol/topics.py`, checked as the real bus does); rejects go through the real
`Bus.note_reject` (same log line, same counter in `rejected`). Subscriptions never drop (the
`capacity` of a real ring is not modelled).

- `publish` / `publish_raw`: what the code under test sends; recorded in `published` and handed
  to matching subscriptions. With `uplink_open` False, what a drone sends on its `up/` keys is
  lost instead (as the relay drops it out of comm) and recorded in `lost`.
- `deliver(key, msg)`: a message from outside (another process) to the matching subscriptions.
- `at(t_s, key, msg)`: publish once the clock reaches t_s; `answer(key_expr, fn)`: publish
  fn(key, msg)'s messages in reply to each message sent on matching keys.
- `take()` / `sent(key)`: what was published.
"""

from __future__ import annotations

import collections
import threading
from collections.abc import Callable
from typing import Any

import zenoh

from protocol import topics
from protocol.codec import decode, encode
from protocol.errors import DecodeError
from protocol.keys import RunNamespace
from protocol.topics import Topic
from protocol.transport.bus import Bus


class FakeInbox:
    def __init__(
        self, bus: FakeBus, key_expr: str, expected: type | tuple[type, ...] | None, raw: bool = False
    ) -> None:
        self.key_expr = zenoh.KeyExpr(key_expr)
        self._bus = bus
        self._expected = expected  # None: whatever the key's topic carries
        self._raw = raw  # bytes as they are, as subscribe_raw
        self._queue: collections.deque[tuple[str, bytes]] = collections.deque()

    def matches(self, key: str) -> bool:
        return self.key_expr.intersects(zenoh.KeyExpr(key))

    def drain(self, max_items: int = 10_000) -> list[tuple[str, Any]]:
        self._bus.deliver_due()
        out: list[tuple[str, Any]] = []
        with self._bus.lock:
            while self._queue and len(out) < max_items:
                key, payload = self._queue.popleft()
                if self._raw:
                    out.append((key, payload))
                    continue
                try:
                    msg = decode(payload, self._expected)
                    topics.check_arrival(self._bus.ns, key, msg)
                    out.append((key, msg))
                except DecodeError as err:
                    self._bus.note_reject(key, err)
        return out

    def close(self) -> None:
        pass


class FakeBus:
    note_reject = Bus.note_reject  # the real one: counts in `rejected` and logs one line

    def __init__(self, clock: Any = None, run: str = "t0") -> None:
        self.ns = RunNamespace(run)
        self.clock = clock  # anything with now_s(); needed only by `at`
        self.lock = threading.RLock()
        self.published: list[tuple[str, Any]] = []  # (key, message or raw bytes), in order
        self.lost: list[tuple[str, Any]] = []
        self.rejected: collections.Counter[tuple[str, str]] = collections.Counter()
        self.uplink_open = True
        self.inboxes: list[FakeInbox] = []
        self._scheduled: list[tuple[float, str, Any]] = []
        self._answers: list[tuple[zenoh.KeyExpr, Callable[[str, Any], list[tuple[str, Any]]]]] = []

    def subscribe(
        self,
        where: str | Topic,
        expected: type | tuple[type, ...] | None = None,
        capacity: int = 256,
        drone_id: str = "*",
    ) -> FakeInbox:
        inbox = FakeInbox(self, topics.receive_key(self.ns, where, drone_id), expected)
        self.inboxes.append(inbox)
        return inbox

    def subscribe_raw(self, key_expr: str, capacity: int = 256) -> FakeInbox:
        inbox = FakeInbox(self, key_expr, None, raw=True)
        self.inboxes.append(inbox)
        return inbox

    def publish(self, where: str | Topic, msg: Any, drone_id: str = "") -> None:
        self._send(topics.send_key(self.ns, where, msg, drone_id), msg, encode(msg))

    def publish_raw(self, key: str, payload: bytes) -> None:
        self._send(key, payload, payload)

    def _send(self, key: str, msg: Any, payload: bytes) -> None:
        with self.lock:
            if not self.uplink_open and "/up/" in key:
                self.lost.append((key, msg))
                return
            self.published.append((key, msg))
            self._push(key, payload)
            ke = zenoh.KeyExpr(key)
            replies = [r for expr, fn in self._answers if expr.intersects(ke) for r in fn(key, msg)]
        for k, m in replies:
            self.publish(k, m)

    def _push(self, key: str, payload: bytes) -> int:
        matched = [inbox for inbox in self.inboxes if inbox.matches(key)]
        for inbox in matched:
            inbox._queue.append((key, payload))
        return len(matched)

    def deliver(self, key: str, msg: Any) -> int:
        """Hand `msg` (a protocol message, or bytes as they are) from outside to every matching
        subscription; returns how many matched, so a test can tell a key no one listens on from a
        rejection."""
        with self.lock:
            return self._push(key, msg if isinstance(msg, bytes) else encode(msg))

    def at(self, t_s: float, key: str, msg: Any) -> None:
        with self.lock:
            self._scheduled.append((t_s, key, msg))

    def answer(self, key_expr: str, fn: Callable[[str, Any], list[tuple[str, Any]]]) -> None:
        with self.lock:
            self._answers.append((zenoh.KeyExpr(key_expr), fn))

    def deliver_due(self) -> None:
        if self.clock is None:
            return
        with self.lock:
            now_s = self.clock.now_s()
            due = [s for s in self._scheduled if s[0] <= now_s]
            self._scheduled = [s for s in self._scheduled if s[0] > now_s]
        for _t, key, msg in sorted(due, key=lambda s: s[0]):
            self.publish(key, msg)

    def take(self) -> list[tuple[str, Any]]:
        """What was published since the last call."""
        with self.lock:
            out, self.published = self.published, []
        return out

    def sent(self, key: str) -> list[Any]:
        """The messages published on exactly this key, in order."""
        with self.lock:
            return [m for k, m in self.published if k == key]
