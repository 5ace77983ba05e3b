"""The drone's side of the GCS link (agents.link.GcsLink) over the fake bus, with hand-built
messages: the outbox re-sends until acknowledged and an ack clears it; every delivery of an order
is acknowledged (an ack can be lost) but the order is handed to the agent once; what is queued out
of comm is held and goes out once the link opens. Most tests step the link's loop by hand
(`_poll` at a sim time of the test's choosing); the last runs its thread."""

from __future__ import annotations

import time

import pytest

from agents.link import GcsLink
from protocol import keys, topics
from protocol.messages import (
    Ack,
    AssignedPoi,
    Assignment,
    Command,
    DetectedPoi,
    DroneStatus,
    PlannedPath,
    PlanVerdict,
    PoiDetections,
    Traffic,
    TrafficEntry,
)
from tests.agents.fakes import FakeBus, FakeClock

ME = "photographer-1"


def link(status=None) -> tuple[GcsLink, FakeBus, FakeClock]:
    clock = FakeClock()
    bus = FakeBus(clock)
    return GcsLink(bus, ME, clock, status or (lambda: None), resend_interval_s=1.0), bus, clock


def up(bus: FakeBus, topic: str) -> list:
    return bus.sent(keys.up(bus.ns, ME, topic))


def report(rid: str = f"{ME}/d0001") -> PoiDetections:
    return PoiDetections(
        t_s=1.0, drone_id=ME, report_id=rid, pois=(DetectedPoi("poi-000", (0.0, -4.5, 5.0), (0.0, -1.0, 0.0), 0.5),)
    )


def order(aid: str = f"a0001-{ME}", drone: str = ME) -> Assignment:
    return Assignment(
        t_s=2.0,
        assignment_id=aid,
        drone_id=drone,
        pois=(AssignedPoi("poi-000", (0.0, -4.5, 5.0), (0.0, -1.0, 0.0)),),
        home_W=(-4.0, -27.7, 6.0),
        return_radius_m=10.0,
        antenna_W=(0.0, -22.0, 3.0),
    )


def from_gcs(bus: FakeBus, topic: str, msg) -> None:
    bus.publish(keys.down(bus.ns, ME, topic), msg)


def step(lk: GcsLink, clock: FakeClock, t_s: float) -> None:
    clock.t = t_s
    lk._poll(t_s)


def test_a_queued_report_is_resent_every_interval_until_acked_and_then_never_again():
    lk, bus, clock = link()
    lk.queue(topics.DETECTIONS, f"{ME}/d0001", report())
    for t in (0.0, 0.5, 0.99, 1.0, 1.5, 2.0):
        step(lk, clock, t)
    assert len(up(bus, keys.DETECTIONS)) == 3  # at 0, 1 and 2 s
    assert up(bus, keys.DETECTIONS)[0] == report()
    # An ack of another kind with that id, or of another id, clears nothing.
    from_gcs(bus, keys.ACK, Ack(t_s=2.1, drone_id=ME, kind="photo", ids=(f"{ME}/d0001",)))
    from_gcs(bus, keys.ACK, Ack(t_s=2.1, drone_id=ME, kind="detections", ids=(f"{ME}/d0002",)))
    step(lk, clock, 2.2)
    assert lk.pending("detections") == 1 and lk.acked == 0
    from_gcs(bus, keys.ACK, Ack(t_s=2.3, drone_id=ME, kind="detections", ids=(f"{ME}/d0001",)))
    step(lk, clock, 2.4)
    assert lk.pending() == 0 and lk.acked == 1
    for t in (3.0, 4.0, 10.0):
        step(lk, clock, t)
    assert len(up(bus, keys.DETECTIONS)) == 3


def test_one_ack_clears_each_id_it_names_and_only_those():
    lk, bus, clock = link()
    for i in (1, 2, 3):
        lk.queue(topics.DETECTIONS, f"{ME}/d000{i}", report(f"{ME}/d000{i}"))
    step(lk, clock, 0.0)
    from_gcs(bus, keys.ACK, Ack(t_s=0.1, drone_id=ME, kind="detections", ids=(f"{ME}/d0001", f"{ME}/d0003")))
    step(lk, clock, 1.0)
    assert lk.pending() == 1 and lk.acked == 2
    assert [m.report_id for m in up(bus, keys.DETECTIONS)] == [
        f"{ME}/d0001",
        f"{ME}/d0002",
        f"{ME}/d0003",
        f"{ME}/d0002",
    ]


