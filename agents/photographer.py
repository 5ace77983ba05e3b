"""The photographer: waits near the GCS, flies each assigned cluster, photographs, comes back.

    python -m agents.photographer --run RUN --router EP --id photographer-1 --mavlink-port P --scenario FILE

For an assignment it plans a viewpoint per POI (a standoff along the POI's surface normal) and
collision-free A* paths between them, flies them stop-and-go, and at each viewpoint waits until
it is within eps_pos of it and slower than eps_vel before triggering the camera. Photos showing
any POI are kept in the GCS link's outbox until the GCS acknowledges them, so photos taken out of
comm are delivered once back in range. Every phase change is reported (queued the same way).
"""
from __future__ import annotations

import logging
import sys
import time
from typing import Sequence

import numpy as np

from agents.node import AgentContext, agent_main, known_boxes
from agents.pilot import Pilot
from agents.planners.astar import PathPlanner, PlanningError
from agents.planners.viewpoints import Viewpoint, viewpoint_for
from agents.traffic_flight import TrafficAwareFlight
from agents.vehicle import Setpoint
from protocol import keys
from protocol.runtime import Stopped
from protocol.geometry import yaw_of_quat
from protocol.messages import Assignment, CaptureRequest, Command, PhotoRecord
from protocol.scenario import home_slots

log = logging.getLogger(__name__)

CRUISE_M_S = 4.0  # [m/s]
ACCEL_M_S2 = 2.0  # [m/s^2]
TAKEOFF_ALT_M = 3.0  # [m]
EPS_POS_M = 0.5  # [m] capture only this close to the viewpoint (paper: eps_pos)
EPS_VEL_M_S = 0.1  # [m/s] and this slow (paper: eps_vel)
SETTLE_TIMEOUT_S = 8.0  # [s] capture anyway after hovering this long
CAPTURES_PER_POI = 3  # [-] shots per viewpoint, the best one counts
CAPTURE_SPACING_S = 0.3  # [s]
PHOTO_WAIT_S = 2.0  # [wall s] for the camera's answer


