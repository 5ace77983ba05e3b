"""The mission's summary: summary.json from the GCS ledger (what was delivered) and the world
report (what happened), and its printout.

A missing or unreadable world report never reads as "0 collisions": the world's figures are None
and the summary's `error` names the file, so the run fails.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from deploy.stats import median
from protocol.scenario import poi_id
from protocol.transport.runtime import speed_label

if TYPE_CHECKING:
    from deploy.launcher import MissionConfig


def read_json(path: Path) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):  # missing, not UTF-8, not JSON
        return {}
    return data if isinstance(data, dict) else {}


def read_world_report(path: Path) -> tuple[dict | None, str]:
    """(the world's report, "") or (None, one line saying why it cannot be used)."""
    try:
        report = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None, f"world report missing: {path}"
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        return None, f"world report unreadable: {path} ({type(exc).__name__})"
    if not isinstance(report, dict) or not isinstance(report.get("collisions"), list):
        return None, f"world report unreadable: {path} (no list of collisions)"
    return report, ""


def summarize(
    cfg: MissionConfig, run_id: str, exit_codes: dict[str, int | None], wall_s: float, error: str = ""
) -> dict:
    """summary.json from the GCS ledger (what was delivered) and the world report (what happened).

    Without a usable world report nothing is known of collisions and separation: those figures are
    None (never 0) and `error` says why, so the run fails."""
    ledger = read_json(cfg.out_dir / "gcs_ledger.json")
    report, problem = read_world_report(cfg.out_dir / "world_report.json")
    world = report or {}
    if error and "world" not in exit_codes:
        problem = ""  # the run failed before the world started: no report is its consequence, not news
    error = "; ".join(e for e in (error, problem) if e)
    truth = cfg.scenario.pois(cfg.poi_set)
    credited = {p["poi_id"]: p for p in ledger.get("pois", [])}
    pois = []
    for i, p in enumerate(truth):
        rec = credited.get(poi_id(i), {})
        pois.append(
            {
                "id": poi_id(i),
                "position": list(p),
                "best_q": rec.get("best_q", 0.0),
                "credited_at": rec.get("credited_s"),
            }
        )
    quality = sum(p["best_q"] for p in pois)
    first_det, first_to, last_ret = (
        ledger.get("first_detection_s"),
        ledger.get("first_takeoff_s"),
        ledger.get("last_return_s"),
    )
    last_photo = ledger.get("last_photographer_return_s")
    assignments = ledger.get("assignments", [])
    series = world.get("separation_series", [])
    means = [row[2] for row in series if row[2] is not None]
    per_drone = {}
    for drone in cfg.team:
        rec = ledger.get("drones", {}).get(drone, {})
        per_drone[drone] = {
            "work_s": rec.get("work_s", {}),
            "assignments": rec.get("assignments", 0),
            "distance_m": world.get("distance_m", {}).get(drone),
            "takeoff_s": world.get("takeoff_s", {}).get(drone),
            "landing_s": world.get("landing_s", {}).get(drone),
        }
    return {
        "run": run_id,
        "scenario": cfg.scenario.name,
        "poi_set": cfg.poi_set or cfg.scenario.default_poi_set,
        "planner": cfg.planner,
        "pois_total": len(truth),
        "team": list(cfg.team),
        "speed": speed_label(cfg.speed),
        "clock": cfg.clock,
        "seed": cfg.seed,
        "score": quality / len(truth) if truth else 0.0,
        "pois_credited": sum(1 for p in pois if p["best_q"] > 0),
        # Scoring: first detection -> the photographers' last return home (the score is final then).
        # Mission: first take-off -> the last drone home, explorers included.
        "scoring_duration_s": (last_photo - first_det) if first_det is not None and last_photo is not None else None,
        "mission_duration_s": (last_ret - first_to) if first_to is not None and last_ret is not None else None,
        "collisions": None if report is None else len(report["collisions"]),
        "collision_events": None if report is None else report["collisions"],
        "min_separation_m": world.get("min_separation_m"),
        "min_photographer_separation_m": world.get("min_photographer_separation_m"),
        **{k: world.get(k) for k in ("closest_approach", "closest_photographer_approach")},  # {t_s, pair, distance_m}
        "mean_separation_m": sum(means) / len(means) if means else None,
        "compute_per_assignment_s": [a.get("compute_s", 0.0) for a in assignments],  # CPU seconds
        "planning_hover_per_assignment_s": [a.get("planning_s", 0.0) for a in assignments],  # sim seconds
        "assignments": len(assignments),
        "assignments_failed": sum(1 for a in assignments if a.get("state") == "failed"),
        "per_drone": per_drone,
        "photos_taken": world.get("photos_taken"),
        "end_reason": ledger.get("end_reason", ""),
        "error": error,
        "wall_time_s": round(wall_s, 1),
        "exit_codes": exit_codes,
        "pois": pois,
    }


def print_summary(summary: dict) -> None:
    def fmt(v, unit="") -> str:
        return "n/a" if v is None else (f"{v:.2f}{unit}" if isinstance(v, float) else f"{v}{unit}")

    print(f"\nFlockSight mission {summary['run']} — {summary['scenario']} ({summary['pois_total']} POIs)")
    credited = f"{summary['pois_credited']}/{summary['pois_total']} POIs credited"
    print(f"  score               {summary['score']:.3f}  ({credited})")
    print(f"  scoring duration    {fmt(summary['scoring_duration_s'], ' s')}")
    print(f"  mission duration    {fmt(summary['mission_duration_s'], ' s')}")
    print(f"  collisions          {'unknown' if summary['collisions'] is None else summary['collisions']}")
    print(
        f"  min separation      {fmt(summary['min_separation_m'], ' m')} (photographers "
        f"{fmt(summary['min_photographer_separation_m'], ' m')})"
    )
    closest = summary.get("closest_photographer_approach")
    if closest:
        a, b = closest["pair"]
        print(f"  closest approach    {a} and {b}, {closest['distance_m']:.2f} m at t={closest['t_s']:.2f} s")
    compute = summary["compute_per_assignment_s"]
    hover = summary.get("planning_hover_per_assignment_s") or []
    print(
        f"  assignments         {summary['assignments']} ({summary['assignments_failed']} failed), planner "
        f"{summary['planner']}, compute per assignment "
        f"{'n/a' if not compute else f'median {median(compute):.3f} CPU s'}"
        f"{'' if not hover else f', hovering for it {median(hover):.2f} sim s'}"
    )
    print(f"  ended because       {summary['end_reason'] or 'n/a'}")
    if summary["error"]:
        print(f"  error               {summary['error']}")
    bad = {k: v for k, v in summary["exit_codes"].items() if v not in (0, None)}
    print(
        f"  processes           {len(summary['exit_codes'])} started, "
        f"{'all exited cleanly' if not bad else 'non-zero exits: ' + ', '.join(f'{k}={v}' for k, v in bad.items())}"
    )
    print(f"  wall time           {summary['wall_time_s']} s")
