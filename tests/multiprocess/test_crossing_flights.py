"""Two photographers sent out at the same moment on flights that meet: strategic deconfliction
keeps them R_sep apart (gcs/deconfliction.py, over real processes).

The site (data/gate.json): the small test block behind a wall with one gate, 10 m wide, between
the block and home; the block's far face is out of radio range, so the explorer reports all six
POIs in one burst when it comes back, and the GCS sends both clusters (a row of three POIs high on
the far face, a row low on it) in one batch. Both photographers leave their slots, 8 m apart, at
once, for the same face through the same gate and, as planned, home again through it at about the
same moment, so the second flight proposed cannot be approved as it is. The test checks that the
GCS found that conflict in the flights as proposed (they would have come within R_sep of each
other), answered it with a delay or a re-plan, and that the drones then flew the whole mission
R_sep apart (the world's time-aligned closest approach).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from protocol.separation import R_SEP_M
from tests.multiprocess.conftest import load_result
from tests.multiprocess.mission import Mission

GATE = Path(__file__).parent / "data" / "gate.json"


@pytest.mark.timeout(600)
def test_two_photographers_sent_through_one_gate_at_once_stay_r_sep_apart(tmp_path):
    out = tmp_path / "results"
    with Mission(out, "--scenario", str(GATE), "--speed", "max", "--timeout", "450", "--quiet") as m:
        assert m.wait(timeout_s=500) == 0, m.stdout[-2000:] + m.stderr[-2000:]
    summary = load_result(out, "summary.json")
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    assigned = [e for e in events if e["event"] == "assigned"]
    verdicts = [e for e in events if e["event"] == "plan_verdict"]
    # both clusters went out in one batch, one to each photographer
    first_two = assigned[:2]
    assert {e["drone_id"] for e in first_two} == {"photographer-1", "photographer-2"}
    assert abs(first_two[0]["t_s"] - first_two[1]["t_s"]) < 0.5
    # the flights as proposed met: one was held back or re-planned round the other's
    met = [
        (v, c)
        for v in verdicts
        if v["verdict"] in ("delay", "replan")
        for c in v["worst"]
        if c["other"].startswith("photographer-") and c["other"] != v["drone_id"]
    ]
    assert met, verdicts
    assert min(c["distance_m"] for _v, c in met) < R_SEP_M, "as proposed they would have come within R_sep"
    # and as flown they never did
    assert summary["score"] > 0.9 and summary["collisions"] == 0
    assert summary["min_photographer_separation_m"] >= R_SEP_M
