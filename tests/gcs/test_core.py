"""GcsCore decisions: when to assign, to whom, crediting, failures, mission end."""

import dataclasses

import pytest

from gcs.core import GcsCore
from gcs.records import GcsConfig, Site
from protocol.messages import (
    Ack,
    AssignmentProgress,
    DetectedPoi,
    DroneStatus,
    PhotoPoi,
    PhotoRecord,
    PlannedPath,
    PoiDetections,
)

TEAM = ("explorer-1", "photographer-1", "photographer-2")
SITE = Site(
    antenna_W=(0.0, 0.0, 5.0),
    d_comm_m=15.0,
    homes_W={"photographer-1": (-5.0, 0.0, 5.0), "photographer-2": (5.0, 0.0, 5.0)},
    team=TEAM,
)


def status(drone, t, p=(0.0, 0.0, 5.0), activity="idle", coverage_done=False, pending=0):
    role = drone.split("-")[0]
    return DroneStatus(
        t_s=t,
        drone_id=drone,
        role=role,
        p_W=p,
        v_W=(0, 0, 0),
        yaw_rad=0.0,
        activity=activity,
        coverage_done=coverage_done,
        outbox_pending=pending,
        in_air=activity != "landed",
    )


def detections(t, *pois, drone="explorer-1", seen_s=None):
    return PoiDetections(
        t_s=t,
        drone_id=drone,
        report_id=f"{drone}/d{int(t)}",
        pois=tuple(DetectedPoi(pid, p, (1.0, 0.0, 0.0), t if seen_s is None else seen_s) for pid, p in pois),
    )


def photo(drone, pid_q, t, photo_id):
    return PhotoRecord(
        t_s=t,
        drone_id=drone,
        photo_id=photo_id,
        p_W=(0, 0, 5),
        v_W=(0, 0, 0),
        q_BW=(1, 0, 0, 0),
        pois=tuple(PhotoPoi(pid, q, 1.0, 1.0, q, 7.0) for pid, q in pid_q),
    )


def progress(drone, aid, phase, t, captured=()):
    return AssignmentProgress(
        t_s=t, drone_id=drone, report_id=f"{aid}/{phase}", assignment_id=aid, phase=phase, pois_captured=tuple(captured)
    )


def make_core(**cfg):
    cfg.setdefault("batch_settle_s", 0.0)  # most tests assign at the instant of the report
    core = GcsCore(GcsConfig(cluster_size=3, **cfg), SITE)
    core.on_status(status("photographer-1", 0.0, (-5.0, 0.0, 5.0)), 0.0)
    core.on_status(status("photographer-2", 0.0, (5.0, 0.0, 5.0)), 0.0)
    core.on_status(status("explorer-1", 0.0, activity="exploring"), 0.0)
    return core


def test_waits_for_a_full_cluster_then_assigns_the_nearest_photographer():
    core = make_core()
    acks = core.on_detections(detections(1.0, ("poi-000", (20.0, 0, 5)), ("poi-001", (21.0, 0, 5))), 1.0)
    assert [a.msg.ids for a in acks] == [("explorer-1/d1",)]
    assert core.tick(1.0) == []  # 2 pending < N_C = 3 while exploring
    core.on_detections(detections(2.0, ("poi-002", (22.0, 0, 5))), 2.0)
    out = core.tick(2.0)
    assert len(out) == 1
    a = out[0]
    assert a.drone_id == "photographer-2"  # at x = 5, nearer the cluster at x = 20..22
    assert a.queue == ("assignment", a.msg.assignment_id)
    assert [p.poi_id for p in a.msg.pois] == ["poi-000", "poi-001", "poi-002"]  # TSP from x = 5
    assert a.msg.home_W == (5.0, 0.0, 5.0)
    assert core.tick(2.5) == []  # nothing left pending


def test_out_of_comm_or_busy_photographers_are_not_available():
    core = make_core()
    core.on_status(status("photographer-2", 0.0, (5.0, 0.0, 5.0), activity="to_cluster"), 0.0)
    core.on_detections(
        detections(10.0, ("poi-000", (20.0, 0, 5)), ("poi-001", (21.0, 0, 5)), ("poi-002", (22.0, 0, 5))), 10.0
    )
    # photographer-1 was last heard at t = 0: out of comm at t = 10 (timeout 3 s).
    assert core.tick(10.0) == []
    core.on_status(status("photographer-1", 10.0, (-5.0, 0.0, 5.0)), 10.0)
    out = core.tick(10.0)
    assert [o.drone_id for o in out] == ["photographer-1"]


