"""benchmarks.compare_planners: per-cell medians and spreads, and the refusal to print a ratio (and
exit 0) when a run failed, on hand-made summaries (no missions)."""

from __future__ import annotations

import pytest

from benchmarks.compare_planners import cell_figures, failure_of, main, report


def run(score=0.98, scoring_s=100.0, mission_s=150.0, compute=(0.5,), collisions=0, sep=4.0, exit_code=0, error=""):
    return {
        "score": score,
        "scoring_duration_s": scoring_s,
        "mission_duration_s": mission_s,
        "compute_per_assignment_s": list(compute),
        "collisions": collisions,
        "min_photographer_separation_m": sep,
        "error": error,
        "_exit": exit_code,
    }


@pytest.mark.parametrize(
    "summary, why",
    [
        (run(), None),
        (run(exit_code=2), "exit 2"),
        (run(error="the mission did not end"), "error: the mission did not end"),
        (run(score=None), "no score"),
        (run(scoring_s=None), "no scoring_duration_s"),
        ({"_exit": 0}, "no score"),  # no summary.json at all
        (run(collisions=2), "2 collision(s)"),
        (run(collisions=None), "no collisions"),  # the world's report was missing
    ],
)
def test_failure_of_names_why_a_run_failed(summary, why):
    assert failure_of(summary) == why


def test_cell_figures_are_true_medians_and_min_max():
    c = cell_figures(
        [
            run(score=0.9, scoring_s=120.0, compute=(0.1, 0.3)),
            run(score=1.0, scoring_s=100.0, compute=(0.9,)),
            run(score=0.95, scoring_s=90.0, collisions=1, sep=2.5, compute=(0.2,)),
        ]
    )
    assert c["score"] == pytest.approx((0.95, 0.9, 1.0))
    assert c["scoring_s"] == (100.0, 90.0, 120.0)
    assert c["compute_s"] == pytest.approx(0.25)  # pooled 0.1 0.2 0.3 0.9: (0.2 + 0.3) / 2
    assert (c["collisions"], c["min_sep_m"], c["failures"]) == (1, 2.5, ["1 collision(s)"])
    assert cell_figures([run(scoring_s=100.0), run(scoring_s=110.0)])["scoring_s"] == (105.0, 100.0, 110.0)


def test_report_prints_the_ratio_of_the_medians_and_exits_0_when_every_run_passed():
    rows = [
        (
            "mbs",
            {
                "scp": [run(scoring_s=s) for s in (60.0, 50.0, 70.0)],
                "astar": [run(scoring_s=s) for s in (100.0, 120.0, 110.0)],
            },
        )
    ]
    lines, code = report(rows, "header")
    assert code == 0
    assert any("scoring duration ratio 0.545" in line for line in lines), lines  # 60 / 110
    assert any("60.0 [50.0-70.0]" in line for line in lines), lines


@pytest.mark.parametrize(
    "bad", [run(exit_code=1), run(error="interrupted"), run(score=None), run(scoring_s=None), run(collisions=1)]
)
def test_report_refuses_a_ratio_and_exits_1_when_a_run_failed(bad):
    rows = [
        ("mbs", {"scp": [run(), run(), bad], "astar": [run(), run(), run()]}),
        ("powerline", {"scp": [run(scoring_s=50.0)], "astar": [run(scoring_s=100.0)]}),
    ]
    lines, code = report(rows, "header")
    assert code == 1
    mbs = [line for line in lines if line.startswith("mbs") and "SCP/A*" in line]
    assert len(mbs) == 1 and "no ratio" in mbs[0] and "scp 1/3 failed" in mbs[0] and "ratio 1." not in mbs[0], mbs
    assert any(line.startswith("powerline") and "scoring duration ratio 0.500" in line for line in lines), lines
    assert any(line.startswith("mbs        scp") and "     1 " in line for line in lines), lines  # failed column


def test_repeat_below_one_is_refused_in_one_line(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--repeat", "0"])
    assert exc.value.code == 2
    assert "--repeat: must be >= 1, got 0" in capsys.readouterr().err
