"""The mission summary reports what the world saw, and fails loudly when it cannot know.

A missing or unreadable world report must never read as "0 collisions": the world-derived figures
are None, the summary's error names the file, the printout says so and the run exits non-zero.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import deploy.launcher as launcher
from deploy.launcher import MissionConfig, run_mission
from deploy.summary import print_summary, summarize
from protocol.messages import MissionStatus
from protocol.scenario import load_scenario

SMALL = Path(__file__).resolve().parents[2] / "deploy" / "scenarios" / "small.json"
TEAM = ("explorer-1", "photographer-1")
LEDGER = {
    "pois": [{"poi_id": "poi-000", "best_q": 0.8, "credited_s": 30.0}],
    "first_detection_s": 10.0,
    "first_takeoff_s": 2.0,
    "last_return_s": 90.0,
    "last_photographer_return_s": 70.0,
    "assignments": [],
    "drones": {},
    "end_reason": "every detected POI is credited",
}
REPORT = {
    "collisions": [{"t_s": 12.5, "drone_id": "photographer-1", "other": "block", "p_W": [6.1, 0.0, 5.0]}],
    "min_separation_m": 4.25,
    "min_photographer_separation_m": 5.5,
    "closest_approach": {"t_s": 31.2, "pair": ["explorer-1", "photographer-2"], "distance_m": 4.25},
    "closest_photographer_approach": {"t_s": 40.0, "pair": ["photographer-1", "photographer-2"], "distance_m": 5.5},
    "takeoff_s": {"explorer-1": 2.0},
    "landing_s": {"explorer-1": 90.0},
    "distance_m": {"explorer-1": 310.5},
    "pois_seen_by_explorers": {},
    "photos_taken": 7,
    "separation_series": [[0.0, 4.25, 6.0, 5.5], [1.0, 5.0, 8.0, 6.0]],  # mean of the means: 7
}
WORLD_FIGURES = (
    "collisions",
    "collision_events",
    "min_separation_m",
    "min_photographer_separation_m",
    "closest_approach",
    "closest_photographer_approach",
    "mean_separation_m",
    "photos_taken",
)


@pytest.fixture
def cfg(tmp_path) -> MissionConfig:
    return MissionConfig(scenario=load_scenario(SMALL), out_dir=tmp_path / "results", team=TEAM, progress=False)


def write_results(out: Path, report: dict | str | None) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "gcs_ledger.json").write_text(json.dumps(LEDGER))
    if isinstance(report, dict):
        (out / "world_report.json").write_text(json.dumps(report))
    elif isinstance(report, str):
        (out / "world_report.json").write_text(report)


def test_a_readable_report_gives_its_figures(cfg):
    write_results(cfg.out_dir, REPORT)
    s = summarize(cfg, "run-x", {}, 1.0)
    assert s["error"] == ""
    assert s["collisions"] == 1 and s["collision_events"] == REPORT["collisions"]
    assert (s["min_separation_m"], s["min_photographer_separation_m"]) == (4.25, 5.5)
    assert s["mean_separation_m"] == pytest.approx(7.0)
    assert s["closest_photographer_approach"] == REPORT["closest_photographer_approach"]
    assert s["closest_approach"]["pair"] == ["explorer-1", "photographer-2"]
    assert s["photos_taken"] == 7
    assert s["per_drone"]["explorer-1"]["distance_m"] == 310.5
    assert s["score"] == pytest.approx(0.8 / 4)  # ledger side untouched: one POI of four at 0.8


def test_zero_collisions_is_reported_when_the_world_saw_none(cfg):
    write_results(cfg.out_dir, dict(REPORT, collisions=[]))
    s = summarize(cfg, "run-x", {}, 1.0)
    assert (s["collisions"], s["collision_events"], s["error"]) == (0, [], "")


def test_a_missing_report_makes_every_world_figure_unknown_and_says_so(cfg):
    write_results(cfg.out_dir, None)
    s = summarize(cfg, "run-x", {}, 1.0)
    assert {k: s[k] for k in WORLD_FIGURES} == dict.fromkeys(WORLD_FIGURES)
    assert s["per_drone"]["explorer-1"]["distance_m"] is None
    assert s["error"] == f"world report missing: {cfg.out_dir / 'world_report.json'}"
    # What the GCS delivered is still summarised.
    assert s["end_reason"] == "every detected POI is credited" and s["pois_credited"] == 1


@pytest.mark.parametrize(
    "content, why",
    [
        ('{"collisions": [', "JSONDecodeError"),  # cut off mid-write
        ("", "JSONDecodeError"),
        ("[]", "no list of collisions"),
        ('{"min_separation_m": 3.0}', "no list of collisions"),
        ('{"collisions": 0}', "no list of collisions"),
        (b"\xff\xfe{}", "UnicodeDecodeError"),
        ("a folder", "IsADirectoryError"),
    ],
)
def test_an_unreadable_report_makes_every_world_figure_unknown_and_says_why(cfg, content, why):
    write_results(cfg.out_dir, None)
    path = cfg.out_dir / "world_report.json"
    if content == "a folder":
        path.mkdir()
    elif isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    s = summarize(cfg, "run-x", {}, 1.0)
    assert {k: s[k] for k in WORLD_FIGURES} == dict.fromkeys(WORLD_FIGURES)
    assert s["error"] == f"world report unreadable: {path} ({why})"
    assert "\n" not in s["error"]


def test_the_report_problem_is_added_to_the_runs_own_error(cfg):
    write_results(cfg.out_dir, None)
    s = summarize(cfg, "run-x", {"world": -9}, 1.0, error="interrupted")
    assert s["error"] == f"interrupted; world report missing: {cfg.out_dir / 'world_report.json'}"
    # A run that failed before the world was started says only why it failed.
    s = summarize(cfg, "run-x", {"router": 0}, 1.0, error="router did not start")
    assert s["error"] == "router did not start" and s["collisions"] is None


def test_the_printout_shows_unknown_collisions_and_the_error(cfg, capsys):
    write_results(cfg.out_dir, None)
    print_summary(summarize(cfg, "run-x", {"world": 0}, 1.0))
    out = capsys.readouterr().out
    assert "collisions          unknown" in out
    assert f"error               world report missing: {cfg.out_dir / 'world_report.json'}" in out
    assert "min separation      n/a" in out


def test_the_printout_of_a_good_run_has_no_error_line(cfg, capsys):
    write_results(cfg.out_dir, REPORT)
    print_summary(summarize(cfg, "run-x", {"world": 0}, 1.0))
    out = capsys.readouterr().out
    assert "collisions          1" in out and "error" not in out


class FakeLauncher:
    """Stands in for the process tree: the 'mission' ends at once, leaving the given results."""

    report: dict | None = None

    def __init__(self, cfg: MissionConfig) -> None:
        self.cfg, self.run_id = cfg, "run-fake"

    def start(self, stop=None) -> None:
        write_results(self.cfg.out_dir, self.report)  # after run_mission cleared stale files

    def watch(self, stop) -> MissionStatus:
        return MissionStatus(
            t_s=90.0,
            state="ended",
            pois_detected=4,
            pois_credited=1,
            quality_sum=0.8,
            assignments_active=0,
            drones_in_comm=(),
        )

    def stop_all(self) -> dict[str, int | None]:
        return {"world": 0, "gcs": 0}


@pytest.mark.parametrize("report, code", [(REPORT, 0), (None, 1)])
def test_run_mission_fails_without_a_world_report(cfg, monkeypatch, capsys, report, code):
    monkeypatch.setattr(FakeLauncher, "report", report)
    monkeypatch.setattr(launcher, "Launcher", FakeLauncher)
    monkeypatch.setattr(launcher, "write_plots", lambda *a, **k: [])
    assert run_mission(cfg) == code
    err = capsys.readouterr().err
    summary = json.loads((cfg.out_dir / "summary.json").read_text())
    if code:
        assert summary["collisions"] is None
        assert err.strip() == f"flocksight run: error: world report missing: {cfg.out_dir / 'world_report.json'}"
    else:
        assert summary["collisions"] == 1 and summary["error"] == "" and err == ""
