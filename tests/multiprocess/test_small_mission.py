"""A whole mission of real processes on the small scenario: every POI credited, nothing left behind."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.multiprocess.conftest import ROOT, pids_mentioning


@pytest.mark.timeout(300)
def test_small_mission_credits_every_poi_and_cleans_up(tmp_path):
    out = tmp_path / "results"
    proc = subprocess.run([sys.executable, "-m", "deploy", "run", "--scenario", "small", "--speed", "4",
                           "--out", str(out), "--timeout", "200", "--quiet"],
                          cwd=ROOT, capture_output=True, text=True, timeout=280)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["pois_total"] == 4
    assert all(p["best_q"] > 0 for p in summary["pois"]), summary["pois"]
    assert summary["score"] == pytest.approx(sum(p["best_q"] for p in summary["pois"]) / 4)
    assert summary["score"] > 0.9
    assert summary["collisions"] == 0
    assert summary["scoring_duration_s"] > 0 and summary["mission_duration_s"] > 0
    assert summary["end_reason"] == "every detected POI is credited"
    # Every process exited by itself on SIGTERM (code 0), and none is left running.
    assert set(summary["exit_codes"]) == {"router", "world", "gcs", "autopilot-explorer-1", "explorer-1",
                                          "autopilot-photographer-1", "photographer-1",
                                          "autopilot-photographer-2", "photographer-2"}
    assert all(code == 0 for code in summary["exit_codes"].values()), summary["exit_codes"]
    assert pids_mentioning(summary["run"]) == []
    assert "score" in proc.stdout and "all exited cleanly" in proc.stdout
    # The results folder holds what the README promises.
    for name in ("gcs_ledger.json", "world_report.json", "recording.jsonl", "logs/gcs.log"):
        assert (out / name).exists(), name
