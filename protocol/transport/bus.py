"""The message bus: the only code that builds a zenoh.Config, and typed publish/subscribe over it.

Every process opens the bus with `with open_bus(cfg, ns) as bus:` (sessions are closed on every
path; an unclosed session can hang interpreter exit). Agents, the GCS and the sim processes are
clients of one router; multicast scouting and gossip are off so parallel runs never find each
other. Subscriptions keep the newest samples in a bounded ring, filled on Zenoh's receiving thread
(a full FIFO would block the session's other subscribers; a Python thread per subscriber, the
binding's default, would lose the order across keys that the lockstep needs): latest-value keys
need only the newest sample, must-deliver keys are re-sent by the sender's outbox until
acknowledged, so a ring drop costs a retry, never a loss.

Every key is a topic's (`protocol/topics.py`): publishing on a key of no topic, or a message its
topic does not carry, is a ValueError; a received message off its topic is rejected and counted.
"""

from __future__ import annotations

import collections
import contextlib
import json
import logging
import re
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import zenoh

from protocol import topics
from protocol.codec import decode, encode
from protocol.errors import ConfigError, DecodeError
from protocol.keys import RunNamespace
from protocol.topics import Topic
from protocol.transport.lockstep import TickGate, direct_callback, tag_bytes, tag_of

log = logging.getLogger(__name__)

_ENDPOINT_PATTERN = r"^(tcp|tls|udp|quic)/[^\s/]+:[0-9]{1,5}$"
_LOG_FIRST_REJECTS = 5  # per (key, reason): log this many lines, then one per 1000


@dataclass(frozen=True, slots=True)
class BusConfig:
    router_endpoint: str = "tcp/127.0.0.1:7447"  # [-] where the router listens
    connect_timeout_ms: int = 10000  # [ms] give up connecting after this
    lease_ms: int = 2000  # [ms] transport lease: a frozen peer is dropped after this

    def __post_init__(self) -> None:
        if not re.fullmatch(_ENDPOINT_PATTERN, self.router_endpoint):
            raise ConfigError(f"bus.router_endpoint: expected e.g. tcp/127.0.0.1:7447, got {self.router_endpoint!r}")
        if not 100 <= self.connect_timeout_ms <= 600_000:
            raise ConfigError(f"bus.connect_timeout_ms: must be in [100, 600000], got {self.connect_timeout_ms}")
        if not 200 <= self.lease_ms <= 60_000:
            raise ConfigError(f"bus.lease_ms: must be in [200, 60000], got {self.lease_ms}")


def _base_config(mode: str, lease_ms: int) -> zenoh.Config:
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    conf.insert_json5("scouting/delay", "0")
    conf.insert_json5("transport/link/tx/lease", str(lease_ms))
    return conf


def client_config(cfg: BusConfig) -> zenoh.Config:
    """Config of a client session attached to the run's router."""
    conf = _base_config("client", cfg.lease_ms)
    conf.insert_json5("connect/endpoints", json.dumps([cfg.router_endpoint]))
    conf.insert_json5("connect/timeout_ms", str(cfg.connect_timeout_ms))
    conf.insert_json5("connect/exit_on_failure", "true")
    return conf


def router_config(listen_endpoint: str, lease_ms: int = 2000) -> zenoh.Config:
    """Config of the run's router session (port 0 picks a free port; see `router_locators`)."""
    conf = _base_config("router", lease_ms)
    conf.insert_json5("listen/endpoints", json.dumps([listen_endpoint]))
    conf.insert_json5("adminspace", json.dumps({"enabled": True, "permissions": {"read": True, "write": False}}))
    return conf


def router_locators(session: zenoh.Session) -> list[str]:
    """The endpoints a router session really listens on (read from its admin space)."""
    zid = str(session.info.zid())
    for reply in session.get(f"@/{zid}/router", timeout=2.0):
        if reply.ok is not None:
            return list(json.loads(reply.ok.payload.to_bytes())["locators"])
    return []


class RawInbox:
    """A subscription that hands over payload bytes undecoded (the relay forwards, never parses).

    It keeps the newest `capacity` samples (older ones are dropped, as a ring channel would). Under
    the lockstep (`bus.gate` set) it hands over only what was sent before the current tick and
    holds the rest for the next drain; see protocol/transport/lockstep.py."""

    def __init__(self, bus: Bus, key_expr: str, capacity: int) -> None:
        self.key_expr = key_expr
        self._bus_gate = lambda: bus.gate
        self._queue: collections.deque[tuple[str, bytes, int | None]] = collections.deque(maxlen=capacity)
        self._held: list[tuple[str, bytes, int | None]] = []
        self._sub = bus.session.declare_subscriber(key_expr, direct_callback(self._on_sample))

    def _on_sample(self, sample) -> None:
        key, tag = str(sample.key_expr), tag_of(sample.attachment)
        gate = self._bus_gate()
        if gate is not None:
            gate.note_arrival(key, tag)
        self._queue.append((key, sample.payload.to_bytes(), tag))

    def drain(self, max_items: int = 10_000) -> list[tuple[str, bytes]]:
        """Every (key, payload) waiting now, oldest first."""
        items, self._held = self._held, []
        q = self._queue
        while q and len(items) < max_items:
            items.append(q.popleft())
        gate = self._bus_gate()
        if gate is None:
            return [(key, payload) for key, payload, _tag in items]
        out: list[tuple[str, bytes]] = []
        for item in items:
            if item[2] is None or item[2] < gate.accept_below:
                out.append((item[0], item[1]))
            else:  # sent in this very tick by a faster process: its receivers see it next tick
                self._held.append(item)
        return out

    def close(self) -> None:
        with contextlib.suppress(zenoh.ZError):
            self._sub.undeclare()


