"""The GCS node trusts a drone's message only on that drone's own key.

The relay gates `up/<id>/...` on drone <id>'s link and forwards it to `gcs/in/<id>/...`, so a
message there that names another drone is refused (one log line, a counter that reaches the
ledger) and changes nothing; the same message naming the key's drone is acted on.
"""

import json
import logging
from pathlib import Path

import pytest

from gcs.core import GcsCore
from gcs.node import GcsNode, site_from_scenario
from gcs.records import GcsConfig
from protocol import keys, topics
from protocol.messages import (
    Ack,
    AssignmentProgress,
    Command,
    DetectedPoi,
    DroneStatus,
    FlightPlan,
    PhotoPoi,
    PhotoRecord,
    PlannedPath,
    PoiDetections,
)
from protocol.scenario import load_scenario
from tests.fake_bus import FakeBus

SMALL = load_scenario(Path(__file__).parents[2] / "deploy" / "scenarios" / "small.json")
NOW_S = 5.0


def _status(drone: str) -> DroneStatus:
    return DroneStatus(
        t_s=4.0,
        drone_id=drone,
        role=drone.split("-")[0],
        p_W=(0.0, -10.0, 5.0),
        v_W=(0, 0, 0),
        yaw_rad=0.0,
        activity="idle",
        in_air=True,
    )


def _detections(drone: str) -> PoiDetections:
    return PoiDetections(
        t_s=4.0,
        drone_id=drone,
        report_id=f"{drone}/d0001",
        pois=(DetectedPoi("poi-000", (0.0, -4.5, 5.0), (0.0, -1.0, 0.0), 3.0),),
    )


def _progress(drone: str) -> AssignmentProgress:
    return AssignmentProgress(
        t_s=4.0, drone_id=drone, report_id=f"{drone}/p0001", assignment_id=f"{drone}-flight", phase="takeoff"
    )


def _photo(drone: str) -> PhotoRecord:
    return PhotoRecord(
        t_s=4.0,
        drone_id=drone,
        photo_id=f"{drone}/ph0001",
        p_W=(0.0, -10.0, 5.0),
        v_W=(0, 0, 0),
        q_BW=(1.0, 0.0, 0.0, 0.0),
        pois=(PhotoPoi("poi-000", q=0.9, q_blur=1.0, q_res=0.9, q_area=1.0, depth_m=5.5),),
    )


def _ack(drone: str) -> Ack:
    return Ack(t_s=4.0, drone_id=drone, kind="command", ids=("c-photographer-1/land",))


def _flight_plan(drone: str) -> FlightPlan:
    plan = PlannedPath(t0_s=5.0, dt_s=1.0, points_W=((0.0, 0.0, 5.0), (10.0, 0.0, 5.0)))
    return FlightPlan(t_s=4.0, drone_id=drone, plan_id=f"{drone}/plan-1", plan=plan)


# (topic, message for a drone, the key's drone, the drone a forger claims to be)
CASES = [
    (keys.STATUS, _status, "explorer-1", "explorer-2"),
    (keys.DETECTIONS, _detections, "explorer-1", "explorer-2"),
    (keys.PROGRESS, _progress, "photographer-1", "photographer-2"),
    (keys.PHOTO, _photo, "photographer-1", "photographer-2"),
    (keys.ACK, _ack, "photographer-1", "photographer-2"),
    (keys.FLIGHT_PLAN, _flight_plan, "photographer-1", "photographer-2"),
]


@pytest.fixture
def node() -> GcsNode:
    team = [d.drone_id for d in SMALL.drones]
    bus = FakeBus()
    node = GcsNode(bus, GcsCore(GcsConfig(), site_from_scenario(SMALL, team)), out_dir=None)
    # A command waiting in the outbox for photographer-1's ack, sent once before the test's step.
    node.outbox.put(
        topics.COMMAND,
        "c-photographer-1/land",
        keys.gcs_out(bus.ns, "photographer-1", keys.COMMAND),
        Command(t_s=1.0, drone_id="photographer-1", command_id="c-photographer-1/land", command="land"),
    )
    node.step(NOW_S)
    bus.take()
    return node


def _snapshot(node: GcsNode) -> tuple:
    return node.core.ledger(), list(node.core.events), node.outbox.pending()


@pytest.mark.parametrize("topic,make,owner,claimed", CASES, ids=[c[0] for c in CASES])
def test_message_claiming_another_drone_is_refused_and_changes_nothing(node, caplog, topic, make, owner, claimed):
    key = keys.gcs_in(node.bus.ns, owner, topic)
    before = _snapshot(node)
    with caplog.at_level(logging.WARNING):
        assert node.bus.deliver(key, make(claimed)) == 1
        node.step(NOW_S)
    assert node.bus.take() == [], "no ack, no order: the GCS answers nothing"
    assert _snapshot(node) == before, "ledger, events and outbox unchanged"
    assert node.bus.rejected == {(key, "sender_mismatch"): 1}
    assert any(
        key in r.getMessage() and "sender_mismatch" in r.getMessage() and repr(claimed) in r.getMessage()
        for r in caplog.records
    ), caplog.text


@pytest.mark.parametrize("topic,make,owner,claimed", CASES, ids=[c[0] for c in CASES])
def test_the_same_message_from_the_keys_own_drone_is_accepted(node, topic, make, owner, claimed):
    key = keys.gcs_in(node.bus.ns, owner, topic)
    before = _snapshot(node)
    node.bus.deliver(key, make(owner))
    node.step(NOW_S)
    assert node.bus.rejected == {}
    assert _snapshot(node) != before, "an accepted message changes the GCS's state"
    acks = [m for k, m in node.bus.take() if isinstance(m, Ack)]
    if topic in (keys.DETECTIONS, keys.PROGRESS, keys.PHOTO):
        assert [(a.drone_id, a.kind) for a in acks] == [(owner, topic)]  # ack kind = topic here
    if topic == keys.ACK:
        assert node.outbox.pending() == 0
    if topic == keys.DETECTIONS:
        assert set(node.core.pois) == {"poi-000"} and node.core.pois["poi-000"].reported_by == owner
    if topic == keys.PHOTO:
        assert node.core.pois["poi-000"].photos == [f"{owner}/ph0001"]
    if topic == keys.STATUS:
        assert node.core.drones[owner].status == make(owner)


def test_refusals_reach_the_ledger(node, tmp_path):
    node.out_dir = tmp_path
    key = keys.gcs_in(node.bus.ns, "explorer-1", keys.DETECTIONS)
    for _ in range(3):
        node.bus.deliver(key, _detections("explorer-2"))
    node.step(NOW_S)
    node.write_ledger()
    ledger = json.loads((tmp_path / "gcs_ledger.json").read_text())
    assert ledger["rejected_messages"] == {f"{key} (sender_mismatch)": 3}
    assert ledger["pois"] == []


@pytest.mark.parametrize("topic,make,owner,claimed", CASES, ids=[c[0] for c in CASES])
def test_a_message_on_another_topics_key_is_refused_and_changes_nothing(node, topic, make, owner, claimed):
    # the drone's own message, of a type the GCS takes, but on the key of a topic that carries another
    other = keys.STATUS if topic != keys.STATUS else keys.DETECTIONS
    key = keys.gcs_in(node.bus.ns, owner, other)
    before = _snapshot(node)
    assert node.bus.deliver(key, make(owner)) == 1
    node.step(NOW_S)
    assert node.bus.take() == [], "no ack, no order: the GCS answers nothing"
    assert _snapshot(node) == before, "ledger, events and outbox unchanged"
    assert node.bus.rejected == {(key, "wrong_topic"): 1}
