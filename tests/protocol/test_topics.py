"""The topic table (protocol/topics.py): complete, and the source of the ack kinds."""

from __future__ import annotations

import inspect

import pytest

from protocol import keys, topics
from protocol.codec import decode, encode
from protocol.errors import DecodeError
from protocol.keys import RunNamespace
from protocol.messages import MESSAGE_TYPES, Ack
from protocol.topics import Delivery, Route

NS = RunNamespace("topics")
DRONE = "explorer-1"
_LINK_SIDES = {"up", "down", "gcs_in", "gcs_out"}  # keys helpers taking (ns, drone_id, topic)
_NOT_KEYS = {"split_link_key", "last_segment"}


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
    assert names == {"status", "detections", "progress", "photo", "ack", "assignment", "command", "traffic"}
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
        ("traffic", Route.DOWN): Delivery.LATEST,
        ("ack", Route.DOWN): Delivery.ONCE,
    }


def test_ack_kinds_are_the_acked_topics_names_and_nothing_else():
    assert topics.ACKED_NAMES == ("detections", "progress", "photo", "assignment", "command")
    for t in topics.TOPICS:
        ack = Ack(t_s=1.0, drone_id=DRONE, kind=t.name, ids=("x",))
        if t.delivery is Delivery.ACKED:
            assert decode(encode(ack), Ack) == ack
        else:
            with pytest.raises(DecodeError, match=rf"^bad_field: Ack.kind: '{t.name}' not one of"):
                decode(encode(ack), Ack)
