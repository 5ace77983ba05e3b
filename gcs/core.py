"""The GCS's decisions, with no I/O: POI registry, clustering, assignment, crediting, mission end.

`GcsCore` takes decoded messages and the sim time and returns what to send (`Outgoing`); the GCS
node (gcs/node.py) does the bus, the outbox and the ledger file. Rules, per the paper:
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

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gcs.clustering import centroid, compact_clusters, merge_neighbours, nearest, open_tsp_order
from protocol import keys
from protocol.errors import ConfigError
from protocol.messages import (
    BATCH_CLUSTER_POIS,
    GOOD_PHOTO_Q,
    Ack,
    AssignedPoi,
    Assignment,
    AssignmentProgress,
    Command,
    DetectedPoi,
    DroneStatus,
    MissionStatus,
    PhotoRecord,
    PoiDetections,
    Traffic,
    TrafficEntry,
    Vec3,
)
from protocol.scenario import role_of


@dataclass(frozen=True, slots=True)
class GcsConfig:
    cluster_size: int = 3  # [-] N_C: POIs per cluster (and the pending count that triggers one)
    max_cluster_size: int = (
        BATCH_CLUSTER_POIS  # [-] a batch shared among the photographers may fill clusters up to this
    )
    comm_timeout_s: float = 3.0  # [s] a drone unheard for this long is out of comm
    ack_timeout_s: float = 60.0  # [s] an assignment not acknowledged by then is failed
    assignment_timeout_s: float = 600.0  # [s] no progress report for this long fails it
    photo_wait_s: float = 120.0  # [s] after completion, wait this long for captured photos
    max_attempts: int = 3  # [-] assignments per POI before it is given up
    mission_timeout_s: float = 3600.0  # [s] sim time after which the mission is wound up
    land_grace_s: float = 180.0  # [s] after the land orders, end anyway after this
    exclusion_radius_m: float = 7.0  # [m] no two photographers work on POIs closer than this
    max_wait_s: float = 20.0  # [s] a POI pending this long goes out even in a partial cluster
    batch_settle_s: float = 1.5  # [s] after a new POI, wait this long for the rest of a burst of reports...
    batch_settle_max_s: float = 4.0  # [s] ...but never hold a POI back longer than this for it

    def __post_init__(self) -> None:
        if not 1 <= self.cluster_size <= 64:
            raise ConfigError(f"gcs.cluster_size: must be in [1, 64], got {self.cluster_size}")
        if not self.cluster_size <= self.max_cluster_size <= 64:
            raise ConfigError(f"gcs.max_cluster_size: must be in [cluster_size, 64], got {self.max_cluster_size}")
        if not 0 <= self.batch_settle_s <= self.batch_settle_max_s:
            raise ConfigError("gcs.batch_settle_s: must be in [0, batch_settle_max_s]")
        for name in (
            "comm_timeout_s",
            "ack_timeout_s",
            "assignment_timeout_s",
            "photo_wait_s",
            "mission_timeout_s",
            "land_grace_s",
            "exclusion_radius_m",
            "max_wait_s",
        ):
            if not getattr(self, name) > 0:
                raise ConfigError(f"gcs.{name}: must be > 0, got {getattr(self, name)}")
        if self.max_attempts < 1:
            raise ConfigError(f"gcs.max_attempts: must be >= 1, got {self.max_attempts}")


@dataclass(frozen=True, slots=True)
class Site:
    """What the GCS knows of the site and team before the mission."""

    antenna_W: Vec3  # [m] [frame ENU]
    d_comm_m: float  # [m] return-sphere radius
    homes_W: dict[str, Vec3]  # [m] per drone id: where it waits near the GCS
    team: tuple[str, ...]  # [-] every drone id expected in the mission


@dataclass(frozen=True, slots=True)
class Outgoing:
    """A message for one drone's downlink; `queue` = (kind, id) when it must be acknowledged."""

    drone_id: str
    topic: str
    msg: Any
    queue: tuple[str, str] | None = None


@dataclass
class PoiRecord:
    poi_id: str
    p_W: Vec3
    n_W: Vec3
    detected_s: float
    reported_by: str
    registered_s: float = 0.0  # [s] when the GCS heard of it
    reported: bool = True  # an explorer's report has given its side (False: known from a photo only)
    state: str = "pending"  # pending | assigned | credited | given_up | photographed (not yet reported)
    attempts: int = 0
    best_q: float = 0.0
    credited_s: float | None = None
    photos: list[str] = field(default_factory=list)
    history: list[tuple[float, float]] = field(default_factory=list)  # (sim time, best q) at each gain


