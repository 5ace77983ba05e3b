"""The OpenSCvx comparison of scp_bench: without OpenSCvx it says the figure is a recorded one and
where it came from; with it (a stand-in module here) it runs the cases side by side, and a case
OpenSCvx cannot solve is reported, not raised."""

from __future__ import annotations

import sys
import types

import pytest

from agents.planners.scp import ScpConfig
from benchmarks import openscvx_phase1
from benchmarks.scp_bench import openscvx_lines


def test_without_openscvx_the_recorded_figure_is_printed_as_recorded(monkeypatch):
    monkeypatch.setitem(sys.modules, "openscvx", None)  # makes `import openscvx` raise ImportError
    ox, why = openscvx_phase1.load_openscvx()
    assert ox is None and "ModuleNotFoundError" in why
    lines, rows = openscvx_lines(ScpConfig())
    assert rows == [] and len(lines) == 1
    assert "not installed" in lines[0] and "recorded ones, not measured in this run" in lines[0]
    assert "OpenSCvx 0.5.2, 12 nodes" in lines[0] and "0.59-0.67 s" in lines[0] and "FACTS.md" in lines[0]
    assert "December 2026" in lines[0]


def test_with_openscvx_every_case_runs_side_by_side_and_a_failure_is_a_row(monkeypatch):
    fake = types.ModuleType("openscvx")
    monkeypatch.setitem(sys.modules, "openscvx", fake)
    calls = []

    def solve_case(ox, case, cfg):
        assert ox is fake and cfg.half_fov_y_rad == pytest.approx(0.39269908)  # the cases' 22.5 deg
        calls.append(case["name"])
        if len(calls) == 2:
            raise RuntimeError("QOCO: infeasible")
        return {
            "name": case["name"],
            "converged": True,
            "compute_s": 0.5,
            "init_s": 9.0,
            "iterations": 20,
            "t_f_s": 5.0,
        }

    monkeypatch.setattr(openscvx_phase1, "solve_case", solve_case)
    lines, rows = openscvx_lines(ScpConfig())
    assert len(calls) == 5 and len(rows) == 5
    assert "run side by side" in lines[0]
    assert sum("ERROR RuntimeError: QOCO: infeasible" in line for line in lines) == 1
    assert lines[-1].startswith("openscvx: compute median 0.500 s over 4 cases, 1 of 5 failed")
