"""The GCS's decisions, with no I/O: POI registry, clustering, assignment, crediting, mission end.

`GcsCore` takes decoded messages and the sim time and returns what to send (`Outgoing`); the GCS
node (gcs/node.py) does the bus, the outbox and the ledger file. It keeps the registry (records in
gcs/records.py), applies the batching and clustering rules of gcs/assignment.py, and reports through
gcs/ledger.py. Rules, per the paper:
- POIs accumulate until at least `cluster_size` are pending (any number once every explorer has
  finished its coverage, or once the oldest has waited `max_wait_s`); then all pending POIs are
  clustered (clusters of at most `cluster_size`, or of an even share per photographer up to
  `max_cluster_size` when the batch is bigger) and the clusters go out while photographers are
  free, each cluster ordered as an open-path TSP from
  the photographer, and given to the nearest available photographer (in comm and idle).
- No POI goes out while it lies within `exclusion_radius_m` of a POI another photographer is
  working on, so two photographers never share a viewpoint's airspace; it waits out of the batch,
  so the POIs clustered with it would have been do not wait with it. For the same reason two
  clusters of a batch that come that close are merged (up to `max_cluster_size`): one would only
  wait for the other.
- A POI is credited with the best quality among the photos delivered to the GCS; until one is at
  least `GOOD_PHOTO_Q` (protocol.messages), it stays due (another assignment, up to `max_attempts`).
- An assignment that is never acknowledged, or makes no progress for `assignment_timeout_s`, is
  failed and its uncredited POIs go back to pending (up to `max_attempts` times each).
- The mission ends when exploration is complete and every detected POI is credited or given up,
  or at `mission_timeout_s`; then every drone is told to land, and the mission has ended once
  all of them report landed (or `land_grace_s` passes).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gcs import ledger as figures
from gcs.assignment import batch_due, busy_points, plan_batch, too_close
from gcs.plan_approval import PlanApprovals
from gcs.records import AssignmentRecord, DroneRecord, GcsConfig, Outgoing, PoiRecord, Site
from protocol import keys
from protocol.messages import (
    GOOD_PHOTO_Q,
    Ack,
    AssignedPoi,
    Assignment,
    AssignmentProgress,
    Command,
    DetectedPoi,
    DroneStatus,
    FlightPlan,
    MissionStatus,
    PhotoRecord,
    PoiDetections,
    Traffic,
    TrafficEntry,
)
from protocol.scenario import role_of


class GcsCore:
    def __init__(self, cfg: GcsConfig, site: Site) -> None:
        self.cfg = cfg
        self.site = site
        self.pois: dict[str, PoiRecord] = {}
        self.assignments: dict[str, AssignmentRecord] = {}
        self.drones: dict[str, DroneRecord] = {d: DroneRecord(d) for d in site.team}
        self.state = "waiting"
        self.ending_s: float | None = None
        self.ended_s: float | None = None
        self.end_reason = ""
        self.events: list[dict] = []  # what happened, in order; the node writes them to events.jsonl
        self.approvals = PlanApprovals()  # the flights approved (strategic deconfliction)
        self._seq = 0

    # ---- inputs -------------------------------------------------------------------------------
    def on_status(self, msg: DroneStatus, now_s: float) -> None:
        rec = self.drones.setdefault(msg.drone_id, DroneRecord(msg.drone_id))
        rec.status, rec.heard_s = msg, now_s
        if role_of(msg.drone_id) == "explorer":  # explorers fly without asking: their plans as told
            self.approvals.note_plan(msg.drone_id, msg.plan)
        else:  # a photographer's latest word on its flight (re-timed, or flown without approval)
            self.approvals.note_update(msg)
        if msg.in_air and rec.first_in_air_s is None:
            rec.first_in_air_s = msg.t_s
            self._event(now_s, "first_heard_in_air", drone_id=msg.drone_id, t_status_s=msg.t_s)

    def on_detections(self, msg: PoiDetections, now_s: float) -> list[Outgoing]:
        for poi in msg.pois:
            if self._register(poi, msg.drone_id, now_s):
                self._event(
                    now_s, "poi_detected", poi_id=poi.poi_id, drone_id=msg.drone_id, t_detected_s=poi.t_detected_s
                )
        if self.state == "waiting" and self.pois:
            self.state = "running"
        return [self._ack(msg.drone_id, "detections", msg.report_id, now_s)]

    def on_progress(self, msg: AssignmentProgress, now_s: float) -> list[Outgoing]:
        drone = self.drones.setdefault(msg.drone_id, DroneRecord(msg.drone_id))
        entry = (msg.t_s, msg.phase, msg.assignment_id)
        if entry not in drone.phases:  # a re-sent report is acknowledged again but counted once
            drone.phases.append(entry)
            drone.phases.sort()
            self._event(
                now_s,
                "phase",
                drone_id=msg.drone_id,
                phase=msg.phase,
                assignment_id=msg.assignment_id,
                t_phase_s=msg.t_s,
            )
        if role_of(msg.drone_id) == "explorer" and msg.phase == "completed" and drone.returned_s is None:
            drone.returned_s = msg.t_s
        if msg.phase == "takeoff":
            drone.takeoff_s = msg.t_s
        rec = self.assignments.get(msg.assignment_id)
        if rec is not None and rec.drone_id == msg.drone_id:
            rec.phases.setdefault(msg.phase, msg.t_s)
            rec.last_progress_s = max(rec.last_progress_s, now_s)
            rec.compute_s = max(rec.compute_s, msg.compute_s)
            rec.planning_s = max(rec.planning_s, msg.planning_s)
            rec.captured = sorted(set(rec.captured) | set(msg.pois_captured))
            if rec.state == "sent":
                rec.state, rec.acked_s = "active", now_s
            if msg.phase in ("completed", "failed") and rec.state in ("sent", "active"):
                rec.state, rec.ended_s, rec.detail = msg.phase, msg.t_s, msg.detail
                # Its flight is over: at its slot (or wherever it stopped), hovering until it proposes again.
                if drone.status is not None:
                    self.approvals.rest(msg.drone_id, drone.status.p_W, now_s)
                else:
                    self.approvals.withdraw(msg.drone_id)
                # POIs it has photos of wait for those photos; the rest can go to someone else now.
                self._release(rec, keep_captured=True)
        return [self._ack(msg.drone_id, "progress", msg.report_id, now_s)]

    def on_flight_plan(self, msg: FlightPlan, now_s: float) -> list[Outgoing]:
        """A flight to approve: the verdict goes out queued (a withdrawal is only acknowledged)."""
        out = [self._ack(msg.drone_id, keys.FLIGHT_PLAN, msg.plan_id, now_s)]
        verdict, fresh = self.approvals.on_flight_plan(msg, now_s)
        if verdict is not None:
            if fresh:
                self._event(
                    now_s,
                    "plan_verdict",
                    drone_id=msg.drone_id,
                    plan_id=msg.plan_id,
                    verdict=verdict.verdict,
                    delay_s=verdict.delay_s,
                    conflicting=list(verdict.conflicting),
                    worst=self.approvals.last_conflicts_logged(),
                    check_cpu_s=round(self.approvals.last_check_cpu_s, 3),
                )
            out.append(Outgoing(msg.drone_id, keys.PLAN_VERDICT, verdict, (keys.PLAN_VERDICT, msg.plan_id)))
        return out

    def on_photo(self, msg: PhotoRecord, now_s: float) -> list[Outgoing]:
        for shown in msg.pois:
            if shown.q <= 0.0:
                continue
            rec = self.pois.get(shown.poi_id)
            if rec is None:  # photographed before any explorer reported it: it counts, though its
                # side is unknown until a report comes, so it cannot be sent out before that
                rec = self.pois[shown.poi_id] = PoiRecord(
                    shown.poi_id, msg.p_W, (0.0, 0.0, 1.0), msg.t_s, msg.drone_id, state="photographed", reported=False
                )
            if msg.photo_id not in rec.photos:
                rec.photos.append(msg.photo_id)
            if shown.q > rec.best_q:
                rec.best_q = shown.q
                rec.history.append((now_s, shown.q))
                self._event(
                    now_s, "credited", poi_id=shown.poi_id, q=shown.q, photo_id=msg.photo_id, drone_id=msg.drone_id
                )
            if rec.credited_s is None:
                rec.credited_s = now_s
            if rec.best_q >= GOOD_PHOTO_Q:
                rec.state = "credited"  # a poor photo counts too, but the POI stays due another look
        return [self._ack(msg.drone_id, "photo", msg.photo_id, now_s)]

    def on_drone_ack(self, msg: Ack, now_s: float) -> None:
        """A drone acknowledged an assignment or command of ours."""
        if msg.kind == "assignment":
            for aid in msg.ids:
                rec = self.assignments.get(aid)
                if rec is not None and rec.state == "sent":
                    rec.state, rec.acked_s, rec.last_progress_s = "active", now_s, now_s
                    self._event(now_s, "assignment_acked", assignment_id=aid, drone_id=msg.drone_id)
        elif msg.kind == "command":
            drone = self.drones.get(msg.drone_id)
            if drone is not None and any(i.endswith("/land") for i in msg.ids):
                drone.landed_ack = True

    # ---- decisions ----------------------------------------------------------------------------
    def tick(self, now_s: float) -> list[Outgoing]:
        out: list[Outgoing] = []
        self._expire(now_s)
        if self.state in ("waiting", "running"):
            out += self._assign(now_s)
            reason = self._end_reason(now_s)
            if reason:
                self.state, self.ending_s, self.end_reason = "ending", now_s, reason
                self._event(now_s, "mission_ending", reason=reason)
                out += [self._command(d, "land", now_s) for d in sorted(self.drones)]
        elif self.state == "ending":
            landed = all(r.status is not None and r.status.activity == "landed" for r in self.drones.values())
            if landed or now_s - (self.ending_s or now_s) > self.cfg.land_grace_s:
                self.state, self.ended_s = "ended", now_s
                if not landed:
                    self.end_reason += "; not every drone reported landed"
                self._event(now_s, "mission_ended", reason=self.end_reason)
        return out

    def _assign(self, now_s: float) -> list[Outgoing]:
        busy = busy_points(self.pois, self.assignments)
        # A POI next to one another photographer works on waits its turn alone: clustered with the
        # others it would hold them back too.
        radius_m = self.cfg.exclusion_radius_m
        pending = [p for p in self.pois.values() if p.state == "pending" and not too_close([p], busy, radius_m)]
        if not pending or not batch_due(pending, now_s, self.cfg, self.exploration_done()):
            return []
        free = {
            d: np.asarray(r.status.p_W)
            for d, r in self.drones.items()
            if r.status is not None and self._available(r, now_s)
        }  # available implies a status
        if not free:
            return []
        n_photographers = sum(
            1 for r in self.drones.values() if role_of(r.drone_id) == "photographer" and self.in_comm(r, now_s)
        )
        return [
            self._make_assignment(drone_id, members, now_s)
            for drone_id, members in plan_batch(pending, busy, free, n_photographers, self.cfg)
        ]

    def _make_assignment(self, drone_id: str, members: list[PoiRecord], now_s: float) -> Outgoing:
        self._seq += 1
        aid = f"a{self._seq:04d}-{drone_id}"
        for m in members:
            m.state, m.attempts = "assigned", m.attempts + 1
        self.assignments[aid] = AssignmentRecord(
            aid, drone_id, [m.poi_id for m in members], now_s, last_progress_s=now_s
        )
        self._event(now_s, "assigned", assignment_id=aid, drone_id=drone_id, pois=[m.poi_id for m in members])
        msg = Assignment(
            t_s=now_s,
            assignment_id=aid,
            drone_id=drone_id,
            pois=tuple(AssignedPoi(m.poi_id, m.p_W, m.n_W) for m in members),
            home_W=self.site.homes_W.get(drone_id, self.site.antenna_W),
            return_radius_m=self.site.d_comm_m,
            antenna_W=self.site.antenna_W,
            approve_plans=self.cfg.approve_plans,
        )
        return Outgoing(drone_id, keys.ASSIGNMENT, msg, ("assignment", aid))

    def _expire(self, now_s: float) -> None:
        for rec in self.assignments.values():
            if rec.state == "sent" and now_s - rec.created_s > self.cfg.ack_timeout_s:
                rec.state, rec.ended_s, rec.detail = "failed", now_s, "never acknowledged"
                self._event(now_s, "assignment_failed", assignment_id=rec.assignment_id, reason=rec.detail)
                self._release(rec, keep_captured=False)
            elif rec.state == "active" and now_s - rec.last_progress_s > self.cfg.assignment_timeout_s:
                rec.state, rec.ended_s, rec.detail = "failed", now_s, "no progress"
                self._event(now_s, "assignment_failed", assignment_id=rec.assignment_id, reason=rec.detail)
                self._release(rec, keep_captured=True)
            elif (
                rec.state == "completed"
                and rec.ended_s is not None
                and now_s - max(rec.ended_s, rec.last_progress_s) > self.cfg.photo_wait_s
            ):
                self._release(rec, keep_captured=False)  # captured photos never arrived

    def _release(self, rec: AssignmentRecord, keep_captured: bool) -> None:
        """Put the assignment's uncredited POIs back to pending (or give them up)."""
        for pid in rec.poi_ids:
            poi = self.pois.get(pid)
            if poi is None or poi.state != "assigned":
                continue
            if keep_captured and pid in rec.captured:
                continue
            poi.state = "given_up" if poi.attempts >= self.cfg.max_attempts else "pending"

    def _available(self, rec: DroneRecord, now_s: float) -> bool:
        if role_of(rec.drone_id) != "photographer" or not self.in_comm(rec, now_s):
            return False
        if rec.status is None or rec.status.activity != "idle":
            return False
        return not any(a.drone_id == rec.drone_id and a.state in ("sent", "active") for a in self.assignments.values())

    def in_comm(self, rec: DroneRecord, now_s: float) -> bool:
        return now_s - rec.heard_s <= self.cfg.comm_timeout_s

    def exploration_done(self) -> bool:
        explorers = [r for r in self.drones.values() if role_of(r.drone_id) == "explorer"]
        return all(r.status is not None and r.status.coverage_done and r.status.outbox_pending == 0 for r in explorers)

    def _end_reason(self, now_s: float) -> str:
        if now_s >= self.cfg.mission_timeout_s:
            return "mission timeout"
        if not self.exploration_done():
            return ""
        busy = any(p.state in ("pending", "assigned") for p in self.pois.values())
        photographers_idle = all(
            r.status is not None and r.status.activity in ("idle", "landed")
            for r in self.drones.values()
            if role_of(r.drone_id) == "photographer"
        )
        if busy or not photographers_idle:
            return ""
        return (
            "every detected POI is credited"
            if all(p.state in ("credited", "photographed") for p in self.pois.values())
            else "every detected POI is credited or given up"
        )

    # ---- outputs ------------------------------------------------------------------------------
    def _ack(self, drone_id: str, kind: str, msg_id: str, now_s: float) -> Outgoing:
        return Outgoing(drone_id, keys.ACK, Ack(t_s=now_s, drone_id=drone_id, kind=kind, ids=(msg_id,)))

    def _command(self, drone_id: str, command: str, now_s: float) -> Outgoing:
        cid = f"c-{drone_id}/{command}"
        return Outgoing(
            drone_id,
            keys.COMMAND,
            Command(t_s=now_s, drone_id=drone_id, command_id=cid, command=command),
            ("command", cid),
        )

    def traffic(self, now_s: float) -> list[Outgoing]:
        """For every drone in comm, where the others were last heard, their plans (also of drones
        out of comm now: the plans still say where they are) and who keeps to a contract."""
        heard = {
            d: r for d, r in self.drones.items() if r.status is not None and r.status.in_air and self.in_comm(r, now_s)
        }
        known = {
            d: r.status
            for d, r in self.drones.items()
            if r.status is not None and r.status.in_air and (d in heard or r.status.plan.points_W)
        }
        kept = {d: s.on_contract and self.approvals.on_contract(d, s.p_W, s.t_s) for d, s in known.items()}
        out = []
        for d in heard:
            others = tuple(
                TrafficEntry(o, s.p_W, s.v_W, s.t_s, s.plan, s.giving_way_to, kept[o])
                for o, s in sorted(known.items())
                if o != d
            )
            out.append(Outgoing(d, keys.TRAFFIC, Traffic(t_s=now_s, drone_id=d, others=others)))
        return out

    def quality_sum(self) -> float:
        return figures.quality_sum(self.pois)

    def status(self, now_s: float) -> MissionStatus:
        in_comm = tuple(sorted(d for d, r in self.drones.items() if self.in_comm(r, now_s)))
        return MissionStatus(
            t_s=now_s,
            state=self.state,
            pois_detected=len(self.pois),
            pois_credited=sum(1 for p in self.pois.values() if p.best_q > 0.0),
            quality_sum=self.quality_sum(),
            assignments_active=sum(1 for a in self.assignments.values() if a.state in ("sent", "active")),
            drones_in_comm=in_comm,
            detail=self.end_reason,
        )

    def ledger(self) -> dict:
        """Everything the GCS knows, for the results folder (gcs.ledger)."""
        ledger = figures.ledger(
            self.pois,
            self.assignments,
            self.drones,
            state=self.state,
            end_reason=self.end_reason,
            ended_s=self.ended_s,
        )
        ledger["plan_verdicts"] = dict(self.approvals.counts)
        return ledger

    def _register(self, poi: DetectedPoi, drone_id: str, now_s: float) -> bool:
        rec = self.pois.get(poi.poi_id)
        # Test `reported`, not the state: a good photo turns a photo-only POI "credited" before its report.
        if rec is not None and rec.reported:
            # Heard of already, but this drone may have seen it first and come into comm later:
            # the scoring clock starts at the earliest sighting, not at the first report to arrive.
            rec.detected_s = min(rec.detected_s, poi.t_detected_s)
            return False
        new = PoiRecord(poi.poi_id, poi.p_W, poi.n_W, poi.t_detected_s, drone_id, registered_s=now_s)
        if rec is not None:  # seen in a photo first: keep its photos, learn its side
            new.best_q, new.credited_s, new.photos, new.history = rec.best_q, rec.credited_s, rec.photos, rec.history
            new.detected_s = min(rec.detected_s, poi.t_detected_s)
            if new.best_q >= GOOD_PHOTO_Q:
                new.state = "credited"
        self.pois[poi.poi_id] = new
        return True

    def _event(self, now_s: float, what: str, **details: Any) -> None:
        self.events.append({"t_s": round(now_s, 3), "event": what, **details})

    def work_by_phase(self, drone_id: str, end_s: float | None = None) -> dict[str, float]:
        """Seconds a drone spent in each reported phase (gcs.ledger.work_by_phase)."""
        rec = self.drones.get(drone_id)
        return {} if rec is None else figures.work_by_phase(rec.phases, end_s)
