"""Every topic of a run, declared once: its name, the message types it carries, how it is delivered
and which way it travels. The bus, the outbox, the relay and the nodes read this table; nothing
else repeats a topic's type or delivery.

Delivery:
- LATEST: only the newest sample matters, and the sender sends it again on its own period
  (status, traffic, truth, clock); a lost sample costs nothing but its age.
- ACKED: kept in the sender's outbox and re-sent until the receiver's `Ack` names it (detections,
  progress and photos up; assignments and commands down). `Ack.kind` is one of their names.
- ONCE: every sample counts, and none is re-sent (acks: the next copy of what they acknowledge is
  acked again; camera captures and photos; the world's detection passes).

Routes: UP and DOWN cross the radio (the relay joins `up/<id>/<name>` to `gcs/in/<id>/<name>` and
`gcs/out/<id>/<name>` to `down/<id>/<name>`); LOCAL topics (the simulated world, the run's own
plumbing) have one key each, built by their helper in `protocol/keys.py`.
"""

from __future__ import annotations

import enum
import functools
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from protocol import keys
from protocol.errors import DecodeError
from protocol.keys import RunNamespace
from protocol.messages import (
    Ack,
    AgentReady,
    Assignment,
    AssignmentProgress,
    CaptureRequest,
    ClockInfo,
    Command,
    DroneStatus,
    FlightPlan,
    MissionStatus,
    PhotoRecord,
    PlanVerdict,
    PoiDetections,
    RelayStats,
    Tick,
    TickDone,
    Traffic,
    VehicleState,
)


class Delivery(enum.Enum):
    LATEST = "latest"
    ACKED = "acked"
    ONCE = "once"


class Route(enum.Enum):
    UP = "up"  # drone -> GCS, over the radio
    DOWN = "down"  # GCS -> drone, over the radio
    LOCAL = "local"  # not over the radio


@dataclass(frozen=True)
class Topic:
    """One topic: what it is called, what it carries, how it is delivered and which way it goes."""

    name: str
    types: tuple[type, ...]
    delivery: Delivery
    route: Route
    path: Callable[..., str] | None = None  # LOCAL: its keys helper, (ns, drone_id) or (ns)
    per_drone: bool = True  # one key per drone (else one for the run)

    def pub_key(self, ns: RunNamespace, drone_id: str = "") -> str:
        """Where the sender puts it (a drone's `up/`, the GCS's `gcs/out/`, or the one LOCAL key)."""
        if self.per_drone and (not drone_id or "*" in drone_id):
            raise ValueError(f"topic {self.name}: sending needs a drone id, got {drone_id!r}")
        if self.route is Route.UP:
            return keys.up(ns, drone_id, self.name)
        if self.route is Route.DOWN:
            return keys.gcs_out(ns, drone_id, self.name)
        return self._local_key(ns, drone_id)

    def sub_key(self, ns: RunNamespace, drone_id: str = "*") -> str:
        """Where the receiver hears it (`gcs/in/`, `down/`, or the LOCAL key); "*" for every drone."""
        if self.route is Route.UP:
            return keys.gcs_in(ns, drone_id, self.name)
        if self.route is Route.DOWN:
            return keys.down(ns, drone_id, self.name)
        return self._local_key(ns, drone_id)

    def _local_key(self, ns: RunNamespace, drone_id: str) -> str:
        assert self.path is not None, f"LOCAL topic {self.name} has no keys helper"
        return self.path(ns, drone_id) if self.per_drone else self.path(ns)

    def carries(self, msg: Any) -> bool:
        return isinstance(msg, self.types)

    def require(self, msg: Any) -> None:
        """ValueError, in one line, unless `msg` is of a type this topic carries (a sender's bug)."""
        if not self.carries(msg):
            raise ValueError(f"{type(msg).__name__} is not carried on topic {self.name} ({self.carried})")

    def check(self, msg: Any) -> None:
        """DecodeError("wrong_topic") unless `msg` is of a type this topic carries (a receiver's check)."""
        if not self.carries(msg):
            raise DecodeError("wrong_topic", f"{type(msg).__name__} on topic {self.name}, which carries {self.carried}")

    @property
    def carried(self) -> str:
        return "/".join(t.__name__ for t in self.types)


def _link(name: str, cls: type, delivery: Delivery, route: Route) -> Topic:
    return Topic(name, (cls,), delivery, route)


def _local(path: Callable[..., str], cls: type, delivery: Delivery, per_drone: bool = True) -> Topic:
    return Topic(path.__name__, (cls,), delivery, Route.LOCAL, path, per_drone)