def test_partial_cluster_goes_out_once_exploration_is_done():
    core = make_core()
    core.on_detections(detections(1.0, ("poi-000", (20.0, 0, 5))), 1.0)
    assert core.tick(1.0) == []
    core.on_status(status("explorer-1", 2.0, activity="returning", coverage_done=True, pending=1), 2.0)
    assert core.tick(2.0) == []  # its outbox still holds reports
    core.on_status(status("explorer-1", 3.0, activity="returning", coverage_done=True, pending=0), 3.0)
    core.on_status(status("photographer-1", 3.0, (-5.0, 0.0, 5.0)), 3.0)
    core.on_status(status("photographer-2", 3.0, (5.0, 0.0, 5.0)), 3.0)
    assert len(core.tick(3.0)) == 1


def test_best_delivered_quality_is_credited_and_photos_are_acked():
    core = make_core()
    core.on_detections(detections(1.0, ("poi-000", (20.0, 0, 5))), 1.0)
    acks = core.on_photo(photo("photographer-1", [("poi-000", 0.6)], 5.0, "photographer-1/p0001"), 6.0)
    assert acks[0].msg.kind == "photo" and acks[0].msg.ids == ("photographer-1/p0001",)
    core.on_photo(photo("photographer-1", [("poi-000", 0.9)], 7.0, "photographer-1/p0002"), 8.0)
    core.on_photo(photo("photographer-1", [("poi-000", 0.4)], 9.0, "photographer-1/p0003"), 10.0)
    rec = core.pois["poi-000"]
    assert rec.best_q == 0.9 and rec.credited_s == 6.0 and rec.state == "credited"
    assert core.quality_sum() == pytest.approx(0.9)
    # A POI no explorer reported still counts when photographed.
    core.on_photo(photo("photographer-1", [("poi-009", 0.5)], 11.0, "photographer-1/p0004"), 11.0)
    assert core.pois["poi-009"].best_q == 0.5 and core.pois["poi-009"].state == "photographed"
    # Its report comes later: now it can be sent out (0.5 is below GOOD_PHOTO_Q), its photo is kept.
    core.on_detections(detections(12.0, ("poi-009", (30.0, 0, 5))), 12.0)
    assert core.pois["poi-009"].state == "pending" and core.pois["poi-009"].best_q == 0.5


def test_a_report_after_a_good_photo_still_registers_the_poi_and_its_side():
    core = make_core()
    core.on_photo(photo("photographer-1", [("poi-007", 0.9)], 3.0, "photographer-1/p0001"), 3.0)
    assert core.pois["poi-007"].state == "credited" and core.pois["poi-007"].reported_by == "photographer-1"
    core.on_detections(detections(4.0, ("poi-007", (30.0, 0, 5)), seen_s=2.0), 4.0)
    rec = core.pois["poi-007"]
    assert rec.reported_by == "explorer-1" and rec.n_W == (1.0, 0.0, 0.0) and rec.p_W == (30.0, 0, 5)
    assert rec.state == "credited" and rec.best_q == 0.9 and rec.photos == ["photographer-1/p0001"]
    assert rec.detected_s == 2.0
    assert [e["poi_id"] for e in core.events if e["event"] == "poi_detected"] == ["poi-007"]


def test_a_poor_photo_counts_but_the_poi_goes_out_again():
    core = make_core()
    core.on_detections(detections(1.0, ("poi-000", (20.0, 0, 5))), 1.0)
    core.on_photo(photo("photographer-1", [("poi-000", 0.37)], 5.0, "photographer-1/p0001"), 5.0)
    rec = core.pois["poi-000"]
    assert rec.best_q == 0.37 and rec.state == "pending" and core.quality_sum() == pytest.approx(0.37)
    core.on_photo(photo("photographer-1", [("poi-000", 0.9)], 6.0, "photographer-1/p0002"), 6.0)
    assert rec.state == "credited" and rec.best_q == 0.9


def test_unacknowledged_assignment_fails_and_its_pois_return_to_pending():
    core = make_core(ack_timeout_s=30.0)
    core.on_detections(detections(1.0, *[(f"poi-00{i}", (20.0 + i, 0, 5)) for i in range(3)]), 1.0)
    out = core.tick(1.0)
    aid = out[0].msg.assignment_id
    core.tick(40.0)
    assert core.assignments[aid].state == "failed"
    assert all(core.pois[f"poi-00{i}"].state == "pending" for i in range(3))