class Photographer:
    def __init__(self, ctx: AgentContext) -> None:
        self.ctx = ctx
        s = ctx.scenario
        self.home = np.asarray(home_slots(s, ctx.cfg.team)[ctx.drone_id])  # the GCS's slots too
        self.boxes = known_boxes(s)
        lo = np.asarray(s.workspace_min_W) - 25.0
        hi = np.asarray(s.workspace_max_W) + 25.0
        lo[2], hi[2] = 0.0, max(hi[2], 10.0)
        self.planner = PathPlanner(self.boxes, lo, hi, margin_m=2.0, resolution_m=2.0)
        self.pilot = Pilot(ctx.vehicle, ctx.clock, ctx.stop)
        self.flight = TrafficAwareFlight(ctx, self.pilot, self.planner, CRUISE_M_S, ACCEL_M_S2)
        self._photos = ctx.bus.subscribe(keys.camera_photo(ctx.bus.ns, ctx.drone_id), PhotoRecord, capacity=64)
        self._photo_seq = 0
        self.yaw = 0.0

    # ---- life cycle ---------------------------------------------------------------------------
    def run(self) -> int:
        ctx = self.ctx
        try:
            ctx.take_off(TAKEOFF_ALT_M)
            here = np.asarray(ctx.vehicle.position_W)
            self.yaw = yaw_of_quat(ctx.vehicle.q_BW)
            ctx.vehicle.offboard_start(Setpoint.position(here, yaw_rad=self.yaw))
            self.pilot.start(here, self.yaw)
            self.go_to(here, self.home)
            ctx.activity = "idle"
            while not ctx.stop.is_set():
                order = ctx.link.next_order()
                if isinstance(order, Assignment):
                    self.execute_safely(order)
                    ctx.activity = "idle"
                elif isinstance(order, Command) and order.command == "land":
                    self.land()
                    break
                ctx.stop.wait(0.05)
            while not ctx.stop.wait(0.1):
                pass  # landed in comm: the link keeps delivering what is queued
        except Stopped:
            pass
        return 0

    def land(self) -> None:
        self.ctx.activity = "landing"
        self.pilot.halt()
        self.ctx.vehicle.offboard_stop()
        self.ctx.vehicle.land()
        self.ctx.vehicle.wait_landed(timeout_s=120.0)
        self.ctx.activity = "landed"

    # ---- one assignment -----------------------------------------------------------------------
    def execute_safely(self, a: Assignment) -> None:
        """Fly an assignment; if it cannot be flown, tell the GCS why and go home."""
        try:
            self.execute(a)
        except PlanningError as exc:
            log.error("%s failed: %s", a.assignment_id, exc)
            self.ctx.report(a.assignment_id, "failed", detail=str(exc)[:200])
            self.ctx.assignment_id = ""
            here = np.asarray(self.ctx.vehicle.position_W)
            try:
                self.go_to(here, self.home)
            except PlanningError as again:
                log.error("cannot get home from %s: %s; holding", np.round(here, 1), again)
                self.pilot.hover(here, self.yaw)

    def execute(self, a: Assignment) -> None:
        ctx = self.ctx
        captured: list[str] = []
        ctx.assignment_id = a.assignment_id

        def report(phase: str) -> None:
            ctx.report(a.assignment_id, phase, tuple(captured), compute_s)

        compute_s = 0.0
        report("accepted")
        t0 = time.perf_counter()
        views: list[tuple[str, Viewpoint | None]] = [
            (p.poi_id, viewpoint_for(np.asarray(p.p_W), np.asarray(p.n_W), self.boxes)) for p in a.pois]
        compute_s = time.perf_counter() - t0
        here = np.asarray(ctx.vehicle.position_W)
        ctx.activity = "to_cluster"
        report("to_cluster")
        first = True
        for poi_id, view in views:
            if view is None:
                log.warning("%s: no viewpoint for %s; skipping it", a.assignment_id, poi_id)
                continue
            t1 = time.perf_counter()
            path = self.planner.plan(here, view.p_W)
            compute_s += time.perf_counter() - t1
            if path is None:
                log.warning("%s: no path to the viewpoint of %s; skipping it", a.assignment_id, poi_id)
                continue
            self.fly_path(path, view.yaw_rad)
            here = view.p_W
            if first:
                ctx.activity = "in_cluster"
                report("in_cluster")
                first = False
            if self.photograph(poi_id, view):
                captured.append(poi_id)
        ctx.activity = "returning"
        report("returning")
        self.go_to(here, self.home)
        report("completed")
        ctx.assignment_id = ""

    def go_to(self, a: np.ndarray, b: np.ndarray) -> None:
        path = self.planner.plan(a, b)
        if path is None:
            raise PlanningError(f"no collision-free path from {np.round(a, 1)} to {np.round(b, 1)}")
        self.fly_path(path, self.yaw)
        self.pilot.hold_until(b, self.yaw, lambda: self.pilot.settled_at(b, EPS_POS_M, 0.3), 10.0)

    def fly_path(self, path: list[np.ndarray], yaw_end: float) -> None:
        self.flight.fly_path(path, self.yaw, yaw_end)
        self.yaw = yaw_end

    def photograph(self, poi_id: str, view: Viewpoint) -> bool:
        """Settle at the viewpoint, take a few shots; True if one shows `poi_id`."""
        self.pilot.hold_until(view.p_W, view.yaw_rad,
                              lambda: self.pilot.settled_at(view.p_W, EPS_POS_M, EPS_VEL_M_S), SETTLE_TIMEOUT_S)
        got = False
        for _ in range(CAPTURES_PER_POI):
            photo = self.capture()
            if photo is not None and any(p.poi_id == poi_id for p in photo.pois):
                got = True
            self.pilot.hold_until(view.p_W, view.yaw_rad, lambda: False, CAPTURE_SPACING_S)
        return got

    def capture(self) -> PhotoRecord | None:
        ctx = self.ctx
        self._photo_seq += 1
        pid = f"{ctx.drone_id}/p{self._photo_seq:04d}"
        ctx.bus.publish(keys.camera_capture(ctx.bus.ns, ctx.drone_id),
                        CaptureRequest(t_s=ctx.clock.now_s(), drone_id=ctx.drone_id, photo_id=pid))
        deadline = time.monotonic() + PHOTO_WAIT_S
        while time.monotonic() < deadline:
            for _key, photo in self._photos.drain():
                if photo.photo_id == pid:
                    if photo.pois:
                        ctx.link.queue("photo", pid, keys.PHOTO, photo)
                    return photo
            time.sleep(0.02)
        log.warning("no photo came back for %s", pid)
        return None


def main(argv: Sequence[str] | None = None) -> int:
    return agent_main("photographer", __doc__, argv, lambda ctx: Photographer(ctx).run())


if __name__ == "__main__":
    sys.exit(main())
