"""benchmarks.scp_tally: a failed SCP plan counts at its A* fallback's time and compute, a failed
A* plan is a failure (no inf, no ratio 0), medians keep every cluster; hand-computed values."""

from __future__ import annotations

import math

import pytest

from benchmarks.scp_tally import as_flown, median_or_none, tally


def row(
    name,
    ok=True,
    flight=10.0,
    out=8.0,
    compute=0.5,
    cpu=0.5,
    astar=30.0,
    astar_out=25.0,
    astar_compute=0.1,
    iterations=20,
):
    return {
        "name": name,
        "ok": ok,
        "flight_s": flight if ok else 0.0,
        "out_s": out if ok else 0.0,
        "compute_s": compute,
        "cpu_s": cpu,
        "iterations": iterations,
        "astar_s": astar,
        "astar_out_s": astar_out if astar is not None else None,
        "astar_compute_s": astar_compute,
    }


def test_a_failed_scp_plan_is_flown_on_the_fallback_at_its_time_and_both_computes():
    f = as_flown(row("c", ok=False, compute=1.5, cpu=1.4, astar=40.0, astar_out=33.0, astar_compute=0.2))
    assert f == {
        "by": "astar",
        "flight_s": 40.0,
        "out_s": 33.0,
        "compute_s": pytest.approx(1.7),
        "cpu_s": pytest.approx(1.6),
    }
    assert as_flown(row("c"))["by"] == "scp" and as_flown(row("c"))["flight_s"] == 10.0
    assert as_flown(row("c", ok=False, astar=None))["by"] is None


def test_failures_stay_in_the_medians():
    rows = [
        row("a", flight=10.0, astar=30.0, compute=0.2),
        row("b", flight=12.0, astar=30.0, compute=0.4),
        row("c", ok=False, compute=2.0, astar=40.0, astar_out=35.0, astar_compute=0.5),
        row("d", flight=14.0, astar=20.0, compute=0.3),
    ]
    t = tally(rows)
    assert (t["clusters"], t["scp_failed"], t["astar_failed"], t["unflyable"]) == (4, 1, 0, 0)
    assert t["flight_median_s"] == pytest.approx(13.0)  # 10 12 14 40: (12 + 14) / 2; without c it would be 12
    assert t["compute_median_s"] == pytest.approx(0.35)  # 0.2 0.3 0.4 2.5: (0.3 + 0.4) / 2
    assert t["compute_max_s"] == pytest.approx(2.5)
    assert t["astar_median_s"] == pytest.approx(30.0)  # 20 30 30 40
    # ratios 10/30, 12/30, 40/40 (the fallback flies A*'s own time: 1), 14/20
    assert t["ratio_median"] == pytest.approx((12 / 30 + 14 / 20) / 2)
    assert t["ratio_max"] == pytest.approx(1.0)
    assert t["ratio_out_median"] == pytest.approx(8 / 25)  # 0.32 0.32 0.32 and the fallback's 35/35 = 1
    assert t["ratio_refused"] == ""


def test_a_failed_astar_plan_is_a_failure_not_inf_and_gets_no_ratio():
    rows = [row("a", flight=10.0), row("b", flight=11.0), row("c", flight=12.0, astar=None)]
    t = tally(rows)
    assert t["astar_failed"] == 1 and t["unflyable"] == 0
    assert t["ratio_median"] is None and t["ratio_max"] is None and "c" in t["ratio_refused"]
    assert t["astar_median_s"] == 30.0  # 30 30 and a failure ranked last: the middle is 30
    assert t["flight_median_s"] == 11.0  # SCP flew all three
    assert not any(isinstance(v, float) and math.isinf(v) for v in t.values())


def test_a_cluster_nobody_can_fly_ranks_last_and_a_median_landing_on_it_is_none():
    rows = [row("a", flight=10.0), row("b", ok=False, astar=None), row("c", ok=False, astar=None)]
    t = tally(rows)
    assert (t["scp_failed"], t["astar_failed"], t["unflyable"]) == (2, 2, 2)
    assert t["flight_median_s"] is None and t["astar_median_s"] is None
    assert median_or_none([1.0, None, 3.0]) == 3.0
    assert median_or_none([1.0, 2.0, None, None]) is None  # the middle pair is (2, failure)
    assert median_or_none([]) is None


def test_no_clusters_is_reported_not_crashed():
    t = tally([])
    assert t["clusters"] == 0 and t["compute_median_s"] is None and t["ratio_refused"] == "no clusters"


def bench_row(set_name, name, **kw):
    r = row(name, **kw)
    r.update(
        set=set_name,
        status="converged" if r["ok"] else "max_iter",
        reason="" if r["ok"] else "not converged",
        collision_free=r["ok"],
        defect_m=1e-3,
        viol_m=0.0,
        viol_fov_deg=0.0,
        clearance_m=1.5,
        refinements=0,
        retries=0,
    )
    return r


def test_the_printed_table_puts_the_held_out_set_beside_the_tuned_one_with_its_failures():
    from benchmarks.scp_bench import set_table

    rows = [
        bench_row("tuned", "mbs/10/c00"),
        bench_row("tuned", "mbs/10/c01", flight=20.0),
        bench_row("held-out", "mbs/heldout/c00", ok=False, astar=50.0),
        bench_row("held-out", "mbs/heldout/c01", astar=None),
    ]
    lines = set_table(rows)
    assert lines[0].split() == ["tuned", "held-out"]
    cells = {line[:38].strip(): line[38:].split() for line in lines[1:]}  # label: one cell per set
    assert cells["clusters"] == ["2", "2"]
    assert cells["SCP failed (flown on the A* fallback)"] == ["0", "1"]
    assert cells["A* failed (no path)"] == ["0", "1"]
    assert cells["flight as flown [s] median"] == ["15.00", "30.00"]  # held-out: 50 (fallback) and 10: (10 + 50) / 2
    assert cells["SCP / A* flight median"] == ["0.500", "no", "ratio"]  # tuned: 10/30 and 20/30
    assert any("held-out: no SCP / A* ratio: A* found no path for 1: mbs/heldout/c01" in line for line in lines)
    assert any("held-out: SCP failed on mbs/heldout/c00" in line and "A* fallback's 50.00 s" in line for line in lines)
