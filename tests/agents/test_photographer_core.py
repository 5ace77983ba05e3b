"""PhotographerCore driven by hand-made events, the way tests/gcs/test_core.py drives the GCS:
every phase transition and what the status and the reports say on the way, orders read only
between assignments, the land order (also the GCS's at its mission timeout), plan requests as
futures (the core never waits for one), and giving way on a stop-and-go leg."""

from __future__ import annotations

import numpy as np

from agents.core.actions import FlyLeg, Report, RequestPlan
from agents.core.photographer import Phase
from agents.planners.scp import ScpPlan, ScpStatus
from protocol.messages import Command, TrafficEntry
from tests.agents.test_photographer_scp_flow import HOME, OTHER, VIEWS, Planning, assignment
from tests.agents.test_photographer_scp_flow import photographer as scp_photographer

AID = "a0001-photographer-1"


def land(command_id: str = "c0001") -> Command:
    return Command(t_s=0.0, drone_id="photographer-1", command_id=command_id, command="land")


def test_take_off_goes_to_the_slot_then_idles_and_reports_the_take_off_time():
    h = scp_photographer(Planning())
    assert h.activities == ["taking_off", "idle"]
    (takeoff,) = h.reports
    assert (takeoff.assignment_id, takeoff.phase, takeoff.t_s) == ("photographer-1-flight", "takeoff", 0.0)


def test_every_phase_of_an_scp_assignment_in_order_then_idle():
    h = scp_photographer(Planning())
    h.activities.clear()
    h.order(assignment())
    h.step()
    assert h.core.phase is Phase.PLANNING and h.core.status().assignment_id == AID
    assert h.run_until(lambda h: h.activity == "idle", 200.0)
    assert h.activities == ["planning", "to_cluster", "in_cluster", "returning", "idle"]
    # one report per change of the reported phase, each with the POIs captured by then
    reports = [r for r in h.reports if r.assignment_id == AID]
    assert [r.phase for r in reports] == ["accepted", "to_cluster", "in_cluster", "returning", "completed"]
    assert reports[1].captured == () and reports[-1].captured == ("poi-000", "poi-001", "poi-002")
    assert reports[-1].compute_s >= 0.2  # the two plans' 0.1 s each, and the viewpoints
    # the sim time it hovered for its two plans (0.5 s each here), to a tick
    assert abs(reports[-1].planning_s - 2 * h.plan_delay_s) <= 2 * h.dt_s
    assert h.core.status().plan.points_W == () and h.core.status().assignment_id == ""


def test_a_plan_request_is_a_future_the_core_hovers_and_keeps_ticking_meanwhile():
    h = scp_photographer(Planning())
    h.plan_delay_s = 3.0  # a slow planner
    h.order(assignment())
    h.step()
    (first,) = h.requests
    where = h.pose.p_W.copy()
    h.run_for(2.5)  # 50 ticks without an answer
    assert h.core.phase is Phase.PLANNING and len(h.requests) == 1
    assert np.linalg.norm(h.pose.p_W - where) < 1e-9  # hovering where it was asked
    h.core.on_plan(first.request_id + 100, ScpPlan(ScpStatus.CONVERGED, "not asked for"))
    h.step()
    assert h.core.phase is Phase.PLANNING  # an answer to no request of ours is ignored
    assert h.run_until(lambda h: len(h.requests) == 2, 1.0)  # the real answer: phase 1, then onward
    assert h.requests[1].kind == "onward" and np.allclose(h.requests[1].start_W, VIEWS["poi-000"])


def test_orders_wait_for_the_end_of_the_assignment_a_land_order_then_lands():
    # The GCS's mission timeout sends `land` while the photographer is still on its cluster.
    h = scp_photographer(Planning())
    h.order(assignment())
    h.step()
    assert h.run_until(lambda h: h.activity == "in_cluster", 60.0)
    h.order(land())
    h.step()
    assert h.activity == "in_cluster"  # not dropped, not obeyed mid-cluster
    assert h.run_until(lambda h: h.activity == "landing", 200.0)
    assert [r.phase for r in h.reports if r.assignment_id == AID][-1] == "completed"
    assert np.linalg.norm(h.pose.p_W[:2] - HOME[:2]) < 1e-6  # landed at its slot
    assert h.run_until(lambda h: h.activity == "landed", 5.0)
    h.run_for(1.0)
    assert h.activity == "landed"


def test_a_land_order_while_idle_lands_at_once_and_unknown_orders_are_dropped():
    h = scp_photographer(Planning())
    h.order("not an order")  # e.g. from a newer GCS: logged and dropped
    h.step()
    assert h.activity == "idle"
    h.order(land("c0002"))
    h.step()
    assert h.activity == "landing"
    assert h.run_until(lambda h: h.activity == "landed", 5.0)


def test_a_failed_first_plan_falls_back_to_stop_and_go_for_the_whole_cluster():
    planning = Planning()
    h = scp_photographer(planning)
    h.plan_for = lambda req: ScpPlan(ScpStatus.INFEASIBLE, "to_cluster: diverged")
    h.order(assignment())
    h.step()
    assert h.run_until(lambda h: h.activity == "idle", 300.0)
    assert [r.kind for r in h.requests] == ["cluster"]
    assert h.core.photos.shows("poi-002") and h.reports[-1].phase == "completed"
    assert h.reports[-1].captured == ("poi-000", "poi-001", "poi-002")


def test_stop_and_go_gives_way_to_a_hovering_drone_on_its_leg_and_goes_on_once_it_leaves():
    h = scp_photographer(Planning(), scp=False)
    block = {"until": None}
    mid = (HOME + VIEWS["poi-000"]) / 2

    def traffic(t, pose):
        if block["until"] is None or t < block["until"]:
            return (TrafficEntry(drone_id=OTHER, p_W=tuple(mid), v_W=(0.0, 0.0, 0.0), t_s=t),)
        return ()

    h.traffic = traffic
    h.order(assignment())
    h.step()
    assert h.run_until(lambda h: h.core.status().giving_way_to == (OTHER,), 5.0)
    start = h.t
    h.run_for(4.0)
    assert h.core.status().giving_way_to == (OTHER,)
    assert np.linalg.norm(h.pose.p_W - HOME) < 1e-6  # hovering at the slot, the leg not begun
    block["until"] = h.t
    assert h.run_until(lambda h: h.core.status().giving_way_to == (), 1.0)
    assert h.core.fc.waits == 1 and h.core.fc.detours == 0 and h.t - start < 6.0
    assert h.run_until(lambda h: h.activity == "idle", 300.0)
    assert h.reports[-1].captured == ("poi-000", "poi-001", "poi-002")


def test_the_actions_are_only_asked_for_never_carried_out_by_the_core():
    h = scp_photographer(Planning())
    actions = []
    real = h.core.tick
    h.core.tick = lambda now, pose: (a := real(now, pose), actions.extend(a))[0]
    h.order(assignment())
    h.run_for(1.0)
    kinds = {type(a) for a in actions}
    assert RequestPlan in kinds and Report in kinds and FlyLeg in kinds


def test_every_phase_of_both_cores_is_an_activity_the_status_may_carry():
    # A status whose activity the GCS does not know is rejected on decode: the drone would vanish
    # from the traffic while in that phase.
    from agents.core.explorer import Phase as ExplorerPhase
    from protocol.vocabulary import ACTIVITIES

    assert {p.value for p in Phase} <= set(ACTIVITIES)
    assert {p.value for p in ExplorerPhase} <= set(ACTIVITIES)
