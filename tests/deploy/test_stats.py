"""deploy.stats: the one median (and spread) the CLI and the benchmarks print, on hand-computed values."""

from __future__ import annotations

import math

import pytest

from deploy.stats import median, spread


def test_median_of_an_odd_count_is_the_middle_value():
    assert median([1.0, 2.0, 7.0]) == 2.0


def test_median_of_an_even_count_is_the_mean_of_the_two_middle_values():
    assert median([1.0, 2.0, 4.0, 10.0]) == 3.0  # (2 + 4) / 2, not the upper middle 4
    assert median([0.4, 0.5]) == pytest.approx(0.45)


def test_median_of_one_value_is_that_value():
    assert median([3.25]) == 3.25


def test_median_sorts_its_input_and_takes_any_iterable():
    assert median([9.0, 1.0, 5.0, 3.0]) == 4.0  # sorted 1 3 5 9: (3 + 5) / 2
    assert median(x for x in (5, 1, 3)) == 3.0


def test_median_ranks_inf_last():
    assert median([1.0, math.inf, 2.0]) == 2.0
    assert median([1.0, 2.0, 3.0, math.inf]) == 2.5
    assert median([1.0, math.inf]) == math.inf


@pytest.mark.parametrize("bad, message", [([], "median of no values"), ([1.0, math.nan], "NaN")])
def test_median_refuses_no_values_and_nan(bad, message):
    with pytest.raises(ValueError, match=message):
        median(bad)


def test_spread_is_min_and_max():
    assert spread([3.0, -1.0, 2.5]) == (-1.0, 3.0)
    assert spread([4.0]) == (4.0, 4.0)
    with pytest.raises(ValueError, match="spread of no values"):
        spread([])


def test_the_mission_summary_prints_the_true_median_compute(capsys):
    from deploy.summary import print_summary

    summary = {
        "run": "r1",
        "scenario": "small",
        "pois_total": 2,
        "score": 1.0,
        "pois_credited": 2,
        "scoring_duration_s": 10.0,
        "mission_duration_s": 20.0,
        "collisions": 0,
        "min_separation_m": 3.0,
        "min_photographer_separation_m": 3.0,
        "compute_per_assignment_s": [0.9, 0.1, 0.5, 0.3],
        "planning_hover_per_assignment_s": [4.0, 1.0, 2.0, 3.0],
        "assignments": 4,
        "assignments_failed": 0,
        "planner": "scp",
        "end_reason": "done",
        "error": "",
        "exit_codes": {},
        "wall_time_s": 1.0,
    }
    print_summary(summary)
    out = capsys.readouterr().out
    assert "compute per assignment median 0.400 CPU s" in out  # (0.3 + 0.5) / 2, not 0.5
    assert "hovering for it 2.50 sim s" in out  # (2 + 3) / 2