def acks(bus: FakeBus) -> list[tuple[str, tuple[str, ...]]]:
    return [(a.kind, a.ids) for a in up(bus, keys.ACK)]


def test_a_duplicate_order_is_acked_again_but_acted_on_once():
    lk, bus, clock = link()
    from_gcs(bus, keys.ASSIGNMENT, order())
    step(lk, clock, 2.0)
    from_gcs(bus, keys.ASSIGNMENT, order())  # the GCS's re-send: same assignment id
    step(lk, clock, 3.0)
    assert acks(bus) == [("assignment", (f"a0001-{ME}",))] * 2
    assert lk.next_order() == order()
    assert lk.next_order() is None
    # a new order is a new order
    from_gcs(bus, keys.ASSIGNMENT, order(f"a0002-{ME}"))
    step(lk, clock, 4.0)
    assert lk.next_order().assignment_id == f"a0002-{ME}" and lk.next_order() is None


def test_a_plan_verdict_is_acked_each_time_kept_apart_from_the_orders_and_taken_once():
    lk, bus, clock = link()
    verdict = PlanVerdict(t_s=2.0, drone_id=ME, plan_id=f"{ME}/plan-1", verdict="delay", delay_s=1.5)
    from_gcs(bus, keys.PLAN_VERDICT, verdict)
    step(lk, clock, 2.0)
    from_gcs(bus, keys.PLAN_VERDICT, verdict)  # re-sent: our ack was lost
    step(lk, clock, 3.0)
    assert acks(bus) == [("plan_verdict", (f"{ME}/plan-1",))] * 2
    assert lk.next_order() is None  # not an order
    assert lk.next_verdict() == verdict and lk.next_verdict() is None


def test_a_lost_ack_is_made_good_by_the_re_ack_of_the_next_delivery():
    lk, bus, clock = link()
    land = Command(t_s=5.0, drone_id=ME, command_id=f"{ME}/land", command="land")
    bus.uplink_open = False  # out of comm: our ack does not reach the GCS
    from_gcs(bus, keys.COMMAND, land)
    step(lk, clock, 5.0)
    assert [(m.kind, m.ids) for k, m in bus.lost if k.endswith("/ack")] == [("command", (f"{ME}/land",))]
    assert acks(bus) == []
    assert lk.next_order() == land  # acted on at once all the same
    bus.uplink_open = True
    from_gcs(bus, keys.COMMAND, land)  # the GCS, unacknowledged, sends it again
    step(lk, clock, 6.0)
    assert acks(bus) == [("command", (f"{ME}/land",))]
    assert lk.next_order() is None


def test_what_is_queued_out_of_comm_is_held_and_sent_once_the_link_opens():
    lk, bus, clock = link()
    bus.uplink_open = False
    lk.queue(topics.DETECTIONS, f"{ME}/d0001", report())
    for t in (0.0, 1.0, 2.0):
        step(lk, clock, t)
    assert len([m for k, m in bus.lost if k.endswith("/detections")]) == 3  # tried, dropped by the relay
    assert up(bus, keys.DETECTIONS) == [] and lk.pending("detections") == 1
    bus.uplink_open = True
    step(lk, clock, 2.5)  # not due yet: the last try was at 2 s
    assert up(bus, keys.DETECTIONS) == []
    step(lk, clock, 3.0)
    assert up(bus, keys.DETECTIONS) == [report()]
    from_gcs(bus, keys.ACK, Ack(t_s=3.1, drone_id=ME, kind="detections", ids=(f"{ME}/d0001",)))
    step(lk, clock, 4.0)
    assert lk.pending() == 0 and len(up(bus, keys.DETECTIONS)) == 1


def test_orders_and_traffic_for_another_drone_are_neither_acked_nor_kept():
    lk, bus, clock = link()
    # (the relay would never put them on our keys; the link checks all the same)
    from_gcs(bus, keys.ASSIGNMENT, order("a0001-photographer-2", drone="photographer-2"))
    other = TrafficEntry(drone_id="explorer-1", p_W=(0.0, 0.0, 10.0), v_W=(0.0, 0.0, 0.0), t_s=1.0)
    from_gcs(bus, keys.TRAFFIC, Traffic(t_s=1.0, drone_id="photographer-2", others=(other,)))
    step(lk, clock, 1.0)
    assert acks(bus) == [] and lk.next_order() is None and lk.traffic(1.0, 3.0) == []


