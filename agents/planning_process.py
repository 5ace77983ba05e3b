"""The photographer's SCP planner in a child process of its own.

    planner = PlanningProcess(scenario_path, team, drone_id, cfg, warm_pois)  # compiles, then returns
    head = planner.plan_cluster(start_W, yaw, pois[:1], None)                 # waits for the plan
    rest = planner.plan_onward(head.p_W[-1], head.yaw_rad[-1], pois[1:], home_W)
    ...
    planner.close()

Why a process: cvxpy and PIQP then neither hold the photographer's interpreter lock, under which
its setpoint stream and MAVSDK client run, nor can a crash or a hang of the native solver take the
photographer down: a dead child or a plan that takes far longer than its budget comes back as a
failed plan (`ScpStatus.SOLVER_ERROR`), and the photographer flies stop-and-go. The child ends
with the photographer: `close()`, or on its own within a second of its parent's death.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import threading
import time
from collections.abc import Sequence
from concurrent.futures import Future, ProcessPoolExecutor

import numpy as np

from agents.core.actions import PlanRequest
from agents.planners.scp import PoiRequest, ScpConfig, ScpPlan, ScpPlanner, ScpStatus
from agents.planners.scp.compiled_store import CompiledStore
from agents.planners.scp.problem import keepouts_of
from agents.site import known_boxes, parking_boxes, planning_bounds
from protocol.compute import charged_s
from protocol.messages import PlannedPath
from protocol.scenario import load_scenario
from protocol.separation import R_SEP_M

log = logging.getLogger(__name__)

START_TIMEOUT_S = 120.0  # [wall s] to start the child and compile its subproblems
PLAN_TIMEOUT_S = 30.0  # [wall s] a plan taking longer than this (budget: ScpConfig.time_budget_s) has hung
_PARENT_CHECK_S = 1.0  # [wall s]
# [m] a re-plan round other drones' approved flights keeps this far from them: R_sep and the
# GCS's allowance for tracking error and drift (gcs/deconfliction.py), so its check passes
KEEPOUT_RADIUS_M = R_SEP_M + 1.5

_planner: ScpPlanner | None = None  # the child's own planner (set by _start)


class PlanningProcess:
    """An `ScpPlanner` of the site's boxes and the other drones' waiting slots, in a child process."""

    def __init__(self, scenario_path: str, team: Sequence[str], drone_id: str, cfg: ScpConfig, warm_pois: int) -> None:
        self.cfg = cfg
        self._pool = ProcessPoolExecutor(
            1,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_start,
            initargs=(scenario_path, tuple(team), drone_id, cfg, os.getpid()),
        )
        try:
            self.warm_up_s = self._pool.submit(_warm_up, warm_pois).result(timeout=START_TIMEOUT_S)
            self.child_pid: int = self._pool.submit(os.getpid).result(timeout=START_TIMEOUT_S)
        except BaseException:
            self.close()
            raise

    def submit(self, req: PlanRequest) -> Future:
        """Start computing `req` in the child; the future's result is its ScpPlan (wait with
        `result_of`, which turns a dead, raising or hung child into a failed plan)."""
        try:
            return self._pool.submit(
                _plan,
                req.kind,
                req.start_W,
                req.start_yaw_rad,
                tuple(req.pois),
                req.home_W,
                req.keepouts,
                req.start_t_s,
            )
        except Exception as exc:  # the child is gone (a broken pool refuses work): a failed future
            failed: Future = Future()
            failed.set_exception(exc)
            return failed

    def plan_cluster(
        self, start_W: np.ndarray, start_yaw_rad: float, pois: Sequence[PoiRequest], home_W: np.ndarray | None
    ) -> ScpPlan:
        """`ScpPlanner.plan_cluster` in the child; waits for it."""
        return result_of(self.submit(PlanRequest(0, "cluster", start_W, start_yaw_rad, tuple(pois), home_W)))

    def plan_onward(
        self, start_W: np.ndarray, start_yaw_rad: float, pois: Sequence[PoiRequest], home_W: np.ndarray | None
    ) -> ScpPlan:
        """`ScpPlanner.plan_onward` in the child; waits for it."""
        return result_of(self.submit(PlanRequest(0, "onward", start_W, start_yaw_rad, tuple(pois), home_W)))

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


def result_of(future: Future, timeout_s: float = PLAN_TIMEOUT_S) -> ScpPlan:
    """The plan, or a failed one saying why (the child died, raised or hung): never an exception."""
    try:
        return future.result(timeout=timeout_s)
    except Exception as exc:
        log.error("the planning process failed: %s: %s", type(exc).__name__, exc)
        return failed_plan(f"{type(exc).__name__}: {exc}")


def failed_plan(why: str) -> ScpPlan:
    return ScpPlan(ScpStatus.SOLVER_ERROR, f"the planning process failed: {why}")


# ---- in the child ---------------------------------------------------------------------------------
def _start(scenario_path: str, team: tuple[str, ...], drone_id: str, cfg: ScpConfig, parent_pid: int) -> None:
    global _planner
    threading.Thread(target=_end_with_parent, args=(parent_pid,), name="parent-watch", daemon=True).start()
    scenario = load_scenario(scenario_path)
    lo, hi = planning_bounds(scenario)
    # The time budget counts this process's CPU seconds as the compute model charges them
    # (protocol/compute.py), not wall time: a busy host makes a plan take longer, never fail for
    # want of time.
    _planner = ScpPlanner(
        known_boxes(scenario) + parking_boxes(scenario, team, drone_id),
        cfg,
        lo_W=lo,
        hi_W=hi,
        clock=lambda: charged_s(time.process_time()),
    )


def _end_with_parent(parent_pid: int) -> None:
    """A photographer killed outright cannot close us: go when it is gone (we are re-parented)."""
    while os.getppid() == parent_pid:
        time.sleep(_PARENT_CHECK_S)
    os._exit(0)


def _warm_up(max_pois: int) -> float:
    assert _planner is not None
    try:
        return _planner.warm_up(max_pois, CompiledStore.default(_planner.cfg))
    except Exception:  # a cold planner is slower, not wrong
        log.exception("SCP warm-up failed")
        return 0.0


def _plan(
    kind: str,
    start_W: np.ndarray,
    start_yaw_rad: float,
    pois: tuple[PoiRequest, ...],
    home_W: np.ndarray | None,
    keepouts: tuple[PlannedPath, ...] = (),
    start_t_s: float = 0.0,
) -> ScpPlan:
    assert _planner is not None
    ko = keepouts_of(keepouts, start_t_s, KEEPOUT_RADIUS_M)
    if kind == "cluster":
        return _planner.plan_cluster(start_W, start_yaw_rad, pois, home_W, keepouts=ko)
    if kind == "onward":
        return _planner.plan_onward(start_W, start_yaw_rad, pois, home_W, keepouts=ko)
    return failed_plan(f"no such plan kind: {kind!r}")
