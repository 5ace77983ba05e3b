"""The GCS's figures for the results folder: the ledger of POIs, assignments and drones, and the
times the mission's durations are measured between.

Pure functions of `gcs.records`; `GcsCore.ledger()` calls them with its registry. Everything here is
what the GCS was told (the drones' reports), not ground truth.
"""

from __future__ import annotations

from collections.abc import Mapping

from gcs.records import AssignmentRecord, DroneRecord, PoiRecord

# Reported phases that are instants, not work: they open or close an assignment or a flight.
_NOT_WORK = ("completed", "failed", "accepted", "takeoff")


def quality_sum(pois: Mapping[str, PoiRecord]) -> float:
    return sum(p.best_q for p in pois.values())


def work_by_phase(phases: list[tuple[float, str, str]], end_s: float | None = None) -> dict[str, float]:
    """Seconds spent in each reported phase, from a drone's sorted (t_s, phase, assignment id)
    reports (a phase lasts until the next report; "completed" and "failed" end the work). The last
    open phase runs to `end_s`."""
    out: dict[str, float] = {}
    for (t0, phase, _a), nxt in zip(phases, phases[1:] + [None]):
        if phase in _NOT_WORK:
            continue
        t1 = nxt[0] if nxt is not None else end_s
        if t1 is not None and t1 > t0:
            out[phase] = out.get(phase, 0.0) + (t1 - t0)
    return out


def mission_times(
    pois: Mapping[str, PoiRecord], assignments: Mapping[str, AssignmentRecord], drones: Mapping[str, DroneRecord]
) -> dict[str, float | None]:
    """The instants the scoring and mission durations run between (None while unknown)."""
    first_detection = min((p.detected_s for p in pois.values()), default=None)
    takeoffs = [
        t for r in drones.values() if (t := r.takeoff_s if r.takeoff_s is not None else r.first_in_air_s) is not None
    ]
    # Photographers return home at the end of each assignment (the paper's phase 3); the score
    # is final at their last return. Explorers return after their coverage.
    photo_returns = [a.phases["completed"] for a in assignments.values() if "completed" in a.phases]
    returns = photo_returns + [r.returned_s for r in drones.values() if r.returned_s is not None]
    return {
        "first_detection_s": first_detection,
        "first_takeoff_s": min(takeoffs, default=None),
        "last_return_s": max(returns, default=None),
        "last_photographer_return_s": max(photo_returns, default=None),
    }


def poi_entry(p: PoiRecord) -> dict:
    return {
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


def assignment_entry(a: AssignmentRecord) -> dict:
    return {
        "assignment_id": a.assignment_id,
        "drone_id": a.drone_id,
        "pois": a.poi_ids,
        "state": a.state,
        "created_s": a.created_s,
        "acked_s": a.acked_s,
        "phases": a.phases,
        "captured": a.captured,
        "compute_s": a.compute_s,
        "planning_s": a.planning_s,
        "ended_s": a.ended_s,
        "detail": a.detail,
    }


def ledger(
    pois: Mapping[str, PoiRecord],
    assignments: Mapping[str, AssignmentRecord],
    drones: Mapping[str, DroneRecord],
    *,
    state: str,
    end_reason: str,
    ended_s: float | None,
) -> dict:
    """Everything the GCS knows, as gcs_ledger.json holds it."""
    return {
        "state": state,
        "end_reason": end_reason,
        "ended_s": ended_s,
        **mission_times(pois, assignments, drones),
        "quality_sum": quality_sum(pois),
        "pois": [poi_entry(p) for p in sorted(pois.values(), key=lambda p: p.poi_id)],
        "assignments": [assignment_entry(a) for a in assignments.values()],
        "drones": {
            d: {
                "first_in_air_s": r.first_in_air_s,
                "returned_s": r.returned_s,
                "last_activity": r.status.activity if r.status else None,
                "work_s": work_by_phase(r.phases, ended_s),
                "assignments": sum(1 for a in assignments.values() if a.drone_id == d),
            }
            for d, r in sorted(drones.items())
        },
    }
