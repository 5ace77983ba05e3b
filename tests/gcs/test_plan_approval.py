"""The GCS answers flight plans: approved, delayed by the smallest clearing delta, or re-plan;
the approved plans are the drones' contracts (gcs/plan_approval.py, through GcsCore and GcsNode)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from gcs.core import GcsCore
from gcs.node import GcsNode
from gcs.records import AssignmentRecord, GcsConfig
from protocol import keys
from protocol.messages import Ack, FlightPlan, PlannedPath, PlanVerdict
from tests.fake_bus import FakeBus
from tests.gcs.test_core import SITE, progress, status


def straight(start, end, t0_s=10.0, n=9) -> PlannedPath:
    pts = np.linspace(np.asarray(start, float), np.asarray(end, float), n)
    return PlannedPath(t0_s=t0_s, dt_s=1.0, points_W=tuple(tuple(map(float, p)) for p in pts))


EAST = straight((-20.0, 0.0, 10.0), (20.0, 0.0, 10.0))  # through the origin at t = 14, 5 m/s
NORTH = straight((0.0, -20.0, 10.0), (0.0, 20.0, 10.0))  # crossing it there at the same moment


def proposal(drone, plan, n=1, assignment="a-1") -> FlightPlan:
    return FlightPlan(t_s=10.0, drone_id=drone, plan_id=f"{drone}/plan-{n}", assignment_id=assignment, plan=plan)


def verdict_of(out) -> PlanVerdict:
    (v,) = [o.msg for o in out if isinstance(o.msg, PlanVerdict)]
    return v


@pytest.fixture
def core():
    return GcsCore(GcsConfig(), SITE)


def test_the_first_plan_is_approved_and_a_crossing_one_delayed_until_it_clears(core):
    out = core.on_flight_plan(proposal("photographer-2", EAST), 10.0)
    assert [type(o.msg) for o in out] == [Ack, PlanVerdict]
    assert out[0].msg.kind == keys.FLIGHT_PLAN and out[0].msg.ids == ("photographer-2/plan-1",)
    assert verdict_of(out).verdict == "approved"
    assert out[1].queue == (keys.PLAN_VERDICT, "photographer-2/plan-1")  # re-sent until acked
    v = verdict_of(core.on_flight_plan(proposal("photographer-1", NORTH), 10.0))
    assert v.verdict == "delay" and v.conflicting == ("photographer-2",) and v.plans == (EAST,)
    # 4.5 m needed at the crossing (R_sep 4 m + 0.5 m) and more with the look-ahead allowance
    assert 4.5 / (2.5 * math.sqrt(2.0)) < v.delay_s < 3.0
    # the delayed plan is now photographer-1's contract, and clear of photographer-2's
    contract = core.approvals.board.approved["photographer-1"]
    assert contract.t0_s == pytest.approx(NORTH.t0_s + v.delay_s) and contract.points_W == NORTH.points_W
    assert core.approvals.board.conflicts("photographer-1", contract, 10.0) == []
    assert core.ledger()["plan_verdicts"] == {"approved": 1, "delay": 1, "replan": 0}
    # the event log names the conflict as proposed: where, when and how near
    (worst,) = [e for e in core.events if e["event"] == "plan_verdict"][-1]["worst"]
    assert worst["other"] == "photographer-2" and worst["t_s"] == 14.0 and worst["distance_m"] == 0.0
    assert worst["p_W"] == [0.0, 0.0, 10.0] and worst["required_m"] >= 4.5


def test_a_resent_proposal_gets_the_same_verdict_and_counts_once(core):
    core.on_flight_plan(proposal("photographer-2", EAST), 10.0)
    first = verdict_of(core.on_flight_plan(proposal("photographer-1", NORTH), 10.0))
    again = verdict_of(core.on_flight_plan(proposal("photographer-1", NORTH), 11.0))
    assert again == first
    assert core.ledger()["plan_verdicts"]["delay"] == 1
    assert sum(e["event"] == "plan_verdict" for e in core.events) == 2


def test_a_drone_parked_on_the_way_means_replan_and_the_proposer_is_held_where_it_waits(core):
    parked = PlannedPath(t0_s=0.0, dt_s=100.0, points_W=((0.0, 0.0, 10.0), (0.0, 0.0, 10.0)))
    core.on_flight_plan(proposal("photographer-2", parked), 10.0)
    v = verdict_of(core.on_flight_plan(proposal("photographer-1", NORTH), 10.0))
    assert v.verdict == "replan" and v.plans == (parked,)
    held = core.approvals.board.approved["photographer-1"]
    assert held.points_W == (NORTH.points_W[0], NORTH.points_W[0])  # hovering where it starts


def test_explorers_plans_count_and_a_finished_assignment_leaves_its_drone_hovering_where_it_is(core):
    core.on_status(replace(status("explorer-1", 10.0, activity="exploring"), plan=EAST), 10.0)
    assert verdict_of(core.on_flight_plan(proposal("photographer-1", NORTH), 10.0)).verdict == "delay"
    core.approvals.withdraw("explorer-1")
    core.assignments["a-2"] = AssignmentRecord("a-2", "photographer-2", [], 9.0, state="active")
    assert (
        verdict_of(core.on_flight_plan(proposal("photographer-2", EAST, assignment="a-2"), 10.0)).verdict == "approved"
    )
    core.on_status(replace(status("photographer-2", 29.0), p_W=(-8.0, -30.0, 6.0)), 29.0)
    core.on_progress(progress("photographer-2", "a-2", "completed", 30.0), 30.0)
    rest = core.approvals.board.approved["photographer-2"]  # at its slot until its next proposal
    assert rest.t0_s == 30.0 and rest.points_W == ((-8.0, -30.0, 6.0), (-8.0, -30.0, 6.0))
    core.on_flight_plan(proposal("photographer-2", EAST, n=2), 31.0)
    empty = FlightPlan(t_s=32.0, drone_id="photographer-2", plan_id="photographer-2/plan-3")
    assert [type(o.msg) for o in core.on_flight_plan(empty, 32.0)] == [Ack]  # a withdrawal: acked only
    assert "photographer-2" not in core.approvals.board.approved


def test_a_photographers_own_newer_word_replaces_its_contract_and_silence_keeps_it(core):
    def says(t, plan, on_contract=True):
        core.on_status(replace(status("photographer-2", t), plan=plan, on_contract=on_contract), t)

    core.on_flight_plan(proposal("photographer-2", EAST), 10.0)
    says(11.0, PlannedPath())  # hovering, no plan
    assert core.approvals.board.approved["photographer-2"] == EAST
    late = replace(EAST, t0_s=12.5)  # re-timed: 2.5 s behind
    says(13.0, late)
    assert core.approvals.board.approved["photographer-2"] == late
    says(13.5, EAST)  # an older word: ignored
    assert core.approvals.board.approved["photographer-2"] == late


def test_a_drone_that_set_off_unapproved_before_its_delay_came_is_entered_as_it_flies(core):
    core.on_flight_plan(proposal("photographer-1", EAST), 10.0)
    assert verdict_of(core.on_flight_plan(proposal("photographer-2", NORTH), 10.0)).verdict == "delay"
    # Its verdict came after its timeout: it flies NORTH from t = 13, before the delayed start
    # we entered, and says it is off any contract.
    early = replace(NORTH, t0_s=13.0)
    core.on_status(replace(status("photographer-2", 13.5), plan=early, on_contract=False), 13.5)
    assert core.approvals.board.approved["photographer-2"] == early
    assert not core.approvals.on_contract("photographer-2", early.points_W[1], 14.0)
    # A status older than a verdict (sent before it came) changes nothing.
    core.on_flight_plan(proposal("photographer-2", replace(NORTH, t0_s=20.5), n=2), 20.0)
    entered = core.approvals.board.approved["photographer-2"]
    core.on_status(replace(status("photographer-2", 19.9), plan=early, on_contract=False), 20.0)
    assert core.approvals.board.approved["photographer-2"] == entered


def test_the_node_answers_on_the_drones_downlink_and_resends_until_acked():
    bus = FakeBus()
    node = GcsNode(bus, GcsCore(GcsConfig(), SITE), out_dir=None)
    bus.deliver(keys.gcs_in(bus.ns, "photographer-2", keys.FLIGHT_PLAN), proposal("photographer-2", EAST))
    node.step(10.0)
    sent = dict(bus.take())
    key = keys.gcs_out(bus.ns, "photographer-2", keys.PLAN_VERDICT)
    assert sent[key].verdict == "approved"
    node.step(12.0)  # not acknowledged: sent again
    assert key in dict(bus.take())


def test_only_checked_entries_are_contracts_and_a_drone_keeps_to_one_only_where_it_says(core):
    a = core.approvals
    core.on_flight_plan(proposal("photographer-2", EAST), 10.0)  # approved: a contract
    assert a.on_contract("photographer-2", (-15.0, 0.0, 10.0), 11.0)  # EAST puts it at x = -15 then
    assert not a.on_contract("photographer-2", (-15.0, 5.0, 10.0), 11.0)  # 5 m off it
    # The same flight told again 0.2 s later (set off a tick late): still the contract.
    on_it = replace(status("photographer-2", 11.0), plan=replace(EAST, t0_s=10.2), on_contract=True)
    core.on_status(on_it, 11.0)
    assert a.on_contract("photographer-2", (-15.0, 0.0, 10.0), 11.0)
    # A flight of its own (re-timed far behind, not checked against anyone): no contract.
    core.on_status(replace(on_it, t_s=12.0, plan=replace(EAST, t0_s=20.0)), 12.0)
    assert not a.on_contract("photographer-2", (-20.0, 0.0, 10.0), 21.0)
    # A rest is one; an explorer's plan, entered as told, is not.
    a.rest("photographer-2", (-8.0, -30.0, 6.0), 30.0)
    assert a.on_contract("photographer-2", (-8.0, -30.0, 6.0), 40.0)
    core.on_status(replace(status("explorer-1", 10.0, activity="exploring"), plan=NORTH), 10.0)
    assert not a.on_contract("explorer-1", (0.0, -20.0, 10.0), 10.0)


def test_traffic_tells_who_keeps_to_a_contract_as_it_says_and_as_the_gcs_finds_it(core):
    core.on_flight_plan(proposal("photographer-2", EAST), 10.0)
    core.on_status(replace(status("photographer-1", 11.0, (-5.0, 0.0, 5.0)), in_air=True), 11.0)

    def entry(p_W, says):
        core.on_status(replace(status("photographer-2", 11.0), p_W=p_W, on_contract=says, in_air=True), 11.0)
        (out,) = [o for o in core.traffic(11.0) if o.drone_id == "photographer-1"]
        (e,) = [e for e in out.msg.others if e.drone_id == "photographer-2"]
        return e.on_contract

    assert entry((-15.0, 0.0, 10.0), says=True)
    assert not entry((-15.0, 0.0, 10.0), says=False)  # it knows it left it (stopped for someone)
    assert not entry((-15.0, 4.0, 10.0), says=True)  # it says so, but is not where the contract puts it
