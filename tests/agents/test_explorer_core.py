"""ExplorerCore decisions, driven by hand-made events and a hand-moved clock (the shared
CoreHarness, as tests/gcs/test_core.py drives the GCS): its phases in order and what it reports
and tells in its status, giving way on a ring, the GCS's land order (its mission timeout),
orders that are not for it, and paths that cannot be planned."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from agents.core.actions import Controls
from agents.core.explorer import CRUISE_M_S, ExplorerCore, Phase, Stage, explorer_core
from agents.core.flight_context import CommGeometry, FlightContext
from agents.planners.astar import PathPlanner
from agents.planners.coverage import CoverageLayer
from gcs.core import GcsConfig, GcsCore, Site
from protocol.geometry import OrientedBox
from protocol.home_slots import home_slots
from protocol.messages import NO_PLAN, AssignedPoi, Assignment, Command, DroneStatus, TrafficEntry
from protocol.scenario import load_scenario
from tests.agents.core_harness import DT_S, CoreHarness

SMALL = load_scenario(str(Path(__file__).parents[2] / "deploy" / "scenarios" / "small.json"))
TEAM = tuple(d.drone_id for d in SMALL.drones)
ME = "explorer-1"
HOME = np.asarray(home_slots(SMALL, TEAM)[ME])
TAKEOFF_ALT_M = 3.0  # [m] where the driver's take-off leaves it
# A hand-made coverage on open ground: one straight 200 m "ring" at 10 m altitude, home at the start.
LINE = np.array([[x, 0.0, 10.0] for x in np.arange(0.0, 202.0, 2.0)])
LINE_HOME = np.array([0.0, -20.0, 5.0])
BLOCKER = "photographer-1"


def land(t_s: float, drone: str = ME) -> Command:
    return Command(t_s=t_s, drone_id=drone, command_id=f"c-{drone}/land", command="land")


def small() -> tuple[ExplorerCore, CoreHarness]:
    core = explorer_core(ME, TEAM, SMALL)
    start = np.array(SMALL.drone(ME).start_W, float)
    start[2] = TAKEOFF_ALT_M
    return core, CoreHarness(core, start)


def line(boxes=(), home_W=LINE_HOME, start_W=(0.0, -20.0, 5.0)) -> tuple[ExplorerCore, CoreHarness]:
    planner = PathPlanner(list(boxes), np.array([-20.0, -40.0, 0.0]), np.array([220.0, 40.0, 30.0]), 1.0, 2.0)
    fc = FlightContext(ME, (ME, BLOCKER), Controls(), planner, CommGeometry(np.zeros(3), 1e6, ()))
    core = ExplorerCore(fc, [CoverageLayer(LINE, np.zeros(len(LINE)))], home_W)
    return core, CoreHarness(core, start_W)


def hovering_at(p_W, until_s: float):
    """The GCS's traffic: BLOCKER hovering at p_W, heard at every instant until `until_s`."""
    entry = lambda t: TrafficEntry(BLOCKER, tuple(float(x) for x in p_W), (0.0, 0.0, 0.0), t)  # noqa: E731
    return lambda t, pose: (entry(t),) if t < until_s else ()


def completed(h: CoreHarness) -> bool:
    return "completed" in h.phases()


def sectors_visited(points: np.ndarray, n: int = 36) -> set[int]:
    bearings = np.arctan2(points[:, 1], points[:, 0])
    return {int((b + math.pi) / (2 * math.pi) * n) % n for b in bearings}


def positions(h: CoreHarness) -> np.ndarray:
    return np.array([p for _t, p in h.track])


# ---- the phases ------------------------------------------------------------------------------
def test_it_goes_through_every_phase_in_order_reporting_each_and_telling_it_in_its_status():
    core, h = small()
    assert core.status().activity == "taking_off" and core.phase is Phase.TAKING_OFF
    h.start(took_off_at_s=-4.0)
    seen = []  # (activity, coverage_done, stage) at each change
    while not completed(h):
        assert h.t < 120.0, f"not landed after 120 s: {core.status()}"
        st = core.status()
        if not seen or seen[-1] != (st.activity, st.coverage_done, core.stage):
            seen.append((st.activity, st.coverage_done, core.stage))
        h.step()
    assert seen == [
        ("exploring", False, Stage.TO_RING),
        ("exploring", False, Stage.ON_RUN),
        ("returning", True, Stage.GOING_HOME),
        # (settling over the slot takes no time: this vehicle is exactly on its setpoint)
        ("landing", True, Stage.NONE),
    ]
    assert h.activities == ["exploring", "returning", "landing", "landed"]
    # Reports: the take-off as the driver timed it, the coverage phases as they began.
    r = h.reports
    assert [(x.assignment_id, x.phase) for x in r] == [
        (f"{ME}-flight", "takeoff"),
        (f"{ME}-coverage", "exploring"),
        (f"{ME}-coverage", "returning"),
        (f"{ME}-coverage", "completed"),
    ]
    assert r[0].t_s == -4.0 and r[1].t_s == 0.0
    # landed straight below its slot, after settling over it; nothing published any more
    assert np.allclose(h.pose.p_W, [HOME[0], HOME[1], 0.0])
    st = core.status()
    assert (st.activity, st.coverage_done, st.plan, st.giving_way_to, st.assignment_id) == (
        "landed",
        True,
        NO_PLAN,
        (),
        "",
    )
    assert h.published[-1][1] is NO_PLAN