class Inbox(RawInbox):
    """A subscription that decodes on the receiver's own thread and counts what it rejects: what
    fails to decode, is not of an `expected` type (None: any), or is not of its key's topic."""

    def __init__(self, bus: Bus, key_expr: str, expected: type | tuple[type, ...] | None, capacity: int) -> None:
        super().__init__(bus, key_expr, capacity)
        self._bus = bus
        self._expected = expected

    def drain(self, max_items: int = 10_000) -> list[tuple[str, Any]]:
        """Every (key, message) waiting now, oldest first; rejected samples are counted and skipped."""
        out: list[tuple[str, Any]] = []
        for key, payload in super().drain(max_items):
            try:
                msg: Any = decode(payload, self._expected)
                topics.check_arrival(self._bus.ns, key, msg)
                out.append((key, msg))
            except DecodeError as err:
                self._bus.note_reject(key, err)
        return out


class Bus:
    """Typed publish/subscribe for one process, under one run namespace."""

    def __init__(self, session: zenoh.Session, ns: RunNamespace) -> None:
        self.session = session
        self.ns = ns
        self.rejected: collections.Counter[tuple[str, str]] = collections.Counter()
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._inboxes: list[RawInbox] = []
        self._lock = threading.Lock()  # agents publish from their flight and link threads
        self.gate: TickGate | None = None  # set by a lockstep clock: tags what is sent, gates what is handed over

    def publish(self, where: str | Topic, msg: Any, drone_id: str = "") -> None:
        """Send `msg` on a key, or on a topic's sending key (of `drone_id` where per drone)."""
        self.publish_raw(topics.send_key(self.ns, where, msg, drone_id), encode(msg))

    def publish_raw(self, key: str, payload: bytes) -> None:
        with self._lock:
            pub = self._publishers.get(key)
            if pub is None:
                pub = self._publishers[key] = self.session.declare_publisher(key)
        gate = self.gate
        if gate is None:
            pub.put(payload)
        else:
            pub.put(payload, attachment=tag_bytes(gate.tag))

    def subscribe(
        self,
        where: str | Topic,
        expected: type | tuple[type, ...] | None = None,
        capacity: int = 256,
        drone_id: str = "*",
    ) -> Inbox:
        """Listen on a key expression, or on a topic's receiving key (of `drone_id`, "*": all).
        Only `expected` types are taken (None: whatever each key's topic carries)."""
        inbox = Inbox(self, topics.receive_key(self.ns, where, drone_id), expected, capacity)
        self._inboxes.append(inbox)
        return inbox

    def subscribe_raw(self, key_expr: str, capacity: int = 256) -> RawInbox:
        inbox = RawInbox(self, key_expr, capacity)
        self._inboxes.append(inbox)
        return inbox

    def note_reject(self, key: str, err: DecodeError) -> None:
        """Count a rejected message and log one line for it (rate-limited per key and reason)."""
        self.rejected[(key, err.reason)] += 1
        n = self.rejected[(key, err.reason)]
        if n <= _LOG_FIRST_REJECTS or n % 1000 == 0:
            log.warning("rejected message on %s: %s (%d so far)", key, err, n)

    def close(self) -> None:
        for inbox in self._inboxes:
            inbox.close()
        for pub in self._publishers.values():
            with contextlib.suppress(zenoh.ZError):
                pub.undeclare()
        if self.rejected:
            log.info("rejected messages by key and reason: %s", dict(self.rejected))


@contextlib.contextmanager
def _bus_over(session: zenoh.Session, ns: RunNamespace) -> Iterator[Bus]:
    bus = Bus(session, ns)
    try:
        yield bus
    finally:
        bus.close()
        session.close()


def open_bus(cfg: BusConfig, ns: RunNamespace) -> contextlib.AbstractContextManager[Bus]:
    """A client bus attached to the run's router; closed on every path out."""
    zenoh.init_log_from_env_or("error")
    try:
        session = zenoh.open(client_config(cfg))
    except zenoh.ZError as exc:
        raise ConnectionError(f"cannot reach the router at {cfg.router_endpoint}: {exc}") from None
    return _bus_over(session, ns)


def open_router_bus(
    listen_endpoint: str, ns: RunNamespace, lease_ms: int = 2000
) -> contextlib.AbstractContextManager[Bus]:
    """A router session (the run's hub) wrapped as a Bus; closed on every path out."""
    zenoh.init_log_from_env_or("error")
    return _bus_over(zenoh.open(router_config(listen_endpoint, lease_ms)), ns)