def test_completion_releases_uncaptured_pois_and_keeps_captured_ones():
    core = make_core()
    core.on_detections(detections(1.0, *[(f"poi-00{i}", (20.0 + i, 0, 5)) for i in range(3)]), 1.0)
    a = core.tick(1.0)[0].msg
    core.on_drone_ack(Ack(t_s=1.5, drone_id=a.drone_id, kind="assignment", ids=(a.assignment_id,)), 1.5)
    assert core.assignments[a.assignment_id].state == "active"
    acks = core.on_progress(progress(a.drone_id, a.assignment_id, "completed", 50.0, captured=["poi-000"]), 50.0)
    assert acks[0].msg.kind == "progress"
    assert core.pois["poi-000"].state == "assigned"  # its photo is on the way
    assert core.pois["poi-001"].state == "pending" and core.pois["poi-002"].state == "pending"


def test_mission_ends_after_everything_is_credited_and_everyone_landed():
    core = make_core()
    core.on_detections(detections(1.0, ("poi-000", (20.0, 0, 5))), 1.0)
    core.on_photo(photo("photographer-1", [("poi-000", 0.9)], 5.0, "photographer-1/p0001"), 5.0)
    core.on_progress(progress("explorer-1", "explorer-1-coverage", "completed", 6.0), 6.0)
    core.on_status(status("explorer-1", 6.0, activity="landed", coverage_done=True), 6.0)
    core.on_status(status("photographer-1", 6.0), 6.0)
    core.on_status(status("photographer-2", 6.0), 6.0)
    out = core.tick(6.0)
    assert core.state == "ending"
    assert sorted(o.drone_id for o in out) == sorted(TEAM) and all(o.msg.command == "land" for o in out)
    core.tick(7.0)
    assert core.state == "ending"  # photographers still in the air
    for d in ("photographer-1", "photographer-2"):
        core.on_status(status(d, 8.0, activity="landed"), 8.0)
    core.tick(8.0)
    assert core.state == "ended"
    ledger = core.ledger()
    assert ledger["first_detection_s"] == 1.0 and ledger["last_return_s"] == 6.0


def test_an_earlier_sighting_reported_later_starts_the_scoring_clock():
    core = make_core()
    core.on_detections(detections(50.0, ("poi-000", (20.0, 0, 5))), 50.0)
    # A second explorer saw it at t = 12 s but only now comes into comm: one POI, seen at 12 s.
    core.on_detections(detections(52.0, ("poi-000", (20.0, 0, 5)), drone="explorer-2", seen_s=12.0), 52.0)
    core.on_detections(detections(53.0, ("poi-000", (20.0, 0, 5)), drone="explorer-1", seen_s=30.0), 53.0)
    assert len(core.pois) == 1 and core.pois["poi-000"].reported_by == "explorer-1"
    assert core.ledger()["first_detection_s"] == 12.0
    assert sum(e["event"] == "poi_detected" for e in core.events) == 1


def test_mission_timeout_winds_up():
    core = make_core(mission_timeout_s=100.0)
    core.tick(101.0)
    assert core.state == "ending" and core.end_reason == "mission timeout"


def test_work_time_by_phase_from_progress_reports():
    core = make_core()
    core.on_detections(detections(1.0, *[(f"poi-00{i}", (20.0 + i, 0, 5)) for i in range(3)]), 1.0)
    a = core.tick(1.0)[0].msg
    for phase, t in (
        ("accepted", 2.0),
        ("to_cluster", 2.0),
        ("in_cluster", 12.0),
        ("returning", 40.0),
        ("completed", 55.0),
    ):
        core.on_progress(progress(a.drone_id, a.assignment_id, phase, t), t)
    core.on_progress(progress(a.drone_id, a.assignment_id, "in_cluster", 12.0), 60.0)  # a re-sent copy
    assert core.work_by_phase(a.drone_id) == {"to_cluster": 10.0, "in_cluster": 28.0, "returning": 15.0}
    for phase, t in (("exploring", 3.0), ("returning", 100.0)):
        core.on_progress(progress("explorer-1", "explorer-1-coverage", phase, t), t)
    assert core.work_by_phase("explorer-1", end_s=110.0) == {"exploring": 97.0, "returning": 10.0}
    assert core.drones["explorer-1"].returned_s is None
    core.on_progress(progress("explorer-1", "explorer-1-coverage", "completed", 108.0), 108.0)
    assert core.drones["explorer-1"].returned_s == 108.0
    assert core.ledger()["last_return_s"] == 108.0
    kinds = [e["event"] for e in core.events]
    assert kinds.count("assigned") == 1 and kinds.count("phase") == 8 and kinds.count("poi_detected") == 3


