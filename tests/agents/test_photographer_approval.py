"""A photographer that must have its flights approved (Assignment.approve_plans): it proposes the
whole SCP flight, hovers for the verdict, and sets off as approved, later by the delay, or plans
again round the drones the GCS names (issue 15's strategic deconfliction, the drone's side)."""

from dataclasses import replace

import numpy as np

from agents.core.approval import APPROVAL_LEAD_S, VERDICT_TIMEOUT_S
from agents.core.flight_context import CommGeometry
from agents.core.scp_flight import MAX_REPLANS
from agents.core.stop_and_go import MAX_REPROPOSALS, REPROPOSE_WAIT_S, STOPS_LATE_S_PER_S
from protocol.messages import PlannedPath, PlanVerdict, TrafficEntry
from tests.agents.test_photographer_scp_flow import HOME, ME, Planning, assignment, photographer

AID = "a0001-photographer-1"
BLOCKER = PlannedPath(t0_s=0.0, dt_s=100.0, points_W=((0.0, -10.0, 8.0), (0.0, -10.0, 8.0)))


def answering(*verdicts: str, delay_s: float = 0.0):
    """A GCS that answers the proposals in turn with these verdicts (the last one repeats)."""
    given = list(verdicts)

    def answer(p, t):
        kind = given.pop(0) if len(given) > 1 else given[0]
        plans = (BLOCKER,) if kind == "replan" else ()
        conflicting = ("photographer-2",) if kind != "approved" else ()
        return PlanVerdict(t, ME, p.plan_id, kind, delay_s if kind == "delay" else 0.0, conflicting, plans)

    return answer


def fly(h, timeout_s: float = 200.0) -> list[str]:
    h.order(replace(assignment(), approve_plans=True))
    h.step()
    assert h.run_until(lambda h: h.activity == "idle", timeout_s), f"still {h.activity}"
    return h.phases(AID)


def left_home_at(h) -> float:
    return next(t for t, p in h.track if np.linalg.norm(p - HOME) > 0.05)


def test_without_approval_nothing_is_proposed():
    h = photographer(Planning())
    h.order(assignment())
    h.step()
    assert h.run_until(lambda h: h.activity == "idle", 200.0)
    assert h.proposals == []


def test_an_approved_flight_sets_off_when_proposed_and_is_the_whole_flight():
    h = photographer(Planning())
    h.verdict_for = answering("approved")
    assert fly(h) == ["accepted", "to_cluster", "in_cluster", "returning", "completed"]
    ((t_proposed, p),) = h.proposals
    assert p.assignment_id == AID and p.plan_id == f"{ME}/plan-001"
    assert np.allclose(p.plan.points_W[0], HOME) and np.allclose(p.plan.points_W[-1], HOME)  # out and home
    # (proposed at the time of the tick the plan came back in, one step before the harness records it)
    assert t_proposed - h.dt_s + APPROVAL_LEAD_S - 1e-9 <= p.plan.t0_s <= t_proposed + APPROVAL_LEAD_S
    assert p.plan.t0_s - 1e-9 <= left_home_at(h) <= p.plan.t0_s + 0.2


def test_a_delayed_flight_waits_at_its_start_for_the_delay():
    h = photographer(Planning())
    h.verdict_for = answering("delay", delay_s=3.0)
    assert fly(h)[-1] == "completed"
    ((_t, p),) = h.proposals
    assert p.plan.t0_s + 3.0 - 1e-9 <= left_home_at(h) <= p.plan.t0_s + 3.2


def test_replan_plans_both_again_round_the_named_flights_then_flies_the_approved_one():
    planning = Planning()
    h = photographer(planning)
    h.verdict_for = answering("replan", "approved")
    assert fly(h)[-1] == "completed"
    assert [c[0] for c in planning.calls] == ["head", "onward", "head", "onward"]
    first, second = h.requests[:2], h.requests[2:4]
    assert all(r.keepouts == () for r in first)
    assert all(r.keepouts == (BLOCKER,) for r in second)
    assert second[1].start_t_s > second[0].start_t_s  # the onward plan starts when phase 1 ends
    assert len(h.proposals) == 2


