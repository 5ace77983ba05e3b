"""The topic table (protocol/topics.py): complete, the source of the ack kinds, and enforced by the
bus on both ends (the real Bus, over an in-process Zenoh router session on loopback)."""

from __future__ import annotations

import inspect
import time
from collections.abc import Iterator

import pytest

from protocol import keys, topics
from protocol.codec import decode, encode
from protocol.errors import DecodeError
from protocol.keys import RunNamespace
from protocol.messages import MESSAGE_TYPES, Ack, DetectedPoi, DroneStatus, PoiDetections
from protocol.topics import Delivery, Route
from protocol.transport.bus import Bus, open_router_bus

NS = RunNamespace("topics")
DRONE = "explorer-1"
_LINK_SIDES = {"up", "down", "gcs_in", "gcs_out"}  # keys helpers taking (ns, drone_id, topic)
_NOT_KEYS = {"split_link_key", "last_segment", "lockstep_member"}  # (the last: a liveliness token's key, not a topic's)


def _key_helpers() -> list:
    """Every function of protocol.keys that builds the key of one thing (not the link sides)."""
    return [
        fn
        for name, fn in inspect.getmembers(keys, inspect.isfunction)
        if fn.__module__ == keys.__name__ and name not in _LINK_SIDES | _NOT_KEYS
    ]


def _link_names() -> set[str]:
    """The topic names protocol.keys declares for the drone <-> GCS link (its upper-case strings)."""
    return {v for n, v in vars(keys).items() if n.isupper() and isinstance(v, str) and not n.endswith("_PATTERN")}


def test_every_key_protocol_keys_can_build_is_a_topics_and_maps_back_to_it():
    helpers = _key_helpers()
    assert len(helpers) >= 8, "the walk found the keys helpers"  # clock, truth, ... gcs_status
    for fn in helpers:
        args = (NS, DRONE) if len(inspect.signature(fn).parameters) == 2 else (NS,)
        topic = topics.of_key(NS, fn(*args))
        assert topic is not None and topic.path is fn, f"keys.{fn.__name__} has no topic"
    names = _link_names()
    assert names == {
        "status",
        "detections",
        "progress",
        "photo",
        "ack",
        "flight_plan",
        "assignment",
        "command",
        "traffic",
        "plan_verdict",
    }
    for name in names:
        up = topics.of_key(NS, keys.up(NS, DRONE, name))
        down = topics.of_key(NS, keys.down(NS, DRONE, name))
        assert up is not None or down is not None, f"link topic {name!r} has no Topic"
        # each side of the relay names the same topic
        assert topics.of_key(NS, keys.gcs_in(NS, DRONE, name)) is up
        assert topics.of_key(NS, keys.gcs_out(NS, DRONE, name)) is down
    for t in topics.TOPICS:
        assert topics.of_key(NS, t.pub_key(NS, DRONE)) is t and topics.of_key(NS, t.sub_key(NS, DRONE)) is t
    assert set(topics.carried(topics.TOPICS)) == set(MESSAGE_TYPES), "every message type travels on a topic"


def test_keys_of_no_topic_map_to_none():
    assert topics.of_key(NS, keys.up(NS, DRONE, "bogus")) is None
    assert topics.of_key(NS, keys.gcs_out(NS, DRONE, keys.STATUS)) is None  # status only goes up
    assert topics.of_key(NS, keys.up(NS, DRONE, keys.TRAFFIC)) is None  # traffic only comes down
    assert topics.of_key(NS, keys.truth(RunNamespace("other"), DRONE)) is None  # another run's
    assert topics.of_key(NS, f"{keys.truth(NS, DRONE)}/extra") is None


def test_delivery_and_route_of_the_link_topics():
    got = {(t.name, t.route): t.delivery for t in topics.UPLINK + topics.DOWNLINK}
    assert got == {
        ("status", Route.UP): Delivery.LATEST,
        ("detections", Route.UP): Delivery.ACKED,
        ("progress", Route.UP): Delivery.ACKED,
        ("photo", Route.UP): Delivery.ACKED,
        ("ack", Route.UP): Delivery.ONCE,
        ("assignment", Route.DOWN): Delivery.ACKED,
        ("command", Route.DOWN): Delivery.ACKED,
        ("flight_plan", Route.UP): Delivery.ACKED,
        ("plan_verdict", Route.DOWN): Delivery.ACKED,
        ("traffic", Route.DOWN): Delivery.LATEST,
        ("ack", Route.DOWN): Delivery.ONCE,
    }


