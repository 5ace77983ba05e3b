"""benchmarks/mapping_cost.py runs, and its table says what its settings mean: a shorter range
keeps fewer returns, and inserting every k-th revolution costs a k-th of the core share."""

import re

import pytest

from benchmarks import mapping_cost


def test_the_table_has_a_row_per_setting_and_shorter_ranges_keep_fewer_returns(capsys):
    assert mapping_cost.main(["--scenarios", "mbs", "--revolutions", "4"]) == 0
    out = capsys.readouterr().out
    rows = [line.split() for line in out.splitlines() if re.match(r"^\s+\d+\s+\d+ m", line)]
    assert len(rows) == len(mapping_cost.SETTINGS)
    points = [float(r[5]) for r in rows]  # every, range, "m", voxel, "m", points, ...
    assert points[0] > points[1] > 0  # 100 m against 40 m
    every, ms, share = int(rows[3][0]), float(rows[3][6]), float(rows[3][7])
    assert every == 2 and abs(share - ms * 10 / 2 / 10) <= 1.0  # ms x 10 Hz / k, in % of a core


@pytest.mark.parametrize(
    "argv, flag", [(["--revolutions", "0"], "--revolutions"), (["--scenarios", "x"], "--scenarios")]
)
def test_bad_arguments_are_refused_in_one_line(capsys, argv, flag):
    with pytest.raises(SystemExit) as e:
        mapping_cost.main(argv)
    assert e.value.code == 2 and flag in capsys.readouterr().err.strip().splitlines()[-1]
