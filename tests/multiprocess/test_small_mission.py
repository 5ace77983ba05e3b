"""A whole mission of real processes on the small scenario, run once and examined by several tests:
every POI credited, nothing left behind, photos taken out of comm credited only once back."""

from __future__ import annotations

import json

import numpy as np
import pytest

from protocol.geometry import link_open
from protocol.scenario import load_scenario
from tests.multiprocess.conftest import SCENARIOS, assert_nothing_left, finished_mission, load_result
from tests.multiprocess.mission import assert_every_process_exited_cleanly


@pytest.fixture(scope="module")
def mission(tmp_path_factory):
    """The mission, run to its end (whatever is left of it is ended after the module's tests)."""
    yield from finished_mission(
        tmp_path_factory.mktemp("small") / "results",
        "--scenario",
        "small",
        "--speed",
        "4",
        "--timeout",
        "200",
        "--quiet",
    )


@pytest.mark.timeout(300)
def test_small_mission_credits_every_poi_and_cleans_up(mission):
    out = mission.out
    assert mission.returncode == 0, mission.stdout[-2000:] + mission.stderr[-2000:]
    summary = load_result(out, "summary.json")
    assert summary["pois_total"] == 4 and summary["planner"] == "scp"
    assert all(p["best_q"] > 0 for p in summary["pois"]), summary["pois"]
    assert summary["score"] == pytest.approx(sum(p["best_q"] for p in summary["pois"]) / 4)
    assert summary["score"] > 0.9
    assert summary["collisions"] == 0
    assert summary["scoring_duration_s"] > 0 and summary["mission_duration_s"] > 0
    assert summary["end_reason"] == "every detected POI is credited"
    # Every process exited by itself on SIGTERM (code 0), and none is left running.
    assert_every_process_exited_cleanly(summary)
    assert summary["run"] == mission.run
    assert_nothing_left(mission.run, within_s=10.0)  # the launcher's own teardown, planning children included
    assert "score" in mission.stdout and "all exited cleanly" in mission.stdout
    for name in (
        "gcs_ledger.json",
        "world_report.json",
        "recording.jsonl",
        "events.jsonl",
        "score.png",
        "utilization.png",
        "separation.png",
        "logs/gcs.log",
    ):
        assert (out / name).exists(), name
    work = summary["per_drone"]["explorer-1"]["work_s"]
    assert work["exploring"] > 0 and work["returning"] > 0
    # Nothing any drone sent was refused by the GCS: a status in a phase the protocol does not
    # know (or any message off its topic) would vanish from the traffic silently otherwise.
    assert load_result(out, "gcs_ledger.json")["rejected_messages"] == {}


@pytest.mark.timeout(300)
def test_a_photo_taken_out_of_comm_is_credited_only_once_back_in_range(mission):
    out = mission.out
    scenario = load_scenario(SCENARIOS / "small.json")
    antenna, boxes, d_max = np.asarray(scenario.antenna_W), scenario.boxes(), scenario.comm.d_max_m
    rows = [json.loads(line) for line in (out / "recording.jsonl").read_text().splitlines()]
    ledger = load_result(out, "gcs_ledger.json")
    credited = {p["poi_id"]: p["credited_s"] for p in ledger["pois"]}

    def states_of(drone: str) -> list[dict]:
        return [r for r in rows if r["kind"] == "state" and r["drone_id"] == drone]

    out_of_comm = []
    for photo in (r for r in rows if r.get("event") == "photo" and r["pois"]):
        track = states_of(photo["drone_id"])
        at_shot = min(track, key=lambda s: abs(s["t_s"] - photo["t_s"]))
        if link_open(np.asarray(at_shot["p_W"]), antenna, boxes, d_max):
            continue
        out_of_comm.append(photo)
        back = next(
            s["t_s"]
            for s in track
            if s["t_s"] > photo["t_s"] and link_open(np.asarray(s["p_W"]), antenna, boxes, d_max)
        )
        for poi_id in photo["pois"]:
            # Credited no earlier than the photographer's return into comm (one state sample of slack).
            assert credited[poi_id] >= back - 0.25, (poi_id, photo["t_s"], back, credited[poi_id])
    # The block shades its far (+y) face from the antenna: that POI's photos are taken out of comm.
    assert any("poi-002" in p["pois"] for p in out_of_comm), "expected poi-002 to be shot out of comm"
