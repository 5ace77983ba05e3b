"""The photographer's planning process: plans like the in-process planner, fails with a status
(never an exception) when the child dies or hangs, and never outlives its parent."""

import os
import signal
import subprocess
import sys
import time
from concurrent.futures import Future
from pathlib import Path

import numpy as np
import pytest

from agents.core.actions import PlanRequest
from agents.planners.scp import TRACKABLE, PoiRequest, ScpStatus
from agents.planners.viewpoints import viewpoint_for
from agents.planning_process import PlanningProcess, result_of
from agents.site import known_boxes
from protocol.home_slots import home_slots
from protocol.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
SMALL = ROOT / "deploy" / "scenarios" / "small.json"
TEAM = ("explorer-1", "photographer-1", "photographer-2")


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie (exited, not yet reaped) counts as gone
    stat = Path(f"/proc/{pid}/stat")
    return not (stat.exists() and stat.read_text().split(")")[-1].split()[0] == "Z")


@pytest.fixture(scope="module")
def planner():
    p = PlanningProcess(str(SMALL), TEAM, "photographer-1", TRACKABLE, 2)
    yield p
    p.close()


def requests():
    scenario = load_scenario(SMALL)
    boxes = known_boxes(scenario)
    out = []
    for i, poi in enumerate(scenario.poi_sets["4"][:2]):
        poi = np.asarray(poi, float)
        out.append(PoiRequest(f"poi-{i:03d}", poi, viewpoint_for(poi, poi - np.array([0.0, 0.0, poi[2]]), boxes)))
    return out, np.asarray(home_slots(scenario, TEAM)["photographer-1"])


@pytest.mark.timeout(180)
def test_phase_one_and_the_rest_planned_in_the_child(planner):
    pois, home = requests()
    assert planner.child_pid != os.getpid() and alive(planner.child_pid)
    head = planner.plan_cluster(home, 0.0, pois[:1], None)
    assert head.ok, head.reason
    tail = planner.plan_onward(head.p_W[-1], head.yaw_rad[-1], pois[1:], home)
    assert tail.ok, tail.reason
    assert [c.poi_id for c in head.captures + tail.captures] == [p[0] for p in pois]
    assert np.linalg.norm(tail.p_W[-1] - home) <= TRACKABLE.eps_pos_m * 3**0.5
    back = planner.plan_onward(tail.p_W[len(tail.p_W) // 2], 0.0, [], home)  # a way home cut short
    assert back.ok and [p.name for p in back.phases] == ["return"], back.reason


@pytest.mark.timeout(180)
def test_a_dead_child_gives_failed_plans_not_exceptions():
    pois, home = requests()
    p = PlanningProcess(str(SMALL), TEAM, "photographer-1", TRACKABLE, 1)
    try:
        os.kill(p.child_pid, signal.SIGKILL)
        plan = p.plan_cluster(home, 0.0, pois[:1], None)
        assert plan.status == ScpStatus.SOLVER_ERROR and "planning process" in plan.reason
        assert p.plan_onward(home, 0.0, pois, home).status == ScpStatus.SOLVER_ERROR
    finally:
        p.close()


def test_a_plan_that_hangs_comes_back_failed_after_the_timeout():
    hung: Future = Future()  # never resolved, as a solver stuck in the child
    t0 = time.monotonic()
    plan = result_of(hung, timeout_s=0.5)
    assert plan.status == ScpStatus.SOLVER_ERROR and "TimeoutError" in plan.reason
    assert 0.4 < time.monotonic() - t0 < 5.0  # it waited the timeout out, and not forever


PARENT = """
import sys, time
from agents.planners.scp import TRACKABLE
from agents.planning_process import PlanningProcess
p = PlanningProcess(sys.argv[1], ("explorer-1", "photographer-1", "photographer-2"), "photographer-1", TRACKABLE, 1)
print(p.child_pid, flush=True)
time.sleep(600)  # the parent just lives until the test kills it
"""


@pytest.mark.timeout(180)
def test_the_child_ends_soon_after_its_parent_is_killed():
    parent = subprocess.Popen([sys.executable, "-c", PARENT, str(SMALL)], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        child = int(parent.stdout.readline())
        assert alive(child)
        parent.send_signal(signal.SIGKILL)  # no chance to close its pool
        parent.wait(10)
        # The child looks for its parent every second; the deadline is generous because what
        # matters is that it goes, not how fast a busy host lets it.
        t_end = time.monotonic() + 20.0
        while alive(child) and time.monotonic() < t_end:
            time.sleep(0.1)
        assert not alive(child), f"the planning child {child} outlived its parent by 20 s"
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait(10)


@pytest.mark.timeout(180)
def test_the_time_budget_counts_the_planners_cpu_not_a_stalled_host(planner):
    # The child is stopped (SIGSTOP) mid-plan for longer than the whole 3 s budget, as a host too
    # busy to run it would stall it: the plan still converges, its compute_s the CPU it used.
    # (Whether the stop landed mid-plan shows in the plan's wall time; tried until it did.)
    pois, home = requests()
    for delay_s in (0.05, 0.02, 0.1, 0.01, 0.2):
        future = planner.submit(PlanRequest(1, "onward", home, 0.0, tuple(pois), home))
        time.sleep(delay_s)  # let the child start on it
        os.kill(planner.child_pid, signal.SIGSTOP)
        try:
            time.sleep(TRACKABLE.time_budget_s + 1.0)  # the stall itself is what is tested
        finally:
            os.kill(planner.child_pid, signal.SIGCONT)
        plan = result_of(future)
        if plan.wall_s > TRACKABLE.time_budget_s + 0.5:
            break
    else:
        pytest.fail("the stop never landed while the child was planning")
    assert plan.ok, f"{plan.status.name}: {plan.reason}"
    assert plan.compute_s < TRACKABLE.time_budget_s
