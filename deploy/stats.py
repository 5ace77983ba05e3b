"""The summary statistics the CLI and the benchmarks print (pure).

One definition of "median" for every figure we report: the true median, the mean of the two
middle values for an even count (the upper middle value alone flatters or hurts a two-run cell by
a whole run). No values is an error, not a number: the caller says what "none" means (n/a,
"failed"), so an empty list can never pass for a measurement.
"""

from __future__ import annotations

import math
from collections.abc import Iterable


def _values(xs: Iterable[float], what: str) -> list[float]:
    vals = [float(x) for x in xs]
    if not vals:
        raise ValueError(f"{what} of no values")
    if any(math.isnan(v) for v in vals):
        raise ValueError(f"{what} of values with a NaN")  # NaN has no place in an order
    return vals


def median(xs: Iterable[float]) -> float:
    """The median of `xs` (any order): the middle value, or the mean of the two middle values for
    an even count. +inf is allowed and sorts last (a failure ranked worse than any time).
    Raises ValueError for no values or a NaN."""
    vals = sorted(_values(xs, "median"))
    mid = len(vals) // 2
    return vals[mid] if len(vals) % 2 else (vals[mid - 1] + vals[mid]) / 2.0


def spread(xs: Iterable[float]) -> tuple[float, float]:
    """(min, max) of `xs`: the full range, not an interquartile one (with 3 runs a cell has no
    quartiles worth the name). Raises ValueError for no values or a NaN."""
    vals = _values(xs, "spread")
    return min(vals), max(vals)
