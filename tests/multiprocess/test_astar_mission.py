"""The paper's baseline as a whole mission of real processes: `--planner astar` on the small
scenario, run once and examined by several tests. Besides the score, the tests check that the
photographers really flew A* stop-and-go (docs/design.md, "astar"): never much faster than its
4 m/s cruise (an SCP flight of this scenario reaches 11-12 m/s), and at each viewpoint one burst of
exactly CAPTURES_PER_POI shots, taken at rest (an SCP capture pause takes 5-6)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from agents.core.stop_and_go import CAPTURES_PER_POI, CRUISE_M_S
from tests.multiprocess.conftest import assert_nothing_left, finished_mission, load_result
from tests.multiprocess.mission import assert_every_process_exited_cleanly

# [s] of sim time: shots further apart than this belong to different viewpoints (the flight between
# two of this scenario's viewpoints takes >= 6.6 s; a burst's shots are 0.3 s apart, or up to ~2 s
# when the agent is starved of CPU for 0.5 s of wall time, docs/scp.md)
BURST_GAP_S = 4.0
# [m/s] well above the 4 m/s cruise (the autopilot catching up after a stalled setpoint stream may
# overshoot it) and well below the 11-12 m/s an SCP flight of this scenario reaches
STOP_AND_GO_MAX_M_S = 1.75 * CRUISE_M_S


@pytest.fixture(scope="module")
def mission(tmp_path_factory):
    """The mission, run to its end (whatever is left of it is ended after the module's tests)."""
    yield from finished_mission(
        tmp_path_factory.mktemp("astar") / "results",
        "--scenario",
        "small",
        "--planner",
        "astar",
        "--speed",
        "4",
        "--timeout",
        "200",
        "--quiet",
    )


def _recording(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "recording.jsonl").read_text().splitlines()]


@pytest.mark.timeout(300)
def test_astar_mission_credits_every_poi_and_cleans_up(mission):
    out = mission.out
    assert mission.returncode == 0, mission.stdout[-2000:] + mission.stderr[-2000:]
    summary = load_result(out, "summary.json")
    assert summary["planner"] == "astar" and summary["pois_total"] == 4
    assert all(p["best_q"] > 0 for p in summary["pois"]), summary["pois"]
    assert summary["score"] == pytest.approx(sum(p["best_q"] for p in summary["pois"]) / 4)
    assert summary["score"] > 0.9
    assert summary["end_reason"] == "every detected POI is credited"
    # The collision count is the world's own (its report must exist and list none).
    assert load_result(out, "world_report.json")["collisions"] == [] and summary["collisions"] == 0
    assert summary["assignments"] >= 1 and summary["assignments_failed"] == 0
    assert_every_process_exited_cleanly(summary)
    assert_nothing_left(summary["run"], within_s=10)
    assert "all exited cleanly" in mission.stdout


@pytest.mark.timeout(300)
def test_every_assignment_is_flown_through_its_phases_and_home(mission):
    out = mission.out
    ledger = load_result(out, "gcs_ledger.json")
    assert ledger["assignments"], "no assignment was made"
    for a in ledger["assignments"]:
        assert a["state"] == "completed", a
        ph = a["phases"]
        assert set(ph) == {"accepted", "to_cluster", "in_cluster", "returning", "completed"}, a
        assert ph["accepted"] <= ph["to_cluster"] <= ph["in_cluster"] <= ph["returning"] <= ph["completed"], a
        assert sorted(a["captured"]) == sorted(a["pois"]), a


@pytest.mark.timeout(300)
def test_the_photographers_fly_stop_and_go_at_cruise_speed(mission):
    out = mission.out
    rows = _recording(out)
    for drone in ("photographer-1", "photographer-2"):
        speeds = [float(np.linalg.norm(r["v_W"])) for r in rows if r["kind"] == "state" and r["drone_id"] == drone]
        assert speeds, drone
        # Trapezoid legs at CRUISE_M_S (peaks of 4.1-4.2 m/s seen).
        assert max(speeds) <= STOP_AND_GO_MAX_M_S, (drone, max(speeds))


@pytest.mark.timeout(300)
def test_each_viewpoint_gets_one_burst_of_shots_taken_at_rest(mission):
    out = mission.out
    ledger = load_result(out, "gcs_ledger.json")
    photos = [r for r in _recording(out) if r.get("event") == "photo"]
    for drone in ("photographer-1", "photographer-2"):
        assigned = sum(len(a["pois"]) for a in ledger["assignments"] if a["drone_id"] == drone)
        mine = sorted((r for r in photos if r["drone_id"] == drone), key=lambda r: r["t_s"])
        bursts: list[list[dict]] = []
        for photo in mine:
            if bursts and photo["t_s"] - bursts[-1][-1]["t_s"] <= BURST_GAP_S:
                bursts[-1].append(photo)
            else:
                bursts.append([photo])
        assert len(bursts) == assigned, (drone, [[p["t_s"] for p in b] for b in bursts])
        assert all(len(b) == CAPTURES_PER_POI for b in bursts), (drone, [len(b) for b in bursts])
        # Shot only once settled at the viewpoint (eps_vel 0.1 m/s, by the telemetry a little late).
        assert all(p["speed_m_s"] < 0.5 for p in mine), (drone, [p["speed_m_s"] for p in mine])
        # and every burst has a good photo of a POI (the one it was taken for)
        assert all(max((q for p in b for q in p["pois"].values()), default=0.0) > 0.7 for b in bursts), drone