@dataclass
class AssignmentRecord:
    assignment_id: str
    drone_id: str
    poi_ids: list[str]
    created_s: float
    state: str = "sent"  # sent | active | completed | failed
    acked_s: float | None = None
    last_progress_s: float = 0.0
    phases: dict[str, float] = field(default_factory=dict)  # phase -> sim time it began
    captured: list[str] = field(default_factory=list)
    compute_s: float = 0.0
    ended_s: float | None = None
    detail: str = ""


@dataclass
class DroneRecord:
    drone_id: str
    status: DroneStatus | None = None
    heard_s: float = -math.inf  # [s] sim time the last status arrived
    first_in_air_s: float | None = None  # [s] time of the first status heard in the air
    takeoff_s: float | None = None  # [s] the drone's own report of its take-off
    returned_s: float | None = None  # [s] explorer: back home after its coverage
    landed_ack: bool = False
    phases: list[tuple[float, str, str]] = field(default_factory=list)  # (t_s, phase, assignment id)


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
        self._seq = 0

    # ---- inputs -------------------------------------------------------------------------------
    def on_status(self, msg: DroneStatus, now_s: float) -> None:
        rec = self.drones.setdefault(msg.drone_id, DroneRecord(msg.drone_id))
        rec.status, rec.heard_s = msg, now_s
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
            rec.captured = sorted(set(rec.captured) | set(msg.pois_captured))
            if rec.state == "sent":
                rec.state, rec.acked_s = "active", now_s
            if msg.phase in ("completed", "failed") and rec.state in ("sent", "active"):
                rec.state, rec.ended_s, rec.detail = msg.phase, msg.t_s, msg.detail
                # POIs it has photos of wait for those photos; the rest can go to someone else now.
                self._release(rec, keep_captured=True)
        return [self._ack(msg.drone_id, "progress", msg.report_id, now_s)]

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
        busy = [
            np.asarray(self.pois[pid].p_W)
            for a in self.assignments.values()
            if a.state in ("sent", "active")
            for pid in a.poi_ids
            if pid in self.pois
        ]
        # A POI next to one another photographer works on waits its turn alone: clustered with the
        # others it would hold them back too.
        pending = [p for p in self.pois.values() if p.state == "pending" and not self._too_close([p], busy)]
        if not pending:
            return []
        # A full cluster, or any number once exploration is done or the oldest pending POI has waited
        # `max_wait_s` (no photographer should idle while POIs wait for company that may not come).
        oldest = min(p.detected_s for p in pending)
        patient = now_s - oldest < self.cfg.max_wait_s
        threshold = self.cfg.cluster_size if patient and not self.exploration_done() else 1
        if len(pending) < threshold:
            return []
        # Explorers report in bursts (one coming back into comm, then the other): wait for the rest
        # of a burst so the batch is clustered whole, but not for long.
        newest_s = max(p.registered_s for p in pending)
        first_s = min(p.registered_s for p in pending)
        if now_s - newest_s < self.cfg.batch_settle_s and now_s - first_s < self.cfg.batch_settle_max_s:
            return []
        free = {
            d: np.asarray(r.status.p_W)
            for d, r in self.drones.items()
            if r.status is not None and self._available(r, now_s)
        }  # available implies a status
        if not free:
            return []
        points = np.array([p.p_W for p in pending])
        clusters = compact_clusters(
            [p.poi_id for p in pending],
            points,
            [p.detected_s for p in pending],
            self._batch_cluster_size(len(pending), now_s),
        )
        clusters = merge_neighbours(
            clusters,
            {p.poi_id: np.asarray(p.p_W) for p in pending},
            self.cfg.exclusion_radius_m,
            self.cfg.max_cluster_size,
        )
        out = []
        # Once enough are pending, every cluster of the batch goes out (a partial one too) while
        # photographers are free: an idle photographer is the costliest thing in the mission.
        for cluster in clusters:
            if not free:
                break
            members = [self.pois[i] for i in cluster]
            if self._too_close(members, busy):
                continue  # another photographer works there now: this cluster waits its turn
            drone_id = nearest(centroid(np.array([m.p_W for m in members])), free)
            assert drone_id is not None  # `free` is not empty
            start = free.pop(drone_id)
            order = open_tsp_order(start, np.array([m.p_W for m in members]))
            out.append(self._make_assignment(drone_id, [members[i] for i in order], now_s))
            busy += [np.asarray(m.p_W) for m in members]
        return out

    def _batch_cluster_size(self, n_pending: int, now_s: float) -> int:
        """N_C, or more (up to `max_cluster_size`) when a batch has more POIs than N_C per
        photographer in comm: one trip each beats a second round for some (the paper's N_C is a
        minimum). Busy ones count: they are free again before long, and smaller clusters stay compact."""
        n = sum(1 for r in self.drones.values() if role_of(r.drone_id) == "photographer" and self.in_comm(r, now_s))
        share = -(-n_pending // max(n, 1))
        return min(max(self.cfg.cluster_size, share), self.cfg.max_cluster_size)

    def _too_close(self, members: list[PoiRecord], busy: list[np.ndarray]) -> bool:
        """Whether any POI of a candidate cluster lies within the exclusion radius of a POI that
        another photographer is working on (their viewpoints would be within metres)."""
        r = self.cfg.exclusion_radius_m
        return any(float(np.linalg.norm(np.asarray(m.p_W) - b)) < r for m in members for b in busy)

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
        """For every drone in comm, where the other drones it might meet were last heard, and the
        flights they had planned: also for drones out of comm now, whose plans still say where
        they will be."""
        heard = {
            d: r for d, r in self.drones.items() if r.status is not None and r.status.in_air and self.in_comm(r, now_s)
        }
        known = {
            d: r.status
            for d, r in self.drones.items()
            if r.status is not None and r.status.in_air and (d in heard or r.status.plan.points_W)
        }
        out = []
        for d in heard:
            others = tuple(
                TrafficEntry(o, s.p_W, s.v_W, s.t_s, s.plan, s.giving_way_to)
                for o, s in sorted(known.items())
                if o != d
            )
            out.append(Outgoing(d, keys.TRAFFIC, Traffic(t_s=now_s, drone_id=d, others=others)))
        return out

    def quality_sum(self) -> float:
        return sum(p.best_q for p in self.pois.values())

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
        """Everything the GCS knows, for the results folder."""
        first_detection = min((p.detected_s for p in self.pois.values()), default=None)
        takeoffs = [
            t
            for r in self.drones.values()
            if (t := r.takeoff_s if r.takeoff_s is not None else r.first_in_air_s) is not None
        ]
        # Photographers return home at the end of each assignment (the paper's phase 3); the score
        # is final at their last return. Explorers return after their coverage.
        photo_returns = [a.phases["completed"] for a in self.assignments.values() if "completed" in a.phases]
        returns = photo_returns + [r.returned_s for r in self.drones.values() if r.returned_s is not None]
        return {
            "state": self.state,
            "end_reason": self.end_reason,
            "ended_s": self.ended_s,
            "first_detection_s": first_detection,
            "first_takeoff_s": min(takeoffs, default=None),
            "last_return_s": max(returns, default=None),
            "last_photographer_return_s": max(photo_returns, default=None),
            "quality_sum": self.quality_sum(),
            "pois": [
                {
                    "poi_id": p.poi_id,
                    "p_W": list(p.p_W),
                    "n_W": list(p.n_W),
                    "state": p.state,
                    "detected_s": p.detected_s,
                    "reported_by": p.reported_by,
                    "attempts": p.attempts,
                    "best_q": p.best_q,
                    "credited_s": p.credited_s,
                    "photos": p.photos,
                    "history": p.history,
                }
                for p in sorted(self.pois.values(), key=lambda p: p.poi_id)
            ],
            "assignments": [
                {
                    "assignment_id": a.assignment_id,
                    "drone_id": a.drone_id,
                    "pois": a.poi_ids,
                    "state": a.state,
                    "created_s": a.created_s,
                    "acked_s": a.acked_s,
                    "phases": a.phases,
                    "captured": a.captured,
                    "compute_s": a.compute_s,
                    "ended_s": a.ended_s,
                    "detail": a.detail,
                }
                for a in self.assignments.values()
            ],
            "drones": {
                d: {
                    "first_in_air_s": r.first_in_air_s,
                    "returned_s": r.returned_s,
                    "last_activity": r.status.activity if r.status else None,
                    "work_s": self.work_by_phase(d, self.ended_s),
                    "assignments": sum(1 for a in self.assignments.values() if a.drone_id == d),
                }
                for d, r in sorted(self.drones.items())
            },
        }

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
        """Seconds a drone spent in each reported phase (a phase lasts until the next report;
        "completed" and "failed" end the work). The last open phase runs to `end_s`."""
        rec = self.drones.get(drone_id)
        out: dict[str, float] = {}
        if rec is None:
            return out
        for (t0, phase, _a), nxt in zip(rec.phases, rec.phases[1:] + [None]):
            if phase in ("completed", "failed", "accepted", "takeoff"):
                continue
            t1 = nxt[0] if nxt is not None else end_s
            if t1 is not None and t1 > t0:
                out[phase] = out.get(phase, 0.0) + (t1 - t0)
        return out