def test_still_in_the_way_after_the_replans_the_pois_go_stop_and_go():
    planning = Planning()
    h = photographer(planning)
    h.verdict_for = answering("replan")
    assert fly(h)[-1] == "completed"  # flown stop-and-go
    scp = [p for _t, p in h.proposals if p.late_s_per_s == 0.0]
    assert len(scp) == MAX_REPLANS + 1
    assert [c[0] for c in planning.calls].count("head") == MAX_REPLANS + 1
    # the stop-and-go route is proposed too, REPROPOSE_WAIT_S apart, then flown unapproved
    route = [(t, p) for t, p in h.proposals if p.late_s_per_s == STOPS_LATE_S_PER_S]
    assert len(route) == MAX_REPROPOSALS + 1 == len(h.proposals) - len(scp)
    gaps = np.diff([t for t, _p in route])
    assert np.all(gaps >= REPROPOSE_WAIT_S) and np.all(gaps <= REPROPOSE_WAIT_S + 0.5)


def test_a_stop_and_go_route_is_proposed_whole_and_flown_once_approved_after_the_delay():
    h = photographer(Planning(), scp=False)
    h.verdict_for = answering("delay", delay_s=4.0)
    assert fly(h)[-1] == "completed"
    ((_t, p),) = h.proposals
    assert p.late_s_per_s == STOPS_LATE_S_PER_S
    assert np.allclose(p.plan.points_W[0], HOME) and np.allclose(p.plan.points_W[-1], HOME)  # out and home
    assert p.plan.t0_s + 4.0 - 1e-9 <= left_home_at(h) <= p.plan.t0_s + 4.4  # (5 cm at 2 m/s^2: 0.22 s)


def test_no_verdict_the_flight_goes_unapproved_after_the_timeout():
    h = photographer(Planning())  # a silent GCS (verdict_for None)
    assert fly(h)[-1] == "completed"
    ((t_proposed, _p),) = h.proposals
    assert left_home_at(h) >= t_proposed + VERDICT_TIMEOUT_S - 1e-9


def beside_the_route(h, on_contract: bool):
    """Traffic: photographer-2 hovering 2 m above the proposed route, 5 s into it (in the way of
    the in-flight give-way, 3 m), keeping to its own contract or not."""

    def traffic(t, pose):
        if not h.proposals:
            return ()
        p = np.asarray(h.proposals[0][1].plan.points_W[20]) + (0.0, 0.0, 2.0)
        return (TrafficEntry("photographer-2", tuple(p), (0.0, 0.0, 0.0), t, on_contract=on_contract),)

    return traffic


def test_on_its_contract_a_route_does_not_stop_for_a_drone_on_its_own_but_does_for_one_off_it():
    kept = photographer(Planning(), scp=False)
    kept.verdict_for = answering("approved")
    kept.traffic = beside_the_route(kept, on_contract=True)
    assert fly(kept)[-1] == "completed"
    assert kept.core.fc.waits == 0 and kept.core.status().on_contract  # resting at its slot: still on it
    off = photographer(Planning(), scp=False)
    off.verdict_for = answering("approved")
    off.traffic = beside_the_route(off, on_contract=False)
    off.order(replace(assignment(), approve_plans=True))
    assert off.run_until(lambda h: h.core.fc.waits >= 1, 60.0)  # gave way to it...
    assert not off.core.status().on_contract  # ...so it has left its contract, and says so
    assert off.run_until(lambda h: h.activity == "idle", 200.0) and off.phases(AID)[-1] == "completed"
    assert off.core.status().on_contract  # home: resting where the GCS enters it


def test_out_of_comm_where_it_starts_nothing_is_asked_and_it_does_not_wait_for_an_answer():
    h = photographer(Planning(), scp=False)
    h.verdict_for = answering("approved")  # (would answer, were it asked)
    h.core.fc.comm = CommGeometry(np.array([500.0, 500.0, 5.0]), 50.0, ())  # the antenna far out of reach
    t0 = h.t
    assert fly(h)[-1] == "completed"
    assert h.proposals == []
    assert left_home_at(h) < t0 + 1.0  # (the route's A* paths; not the verdict's timeout)


def test_off_its_contract_a_route_proposes_the_rest_of_it_at_the_next_viewpoint():
    h = photographer(Planning(), scp=False)
    h.verdict_for = answering("approved")
    h.traffic = beside_the_route(h, on_contract=False)  # it gives way to this one, leaving its contract
    assert fly(h)[-1] == "completed"
    assert h.core.fc.waits >= 1
    (_t1, whole), (t2, rest) = h.proposals[:2]  # the whole route, then the rest of it (and again later:
    # the drone it gave way to stays in the way of the next leg too)
    first_shot = h.shots[0]
    assert t2 > first_shot[0]  # proposed after the first viewpoint's photos...
    assert np.allclose(rest.plan.points_W[0], first_shot[2], atol=0.5)  # ...from that viewpoint
    assert np.allclose(rest.plan.points_W[-1], HOME) and len(rest.plan.points_W) < len(whole.plan.points_W)