# drone -> GCS
STATUS = _link(keys.STATUS, DroneStatus, Delivery.LATEST, Route.UP)
DETECTIONS = _link(keys.DETECTIONS, PoiDetections, Delivery.ACKED, Route.UP)
PROGRESS = _link(keys.PROGRESS, AssignmentProgress, Delivery.ACKED, Route.UP)
PHOTO = _link(keys.PHOTO, PhotoRecord, Delivery.ACKED, Route.UP)
ACK_UP = _link(keys.ACK, Ack, Delivery.ONCE, Route.UP)  # the drone's receipt for an order
FLIGHT_PLAN = _link(keys.FLIGHT_PLAN, FlightPlan, Delivery.ACKED, Route.UP)  # a flight to approve
# GCS -> drone
ASSIGNMENT = _link(keys.ASSIGNMENT, Assignment, Delivery.ACKED, Route.DOWN)
COMMAND = _link(keys.COMMAND, Command, Delivery.ACKED, Route.DOWN)
TRAFFIC = _link(keys.TRAFFIC, Traffic, Delivery.LATEST, Route.DOWN)
ACK_DOWN = _link(keys.ACK, Ack, Delivery.ONCE, Route.DOWN)  # the GCS's receipt for a report
PLAN_VERDICT = _link(keys.PLAN_VERDICT, PlanVerdict, Delivery.ACKED, Route.DOWN)  # its answer
# not over the radio
CLOCK = _local(keys.clock, ClockInfo, Delivery.LATEST, per_drone=False)
LOCKSTEP_TICK = _local(keys.lockstep_tick, Tick, Delivery.ONCE, per_drone=False)
LOCKSTEP_DONE = _local(keys.lockstep_done, TickDone, Delivery.ONCE)  # per participant (its name)
TRUTH = _local(keys.truth, VehicleState, Delivery.LATEST)
SENSOR_DETECTIONS = _local(keys.sensor_detections, PoiDetections, Delivery.ONCE)
CAMERA_CAPTURE = _local(keys.camera_capture, CaptureRequest, Delivery.ONCE)
CAMERA_PHOTO = _local(keys.camera_photo, PhotoRecord, Delivery.ONCE)
RELAY_STATS = _local(keys.relay_stats, RelayStats, Delivery.LATEST, per_drone=False)
READY = _local(keys.ready, AgentReady, Delivery.LATEST)
GCS_STATUS = _local(keys.gcs_status, MissionStatus, Delivery.LATEST, per_drone=False)

TOPICS: tuple[Topic, ...] = (
    STATUS,
    DETECTIONS,
    PROGRESS,
    PHOTO,
    ACK_UP,
    FLIGHT_PLAN,
    ASSIGNMENT,
    COMMAND,
    TRAFFIC,
    ACK_DOWN,
    PLAN_VERDICT,
    CLOCK,
    LOCKSTEP_TICK,
    LOCKSTEP_DONE,
    TRUTH,
    SENSOR_DETECTIONS,
    CAMERA_CAPTURE,
    CAMERA_PHOTO,
    RELAY_STATS,
    READY,
    GCS_STATUS,
)
UPLINK = tuple(t for t in TOPICS if t.route is Route.UP)
DOWNLINK = tuple(t for t in TOPICS if t.route is Route.DOWN)
ACKED_NAMES: tuple[str, ...] = tuple(t.name for t in TOPICS if t.delivery is Delivery.ACKED)  # Ack.kind

_ON_LINK: dict[tuple[Route, str], Topic] = {(t.route, t.name): t for t in UPLINK + DOWNLINK}
_ROUTE_OF_SIDE = {"up": Route.UP, "gcs/in": Route.UP, "gcs/out": Route.DOWN, "down": Route.DOWN}


def carried(topics: Iterable[Topic]) -> tuple[type, ...]:
    """Every message type the given topics carry, each once (a wildcard subscription's types)."""
    return tuple(dict.fromkeys(cls for t in topics for cls in t.types))


def on_link(route: Route, name: str) -> Topic:
    """The UP or DOWN topic called `name`; ValueError if there is none."""
    topic = _ON_LINK.get((route, name))
    if topic is None:
        raise ValueError(f"no {route.value}link topic {name!r} (protocol/topics.py lists them)")
    return topic


@functools.lru_cache(maxsize=4096)
def of_key(ns: RunNamespace, key: str) -> Topic | None:
    """The topic whose key (on any side of the relay) `key` is, or None."""
    parts = keys.split_link_key(ns, key)
    if parts is not None:
        side, _drone_id, name = parts
        return _ON_LINK.get((_ROUTE_OF_SIDE[side], name))
    for topic, pattern in _local_patterns(ns):
        if pattern.fullmatch(key):
            return topic
    return None


@functools.lru_cache(maxsize=64)
def _local_patterns(ns: RunNamespace) -> tuple[tuple[Topic, re.Pattern[str]], ...]:
    # each LOCAL key with its drone id as a wildcard: keys.py stays the one place that spells them
    return tuple(
        (t, re.compile(re.escape(t.sub_key(ns, "\0")).replace("\0", "[^/]+"))) for t in TOPICS if t.route is Route.LOCAL
    )


def send_key(ns: RunNamespace, where: str | Topic, msg: Any, drone_id: str = "") -> str:
    """The key to publish `msg` on, from a Topic (and drone id) or a key; ValueError, in one line,
    for a key of no topic or a message its topic does not carry (a sender's bug, caught at once)."""
    key = where.pub_key(ns, drone_id) if isinstance(where, Topic) else where
    topic = where if isinstance(where, Topic) else of_key(ns, key)
    if topic is None:
        raise ValueError(f"no topic has key {key!r} (protocol/topics.py lists them)")
    topic.require(msg)
    return key


def receive_key(ns: RunNamespace, where: str | Topic, drone_id: str = "*") -> str:
    """The key expression to listen on: a Topic's receiving key (of `drone_id`, "*": all), or `where`."""
    return where.sub_key(ns, drone_id) if isinstance(where, Topic) else where


def check_arrival(ns: RunNamespace, key: str, msg: Any) -> None:
    """DecodeError unless `key` is a topic's and `msg` of a type that topic carries."""
    topic = of_key(ns, key)
    if topic is None:
        raise DecodeError("unknown_topic", f"no topic has key {key}")
    topic.check(msg)