def test_traffic_is_the_latest_report_and_old_entries_count_only_with_a_plan():
    lk, bus, clock = link()
    plan = PlannedPath(t0_s=0.0, dt_s=0.25, points_W=((0.0, 0.0, 10.0), (1.0, 0.0, 10.0)))
    first = Traffic(
        t_s=1.0,
        drone_id=ME,
        others=(TrafficEntry(drone_id="explorer-1", p_W=(0.0, 0.0, 10.0), v_W=(0.0, 0.0, 0.0), t_s=1.0),),
    )
    second = Traffic(
        t_s=2.0,
        drone_id=ME,
        others=(
            TrafficEntry(drone_id="explorer-1", p_W=(5.0, 0.0, 10.0), v_W=(0.0, 0.0, 0.0), t_s=2.0),
            TrafficEntry(drone_id="photographer-2", p_W=(9.0, 0.0, 6.0), v_W=(0.0, 0.0, 0.0), t_s=0.5, plan=plan),
        ),
    )
    from_gcs(bus, keys.TRAFFIC, first)
    from_gcs(bus, keys.TRAFFIC, second)
    step(lk, clock, 2.0)
    assert [e.p_W for e in lk.traffic(2.0, 3.0)] == [(5.0, 0.0, 10.0), (9.0, 0.0, 6.0)]
    # 10 s later: explorer-1's entry (8 s old) is stale, photographer-2's plan still predicts it
    assert [e.drone_id for e in lk.traffic(10.0, 3.0)] == ["photographer-2"]


@pytest.mark.timeout(30)
def test_the_link_thread_sends_the_heartbeat_and_acks_orders_on_its_own():
    clock = FakeClock()
    bus = FakeBus(clock)
    status = DroneStatus(
        t_s=0.0,
        drone_id=ME,
        role="photographer",
        p_W=(0.0, 0.0, 6.0),
        v_W=(0.0, 0.0, 0.0),
        yaw_rad=0.0,
        activity="idle",
    )
    lk = GcsLink(bus, ME, clock, lambda: status).start()
    try:
        from_gcs(bus, keys.ASSIGNMENT, order())
        deadline = time.monotonic() + 10.0
        got = None
        while got is None and time.monotonic() < deadline:
            got = lk.next_order()
            time.sleep(0.01)
        assert got == order(), "the link thread never handed over the assignment"
        while not up(bus, keys.STATUS) and time.monotonic() < deadline:
            time.sleep(0.01)
        assert up(bus, keys.STATUS)[:1] == [status], "no heartbeat"
        assert acks(bus) == [("assignment", (f"a0001-{ME}",))]
    finally:
        lk.close()
    assert not lk._thread.is_alive()


def test_queue_takes_only_an_acked_uplink_topic_and_a_message_it_carries():
    lk, bus, clock = link()
    status = DroneStatus(
        t_s=0.0, drone_id=ME, role="photographer", p_W=(0, 0, 6), v_W=(0, 0, 0), yaw_rad=0.0, activity="idle"
    )
    with pytest.raises(ValueError, match=r"^topic status is latest, not acked: nothing acknowledges it$"):
        lk.queue(topics.STATUS, "s1", status)
    with pytest.raises(ValueError, match=r"^topic assignment is not an uplink topic: a drone queues only"):
        lk.queue(topics.ASSIGNMENT, "a1", order())
    with pytest.raises(ValueError, match=r"^DroneStatus is not carried on topic detections \(PoiDetections\)$"):
        lk.queue(topics.DETECTIONS, "d1", status)
    step(lk, clock, 0.0)
    assert lk.pending() == 0 and bus.take() == []
    lk.queue(topics.DETECTIONS, f"{ME}/d0001", report())  # what belongs is queued and sent up
    step(lk, clock, 1.0)
    assert lk.pending("detections") == 1 and up(bus, keys.DETECTIONS) == [report()]


def test_an_order_on_the_wrong_downlink_topic_is_rejected_counted_and_not_acked():
    lk, bus, clock = link()
    wrong = keys.down(bus.ns, ME, keys.COMMAND)
    assert bus.deliver(wrong, order()) == 1  # an assignment on the command topic
    step(lk, clock, 1.0)
    assert bus.rejected == {(wrong, "wrong_topic"): 1}
    assert acks(bus) == [] and lk.next_order() is None
    from_gcs(bus, keys.ASSIGNMENT, order())  # the same order on its own topic is taken
    step(lk, clock, 2.0)
    assert acks(bus) == [("assignment", (f"a0001-{ME}",))] and lk.next_order() == order()
