"""The SCP benchmark's figures per cluster set, failures included (pure).

A failed SCP plan is not dropped: the mission flies that cluster on its fallback, A* stop-and-go,
so the cluster counts at A*'s flight time, and at the compute spent on the failed plan plus A*'s.
A cluster A* finds no path for is an A* failure: it has no A* time and no SCP / A* ratio (never
inf, never 0). Medians rank a cluster nobody can fly after every time, and a median that lands
on one is None (printed as n/a): a failure is worse than any time, but not a number.
"""

from __future__ import annotations

import math

import numpy as np

from deploy.stats import median


def as_flown(row: dict) -> dict:
    """What the mission would spend on one cluster of the benchmark: `flight_s` and `out_s`
    (phases 1+2 / to the cluster and through it) of SCP, or of the A* fallback when SCP failed
    (None when A* has no path either), `compute_s` and `cpu_s` including the fallback's, and
    `by` ("scp", "astar" or None)."""
    astar_ok = row["astar_s"] is not None
    if row["ok"]:
        return {
            "by": "scp",
            "flight_s": row["flight_s"],
            "out_s": row["out_s"],
            "compute_s": row["compute_s"],
            "cpu_s": row["cpu_s"],
        }
    return {
        "by": "astar" if astar_ok else None,
        "flight_s": row["astar_s"],
        "out_s": row["astar_out_s"],
        "compute_s": row["compute_s"] + row["astar_compute_s"],
        "cpu_s": row["cpu_s"] + row["astar_compute_s"],
    }


def median_or_none(xs: list[float | None]) -> float | None:
    """Median with None (no time: a failure) ranked after every time; None if it lands there."""
    if not xs:
        return None
    m = median([math.inf if x is None else x for x in xs])
    return None if math.isinf(m) else m


def pct(xs: list[float], q: float) -> float | None:
    return float(np.percentile(np.asarray(xs, float), q)) if xs else None


def tally(rows: list[dict]) -> dict:
    """Figures of one cluster set: counts of failures, compute and flight medians as flown, the
    A* baseline's, and the SCP / A* flight ratio (median over clusters; None, with `ratio_refused`
    saying why, when A* failed on any cluster)."""
    flown = [as_flown(r) for r in rows]
    astar_failed = [r["name"] for r in rows if r["astar_s"] is None]
    comp = [f["compute_s"] for f in flown]
    out = {
        "clusters": len(rows),
        "scp_failed": sum(1 for r in rows if not r["ok"]),
        "astar_failed": len(astar_failed),
        "unflyable": sum(1 for f in flown if f["by"] is None),
        "compute_median_s": median(comp) if comp else None,
        "compute_p95_s": pct(comp, 95),
        "compute_max_s": max(comp) if comp else None,
        "cpu_median_s": median([f["cpu_s"] for f in flown]) if flown else None,
        "iterations_median": median([r["iterations"] for r in rows]) if rows else None,
        "flight_median_s": median_or_none([f["flight_s"] for f in flown]),
        "astar_median_s": median_or_none([r["astar_s"] for r in rows]),
        "ratio_median": None,
        "ratio_out_median": None,
        "ratio_max": None,
        "ratio_refused": "",
    }
    if not rows:
        out["ratio_refused"] = "no clusters"
    elif astar_failed:
        out["ratio_refused"] = f"A* found no path for {len(astar_failed)}: {', '.join(astar_failed)}"
    else:
        ratio = [f["flight_s"] / r["astar_s"] for f, r in zip(flown, rows)]
        out.update(
            ratio_median=median(ratio),
            ratio_max=max(ratio),
            ratio_out_median=median([f["out_s"] / r["astar_out_s"] for f, r in zip(flown, rows)]),
        )
    return out