def test_ack_kinds_are_the_acked_topics_names_and_nothing_else():
    acked = ("detections", "progress", "photo", "flight_plan", "assignment", "command", "plan_verdict")
    assert topics.ACKED_NAMES == acked
    for t in topics.TOPICS:
        ack = Ack(t_s=1.0, drone_id=DRONE, kind=t.name, ids=("x",))
        if t.delivery is Delivery.ACKED:
            assert decode(encode(ack), Ack) == ack
        else:
            with pytest.raises(DecodeError, match=rf"^bad_field: Ack.kind: '{t.name}' not one of"):
                decode(encode(ack), Ack)


def _status() -> DroneStatus:
    return DroneStatus(
        t_s=1.0, drone_id=DRONE, role="explorer", p_W=(0, 0, 5), v_W=(0, 0, 0), yaw_rad=0.0, activity="idle"
    )


def _report(rid: str) -> PoiDetections:
    return PoiDetections(
        t_s=1.0, drone_id=DRONE, report_id=rid, pois=(DetectedPoi("poi-000", (0.0, -4.5, 5.0), (0.0, -1.0, 0.0), 1.0),)
    )


@pytest.fixture
def bus() -> Iterator[Bus]:
    with open_router_bus("tcp/127.0.0.1:0", NS) as b:
        yield b


def _drain_until(inbox, pred, what: str, timeout_s: float = 10.0) -> list:
    got: list = []
    deadline = time.monotonic() + timeout_s
    while not pred(got):
        assert time.monotonic() < deadline, f"not within {timeout_s} s: {what} (got {got})"
        got += inbox.drain()
        time.sleep(0.01)
    return got


def test_a_message_of_the_wrong_type_on_a_topic_is_rejected_counted_and_the_next_one_taken(bus):
    inbox = bus.subscribe(topics.DETECTIONS)  # the GCS's side: gcs/in/*/detections
    key = topics.DETECTIONS.sub_key(NS, DRONE)
    bus.publish_raw(key, encode(_status()))  # a status on the detections topic (raw: publish refuses it)
    bus.publish_raw(key, encode(_report("r1")))
    got = _drain_until(inbox, lambda g: len(g) + sum(bus.rejected.values()) == 2, "both taken or rejected")
    assert got == [(key, _report("r1"))], "the status on the detections topic was taken"
    assert bus.rejected == {(key, "wrong_topic"): 1}


def test_a_wildcard_inbox_checks_each_key_against_its_own_topic(bus):
    inbox = bus.subscribe(keys.gcs_in(NS, "*", "*"), topics.carried(topics.UPLINK))  # as the GCS listens
    report_key = keys.gcs_in(NS, DRONE, keys.DETECTIONS)
    bogus_key = keys.gcs_in(NS, DRONE, "bogus")
    status_key = keys.gcs_in(NS, DRONE, keys.STATUS)
    bus.publish_raw(report_key, encode(_status()))  # a type the inbox takes, on another topic's key
    bus.publish_raw(bogus_key, encode(_status()))  # a key of no topic
    bus.publish_raw(status_key, encode(_status()))
    got = _drain_until(inbox, lambda g: len(g) + sum(bus.rejected.values()) == 3, "all three taken or rejected")
    assert got == [(status_key, _status())], "a message off its topic was taken"
    assert bus.rejected == {(report_key, "wrong_topic"): 1, (bogus_key, "unknown_topic"): 1}


def test_publish_refuses_a_key_of_no_topic_or_a_message_off_its_topic_in_one_line(bus):
    with pytest.raises(ValueError, match=r"^DroneStatus is not carried on topic detections \(PoiDetections\)$"):
        bus.publish(topics.DETECTIONS, _status(), drone_id=DRONE)
    with pytest.raises(ValueError, match=r"^DroneStatus is not carried on topic detections \(PoiDetections\)$"):
        bus.publish(keys.up(NS, DRONE, keys.DETECTIONS), _status())  # the string-key API is checked too
    with pytest.raises(ValueError, match=r"^no topic has key 'flocksight/topics/up/explorer-1/bogus'"):
        bus.publish(keys.up(NS, DRONE, "bogus"), _status())
    with pytest.raises(ValueError, match=r"^topic status: sending needs a drone id, got ''$"):
        bus.publish(topics.STATUS, _status())
    # ... and the same bus sends what belongs, on the topic's sending key
    inbox = bus.subscribe(keys.up(NS, "*", keys.STATUS), DroneStatus)
    bus.publish(topics.STATUS, _status(), drone_id=DRONE)
    got = _drain_until(inbox, lambda g: len(g) == 1, "the status on up/<id>/status")
    assert got == [(keys.up(NS, DRONE, keys.STATUS), _status())] and bus.rejected == {}
