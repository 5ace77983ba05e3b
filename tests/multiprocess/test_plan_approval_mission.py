"""Strategic deconfliction over real processes: with `--approve-plans` every SCP flight is proposed
to the GCS over the gated radio and flown once approved (gcs/plan_approval.py), and the drones keep
R_sep apart."""

from __future__ import annotations

import json

import pytest

from protocol.separation import R_SEP_M
from tests.multiprocess.conftest import load_result
from tests.multiprocess.mission import Mission


@pytest.mark.timeout(600)
def test_every_flight_is_proposed_answered_and_flown_apart(tmp_path):
    out = tmp_path / "results"
    with Mission(out, "--scenario", "small", "--speed", "max", "--timeout", "400", "--quiet", "--approve-plans") as m:
        assert m.wait(timeout_s=450) == 0, m.stdout[-2000:] + m.stderr[-2000:]
    summary = load_result(out, "summary.json")
    ledger = load_result(out, "gcs_ledger.json")
    verdicts = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    verdicts = [e for e in verdicts if e["event"] == "plan_verdict"]
    assert summary["score"] > 0.9 and summary["collisions"] == 0
    # one proposal per assignment at least, each answered, from the drone it was assigned to
    assigned = {a["drone_id"] for a in ledger["assignments"]}
    assert sum(ledger["plan_verdicts"].values()) == len(verdicts) >= summary["assignments"] > 0
    assert {v["drone_id"] for v in verdicts} == assigned
    assert summary["min_photographer_separation_m"] >= R_SEP_M