def test_credit_history_records_each_improvement():
    core = make_core()
    for q, t in ((0.5, 5.0), (0.4, 6.0), (0.8, 7.0)):
        core.on_photo(photo("photographer-1", [("poi-000", q)], t, f"photographer-1/p{int(t)}"), t)
    assert core.pois["poi-000"].history == [(5.0, 0.5), (7.0, 0.8)]


def test_no_cluster_next_to_one_being_worked_on():
    core = make_core()
    core.on_detections(detections(1.0, *[(f"poi-00{i}", (20.0 + i, 0, 5)) for i in range(3)]), 1.0)
    first = core.tick(1.0)
    assert len(first) == 1
    # Three more POIs, 5 m from the first cluster: photographer-1 is free but must wait.
    core.on_detections(detections(2.0, *[(f"poi-01{i}", (25.0 + i, 3.0, 5)) for i in range(3)]), 2.0)
    assert core.tick(2.0) == []
    # Far away ones go out at once.
    core.on_detections(detections(3.0, *[(f"poi-02{i}", (-60.0 - i, 0, 5)) for i in range(3)]), 3.0)
    out = core.tick(3.0)
    assert len(out) == 1 and [p.poi_id for p in out[0].msg.pois][0].startswith("poi-02")


def test_a_poi_next_to_one_being_worked_on_holds_back_only_itself():
    core = make_core()
    core.on_detections(detections(1.0, *[(f"poi-00{i}", (20.0 + i, 0, 5)) for i in range(3)]), 1.0)
    assert len(core.tick(1.0)) == 1
    # poi-010 is 5 m from the cluster being worked on, poi-011 5 m from poi-010, the other two far
    # off. Before, poi-010 and poi-011 made one cluster, which waited whole; now only poi-010 waits.
    core.on_detections(
        detections(
            2.0,
            ("poi-010", (25.0, 3.0, 5)),
            ("poi-011", (30.0, 3.0, 5)),
            ("poi-012", (-40.0, 0, 5)),
            ("poi-013", (-42.0, 0, 5)),
        ),
        2.0,
    )
    out = core.tick(2.0)
    assert len(out) == 1
    assert sorted(p.poi_id for p in out[0].msg.pois) == ["poi-011", "poi-012", "poi-013"]
    assert core.pois["poi-010"].state == "pending"


def test_two_halves_of_a_batch_too_close_to_work_at_once_go_out_as_one():
    # Four POIs on one face, two pairs 6 m apart: clusters of N_C = 3 split them 2 + 2, and the
    # second half would wait for the first (7 m exclusion). One cluster of 4 goes out instead.
    core = make_core(max_cluster_size=4)
    core.on_detections(detections(1.0, *[(f"poi-00{i}", (20.0 + x, 0, 5)) for i, x in enumerate((0, 3, 9, 12))]), 1.0)
    out = core.tick(1.0)
    assert [sorted(p.poi_id for p in o.msg.pois) for o in out] == [["poi-000", "poi-001", "poi-002", "poi-003"]]


def test_a_lone_poi_goes_out_after_waiting_long_enough():
    core = make_core(max_wait_s=30.0)
    core.on_detections(detections(1.0, ("poi-000", (20.0, 0, 5))), 1.0)
    assert core.tick(20.0) == []  # exploring, 1 < N_C, waited 19 s
    for d, x in (("photographer-1", -5.0), ("photographer-2", 5.0)):
        core.on_status(status(d, 32.0, (x, 0.0, 5.0)), 32.0)
    core.on_status(status("explorer-1", 32.0, activity="exploring"), 32.0)
    out = core.tick(32.0)
    assert len(out) == 1 and [p.poi_id for p in out[0].msg.pois] == ["poi-000"]


def test_a_batch_goes_out_whole_to_every_free_photographer():
    core = make_core()
    # Four POIs in two places: one cluster of three and one of one, for two free photographers.
    core.on_detections(
        detections(1.0, *[(f"poi-00{i}", (20.0 + i, 0, 5)) for i in range(3)], ("poi-009", (-40.0, 0, 5))), 1.0
    )
    out = core.tick(1.0)
    assert sorted(len(o.msg.pois) for o in out) == [1, 3]
    assert {o.drone_id for o in out} == {"photographer-1", "photographer-2"}