def test_its_flight_rounds_the_block_at_ring_speed_and_tells_the_others_its_plan():
    core, h = small()
    h.start()
    on_ring_plans = []
    while not completed(h):
        assert h.t < 120.0
        if core.stage is Stage.ON_RUN:
            on_ring_plans.append(core.status().plan)
        h.step()
    assert sectors_visited(positions(h)) == set(range(36))
    assert max(v for _t, v in h.speeds) == pytest.approx(CRUISE_M_S, abs=1e-6)
    # On the ring its status tells the ring as its plan: the published one, ending where the ring ends.
    assert on_ring_plans and all(p.points_W for p in on_ring_plans)
    assert np.allclose(on_ring_plans[-1].points_W[-1], core.layers[-1].points_W[-1])


# ---- giving way on a ring ---------------------------------------------------------------------
def fly_line(traffic) -> tuple[ExplorerCore, CoreHarness, list[tuple[float, tuple]]]:
    core, h = line()
    h.traffic = traffic
    h.start()
    waiting = []  # (t, whom its status says it waits for)
    while not completed(h):
        assert h.t < 200.0, f"not landed after 200 s: {core.status()}"
        if core.status().giving_way_to:
            waiting.append((h.t, core.status().giving_way_to))
        h.step()
    return core, h, waiting


def test_on_a_ring_it_stops_short_of_a_drone_in_the_way_waits_and_goes_on_once_it_left():
    blocker, gone_s = np.array([80.0, 0.0, 10.0]), 9.0
    core, h, waiting = fly_line(hovering_at(blocker, gone_s))
    ring = [(t, p) for t, p in h.track if abs(p[2] - 10.0) < 1e-6 and abs(p[1]) < 1e-6]
    # It stopped well short of it, hovered (telling whom for) until it had gone, then flew on.
    assert min(np.linalg.norm(p - blocker) for t, p in ring if t < gone_s) > 2 * 3.0
    assert waiting and {w for _t, w in waiting} == {(BLOCKER,)}
    assert waiting[-1][0] == pytest.approx(gone_s, abs=0.6)
    assert core.fc.waits == 1 and core.fc.detours == 0
    xs = [p[0] for _t, p in ring]
    assert all(b >= a - 1e-9 for a, b in zip(xs, xs[1:])) and xs[-1] == pytest.approx(200.0)
    assert core.coverage_done


def test_on_a_ring_a_drone_still_in_the_way_after_the_patience_is_flown_round():
    blocker = np.array([80.0, 0.0, 10.0])
    core, h, waiting = fly_line(hovering_at(blocker, 1e9))
    pts = positions(h)
    assert core.fc.detours == 1
    assert np.linalg.norm(pts - blocker, axis=1).min() >= 3.0  # round it, at least its radius away
    # It waited its ring patience (4 s: the first of the team), not the transits' 20 s.
    assert waiting[-1][0] - waiting[0][0] == pytest.approx(4.0, abs=0.6)
    # then back on the ring past it, to its end
    assert any(np.allclose(p, LINE[-1]) for p in pts) and core.coverage_done


# ---- orders ------------------------------------------------------------------------------------
def gcs_for(timeout_s: float) -> GcsCore:
    site = Site(antenna_W=tuple(SMALL.antenna_W), d_comm_m=SMALL.comm.d_comm_m, homes_W={}, team=(ME,))
    return GcsCore(GcsConfig(mission_timeout_s=timeout_s), site)


def hear_the_gcs(gcs: GcsCore, core: ExplorerCore, h: CoreHarness) -> None:
    """The GCS hears the explorer's status and decides; its orders reach the explorer at once."""
    st = core.status()
    gcs.on_status(
        DroneStatus(
            t_s=h.t,
            drone_id=ME,
            role="explorer",
            p_W=tuple(float(x) for x in h.pose.p_W),
            v_W=tuple(float(x) for x in h.pose.v_W),
            yaw_rad=h.pose.yaw_rad,
            activity=st.activity,
            coverage_done=st.coverage_done,
            in_air=st.activity != "landed",
        ),
        h.t,
    )
    for out in gcs.tick(h.t):
        if isinstance(out.msg, Command):
            h.order(out.msg)


