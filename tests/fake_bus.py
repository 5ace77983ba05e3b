"""An in-memory stand-in for `protocol.bus.Bus`, for unit tests of a node's bus side without Zenoh.

Subscriptions match key expressions as Zenoh does (`zenoh.KeyExpr.includes`), typed ones decode
with the real codec (so a test's message is a valid one), and rejects go through the real
`Bus.note_reject` (same log line, same counter).
"""
from __future__ import annotations

import collections
from typing import Any

import zenoh

from protocol.bus import Bus
from protocol.codec import decode, encode
from protocol.errors import DecodeError
from protocol.keys import RunNamespace


class FakeInbox:
    def __init__(self, bus: "FakeBus", key_expr: str, expected: type | tuple[type, ...] | None) -> None:
        self.key_expr = key_expr
        self._bus = bus
        self._expected = expected
        self._waiting: list[tuple[str, Any]] = []

    def matches(self, key: str) -> bool:
        return zenoh.KeyExpr(self.key_expr).includes(zenoh.KeyExpr(key))

    def push(self, key: str, payload: bytes) -> None:
        if self._expected is None:
            self._waiting.append((key, payload))
            return
        try:
            self._waiting.append((key, decode(payload, self._expected)))
        except DecodeError as err:
            self._bus.note_reject(key, err)

    def drain(self, max_items: int = 10_000) -> list[tuple[str, Any]]:
        out, self._waiting = self._waiting[:max_items], self._waiting[max_items:]
        return out

    def close(self) -> None:
        pass


class FakeBus:
    """Records what is published; `deliver` hands a message to every matching subscription."""

    note_reject = Bus.note_reject  # the real one: counts in `rejected` and logs one line

    def __init__(self, run: str = "t0") -> None:
        self.ns = RunNamespace(run)
        self.rejected: collections.Counter[tuple[str, str]] = collections.Counter()
        self.published: list[tuple[str, Any]] = []  # (key, message or raw bytes), in order
        self.inboxes: list[FakeInbox] = []

    def subscribe(self, key_expr: str, expected: type | tuple[type, ...], capacity: int = 256) -> FakeInbox:
        inbox = FakeInbox(self, key_expr, expected)
        self.inboxes.append(inbox)
        return inbox

    def subscribe_raw(self, key_expr: str, capacity: int = 256) -> FakeInbox:
        inbox = FakeInbox(self, key_expr, None)
        self.inboxes.append(inbox)
        return inbox

    def publish(self, key: str, msg: Any) -> None:
        self.published.append((key, msg))

    def publish_raw(self, key: str, payload: bytes) -> None:
        self.published.append((key, payload))

    def deliver(self, key: str, msg: Any) -> int:
        """Send `msg` (a protocol message, or bytes as they are) to every matching subscription;
        returns how many matched, so a test can tell a key no one listens on from a rejection."""
        payload = msg if isinstance(msg, bytes) else encode(msg)
        matched = [inbox for inbox in self.inboxes if inbox.matches(key)]
        for inbox in matched:
            inbox.push(key, payload)
        return len(matched)

    def take(self) -> list[tuple[str, Any]]:
        """What was published since the last call."""
        out, self.published = self.published, []
        return out