def test_a_big_batch_is_shared_one_trip_per_photographer():
    # 7 POIs at once, 2 photographers: clusters of N_C = 3 would need three trips (3 + 3 + 1);
    # an even share, ceil(7 / 2) = 4 (within max_cluster_size 4), needs two.
    core = make_core(max_cluster_size=4)
    pois = [(f"poi-{i:03d}", (20.0 + 2 * i if i < 4 else -20.0 - 2 * i, 0.0, 5.0)) for i in range(7)]
    core.on_detections(detections(1.0, *pois), 1.0)
    out = core.tick(1.0)
    assert sorted(len(o.msg.pois) for o in out) == [3, 4]
    by_drone = {o.drone_id: {p.poi_id for p in o.msg.pois} for o in out}
    assert by_drone["photographer-2"] == {"poi-000", "poi-001", "poi-002", "poi-003"}  # the x > 0 group
    # With the cap at N_C, the same batch cannot go out in one trip each.
    core = make_core(max_cluster_size=3)
    core.on_detections(detections(1.0, *pois), 1.0)
    assert sum(len(o.msg.pois) for o in core.tick(1.0)) < 7


def hear_photographers(core, t):
    core.on_status(status("photographer-1", t, (-5.0, 0.0, 5.0)), t)
    core.on_status(status("photographer-2", t, (5.0, 0.0, 5.0)), t)


def test_a_burst_of_reports_is_clustered_whole():
    # Five POIs reported at t = 1 (four at x = 20..23, one at x = -19) and two more near the lone one
    # at t = 2. Clustered at once, the five would go out as 3 now and 2 later (x = 23 is too near the
    # first three to fly at the same time); after the burst settles the seven go out as 4 + 3 (an
    # even share per photographer), every POI in one trip.
    core = make_core(batch_settle_s=1.5, batch_settle_max_s=4.0, max_cluster_size=4)
    first = [(f"poi-00{i}", (20.0 + i, 0.0, 5.0)) for i in range(4)] + [("poi-004", (-19.0, 0.0, 5.0))]
    core.on_detections(detections(1.0, *first), 1.0)
    assert core.tick(1.0) == [] and core.tick(2.0) == []  # more may be coming
    core.on_detections(detections(2.0, ("poi-005", (-20.0, 0.0, 5.0)), ("poi-006", (-21.0, 0.0, 5.0))), 2.0)
    assert core.tick(3.0) == []  # 1 s after the newest
    hear_photographers(core, 3.5)
    out = core.tick(3.5)
    assert sorted(len(o.msg.pois) for o in out) == [3, 4]


def test_a_long_stream_of_reports_holds_no_poi_back_for_more_than_the_limit():
    core = make_core(batch_settle_s=1.5, batch_settle_max_s=4.0)
    for k in range(6):  # a new far-apart POI every second
        core.on_detections(detections(1.0 + k, (f"poi-00{k}", (20.0 + 10 * k, 0.0, 5.0))), 1.0 + k)
        hear_photographers(core, 1.0 + k)
        out = core.tick(1.0 + k)
        if out:
            break
    assert 1.0 + k <= 5.0 and out  # went out by 4 s after the first, though reports kept coming


def test_traffic_relays_the_others_plans_even_from_out_of_comm():
    core = make_core()
    plan = PlannedPath(t0_s=1.0, dt_s=0.5, points_W=((5.0, 0.0, 5.0), (6.0, 0.0, 5.0)))
    s = status("photographer-2", 1.0, (5.0, 0.0, 5.0), activity="to_cluster")
    core.on_status(dataclasses.replace(s, plan=plan, giving_way_to=("photographer-1",)), 1.0)
    core.on_status(status("photographer-1", 1.0, (-5.0, 0.0, 5.0)), 1.0)
    core.on_status(status("explorer-1", 1.0, activity="exploring"), 1.0)

    def heard_by(drone, now):
        return {e.drone_id: e for o in core.traffic(now) if o.drone_id == drone for e in o.msg.others}

    others = heard_by("photographer-1", 1.0)
    assert set(others) == {"photographer-2", "explorer-1"} and others["photographer-2"].plan == plan
    assert others["photographer-2"].giving_way_to == ("photographer-1",) and others["explorer-1"].giving_way_to == ()
    # Later photographer-2 and the explorer have gone quiet (out of comm); photographer-1 still
    # hears of photographer-2's plan, as last heard, but nothing of the explorer (no plan).
    later = 1.0 + core.cfg.comm_timeout_s + 1.0
    core.on_status(status("photographer-1", later, (-5.0, 0.0, 5.0)), later)
    others = heard_by("photographer-1", later)
    assert set(others) == {"photographer-2"} and others["photographer-2"].plan == plan
    assert others["photographer-2"].t_s == 1.0
    assert "photographer-2" not in {o.drone_id for o in core.traffic(later)}  # nothing sent to a drone out of comm