def test_the_gcs_mission_timeout_mid_ring_stops_it_there_and_it_flies_home_and_lands():
    _, plain = small()
    plain.start()
    plain.run_until(completed, 120.0)
    timeout_s = 0.25 * plain.t  # a quarter of its plain flight: on its ring
    gcs = gcs_for(timeout_s)
    core, h = small()
    h.start()
    while not core.land_ordered:
        assert h.t < timeout_s + 1.0, f"no land order 1 s after the timeout: {core.status()}"
        h.step()
        hear_the_gcs(gcs, core, h)
    # The order came at the timeout, on the ring. The next tick drops the ring (its plan with it)
    # and stops at a point just ahead (v^2 / 2a at 4 m/s^2 on); at rest there, it flies home.
    assert core.stage is Stage.ON_RUN and h.t == pytest.approx(timeout_s, abs=DT_S + 1e-9)
    h.step()
    was = h.pose  # where its setpoint stood on the ring at that tick
    assert core.stage is Stage.STOPPING and core.status().plan is NO_PLAN
    assert core.status().activity == "exploring" and not core.coverage_done
    h.step()
    assert core.stage is Stage.GOING_HOME and core.status().activity == "returning"
    told = [plan for t, plan in h.published if t >= timeout_s]
    assert told[0] is NO_PLAN and told[1].points_W  # the plan cleared, then the way home told
    stop, v = np.asarray(told[1].points_W[0]), np.asarray(was.v_W)  # the way home starts there
    assert np.linalg.norm(v) > 1.0  # it was flying
    assert np.allclose(stop, was.p_W + v * np.linalg.norm(v) / (2 * 4.0), atol=1e-6)
    while not completed(h):
        assert h.t < 120.0, f"not landed after 120 s: {core.status()}"
        h.step()
        hear_the_gcs(gcs, core, h)
    assert len(sectors_visited(positions(h))) < 30
    # then home, as after a finished coverage, reporting the same phases
    assert [x.phase for x in h.reports] == ["takeoff", "exploring", "returning", "completed"]
    assert h.activities == ["exploring", "returning", "landing", "landed"]
    assert np.allclose(h.pose.p_W, [HOME[0], HOME[1], 0.0])


def test_a_land_order_before_the_coverage_starts_sends_it_straight_home():
    core, h = small()
    h.order(land(0.0))
    h.start()
    # (stopped where it hovered, and at rest there at once: on its way home from that very tick)
    (_, to_ring), (_, cleared), (_, way_home) = h.published
    assert to_ring.points_W and cleared is NO_PLAN  # the transit told, dropped, and the way home told
    assert core.stage is Stage.GOING_HOME and np.allclose(way_home.points_W[0], h.pose.p_W)
    assert h.run_until(completed, 60.0)
    assert [x.phase for x in h.reports] == ["takeoff", "exploring", "returning", "completed"]
    assert not core.coverage_done and np.allclose(h.pose.p_W, [HOME[0], HOME[1], 0.0])


def test_orders_not_for_an_explorer_and_a_land_order_once_returning_change_nothing():
    _core, plain = small()
    plain.start()
    plain.run_until(completed, 120.0)
    core, h = small()
    h.start()
    assignment = Assignment(
        t_s=1.0,
        assignment_id="a1",
        drone_id=ME,
        pois=(AssignedPoi("poi-000", (0.0, -4.5, 5.0), (0.0, -1.0, 0.0)),),
        home_W=tuple(HOME),
        return_radius_m=15.0,
        antenna_W=tuple(SMALL.antenna_W),
    )
    h.run_until(lambda h: h.t >= 1.0, 5.0)
    h.order(assignment)
    h.run_until(lambda h: core.phase is Phase.RETURNING, 120.0)
    h.order(land(h.t))
    h.run_until(completed, 120.0)
    assert not core.land_ordered and core.coverage_done
    assert np.allclose(positions(h), positions(plain))
    assert [x.phase for x in h.reports] == [x.phase for x in plain.reports]


# ---- paths that cannot be planned ------------------------------------------------------------
def test_no_path_to_the_ring_it_hovers_where_it_is_until_told_to_land_then_goes_home():
    # The ring's first point is inside a box: nothing reaches it.
    core, h = line(boxes=[OrientedBox.from_size((0.0, 0.0, 10.0), (6.0, 6.0, 6.0), 0.0, "in-the-way")])
    start = h.pose.p_W.copy()
    h.start()
    assert core.phase is Phase.EXPLORING and core.stage is Stage.STUCK
    h.run_until(lambda h: h.t >= 30.0, 31.0)
    assert np.allclose(positions(h), start)  # hovering where it was, the whole time
    assert core.status().activity == "exploring" and core.status().plan is NO_PLAN
    h.order(land(h.t))
    assert h.run_until(completed, 60.0)
    assert [x.phase for x in h.reports] == ["takeoff", "exploring", "returning", "completed"]
    assert np.allclose(h.pose.p_W, [LINE_HOME[0], LINE_HOME[1], 0.0])  # home was within reach


def test_no_path_home_it_lands_where_its_coverage_ended():
    home_box = OrientedBox.from_size(tuple(LINE_HOME), (6.0, 6.0, 12.0), 0.0, "on-the-slot")
    core, h = line(boxes=[home_box], start_W=(0.0, -6.0, 10.0))
    h.start()
    assert h.run_until(completed, 120.0), f"never landed: {core.status()}"
    # (it began returning and landed in the same tick: its status never said "returning")
    assert core.coverage_done and h.activities == ["exploring", "landing", "landed"]
    assert [x.phase for x in h.reports] == ["takeoff", "exploring", "returning", "completed"]
    assert np.allclose(h.pose.p_W, [LINE[-1][0], LINE[-1][1], 0.0])
