"""Store-and-forward for must-deliver messages: kept and re-sent until acknowledged.

Pure bookkeeping (no I/O, no clock): the owner puts a message of an ACKED topic
(`protocol/topics.py`), asks `due(now_s)` what to (re)send, sends it, and calls `ack(kind, ids)`
when an Ack arrives (its kind is the topic's name). Nothing leaves the outbox except by acknowledgement,
so a lost link or a dropped sample costs a retry, never a message.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from protocol.topics import Delivery, Topic


@dataclass
class _Entry:
    key: str
    msg: Any
    last_sent_s: float | None = None
    sends: int = 0


class Outbox:
    def __init__(self, resend_interval_s: float = 1.0) -> None:
        if not resend_interval_s > 0.0:
            raise ValueError("resend_interval_s must be > 0")
        self.resend_interval_s = resend_interval_s
        self._entries: dict[tuple[str, str], _Entry] = {}

    def put(self, topic: Topic, msg_id: str, key: str, msg: Any) -> None:
        """Queue `msg` of `topic` for `key`; an entry with the same (topic, id) is replaced (same
        content, newer). ValueError for a topic not delivered ACKED, or a message it does not carry."""
        if topic.delivery is not Delivery.ACKED:
            raise ValueError(f"topic {topic.name} is {topic.delivery.value}, not acked: nothing acknowledges it")
        topic.require(msg)
        self._entries[(topic.name, msg_id)] = _Entry(key, msg)

    def due(self, now_s: float) -> list[tuple[str, Any]]:
        """(key, msg) of every entry never sent or not sent for a resend interval; marks them sent."""
        out = []
        for entry in self._entries.values():
            if (
                entry.last_sent_s is None
                or now_s - entry.last_sent_s >= self.resend_interval_s
                or now_s < entry.last_sent_s
            ):
                entry.last_sent_s = now_s
                entry.sends += 1
                out.append((entry.key, entry.msg))
        return out

    def ack(self, kind: str, ids: Iterable[str]) -> int:
        """Drop acknowledged entries; returns how many were still pending."""
        n = 0
        for msg_id in ids:
            if self._entries.pop((kind, msg_id), None) is not None:
                n += 1
        return n

    def pending(self, kind: str | None = None) -> int:
        return sum(1 for k in self._entries if kind is None or k[0] == kind)

    def pending_ids(self, kind: str) -> list[str]:
        return [k[1] for k in self._entries if k[0] == kind]
