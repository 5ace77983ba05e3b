"""The results folder's plots, from the GCS ledger and the world report (matplotlib, no display).

- score.png: the score over sim time (each POI's best delivered quality, summed, over N_I)
- utilization.png: per drone, the time spent in each reported phase
- separation.png: minimum and mean distance between airborne drones over time
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: no display on CI or over ssh
import matplotlib.pyplot as plt  # noqa: E402

from protocol.separation import NEAR_MISS_M, R_SEP_M  # noqa: E402

_PHASE_COLOURS = {
    "exploring": "tab:green",
    "to_cluster": "tab:blue",
    "in_cluster": "tab:orange",
    "returning": "tab:purple",
}


def score_over_time(ledger: dict, pois_total: int) -> tuple[list[float], list[float]]:
    """(times, score) steps: every improvement of any POI's best quality, in time order."""
    gains = []
    for poi in ledger.get("pois", []):
        previous = 0.0
        for t, q in poi.get("history", []):
            gains.append((t, q - previous))
            previous = q
    gains.sort()
    times, scores, total = [0.0], [0.0], 0.0
    for t, dq in gains:
        total += dq
        times.append(t)
        scores.append(total / pois_total if pois_total else 0.0)
    return times, scores


def write_plots(out_dir: Path, ledger: dict, world: dict, pois_total: int, title: str) -> list[Path]:
    written = []
    times, scores = score_over_time(ledger, pois_total)
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.step(times, scores, where="post")
    ax.set(xlabel="sim time [s]", ylabel="score", ylim=(0, 1.05), title=f"{title}: score over time")
    ax.grid(alpha=0.3)
    written.append(_save(fig, out_dir / "score.png"))

    drones = ledger.get("drones", {})
    fig, ax = plt.subplots(figsize=(7, 0.5 + 0.5 * max(len(drones), 1)))
    for row, (drone, rec) in enumerate(sorted(drones.items())):
        left = 0.0
        for phase, colour in _PHASE_COLOURS.items():
            width = rec.get("work_s", {}).get(phase, 0.0)
            if width > 0:
                ax.barh(row, width, left=left, color=colour, label=phase)
                left += width
    ax.set_yticks(range(len(drones)), sorted(drones))
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles))
    if unique:
        ax.legend(unique.values(), unique.keys(), loc="lower right", fontsize="small")
    ax.set(xlabel="work time [s]", title=f"{title}: per-drone work by phase")
    written.append(_save(fig, out_dir / "utilization.png"))

    series = world.get("separation_series", [])
    fig, ax = plt.subplots(figsize=(7, 3.5))
    if series:
        t = [row[0] for row in series]
        for col, label in ((1, "min, all drones"), (2, "mean, all drones"), (3, "min, photographers")):
            ax.plot(t, [row[col] if row[col] is not None else float("nan") for row in series], label=label)
        for level, style, label in ((R_SEP_M, "--", "R_sep (planned)"), (NEAR_MISS_M, ":", "near miss")):
            ax.axhline(level, color="tab:red", linestyle=style, linewidth=1.0, label=f"{label}, {level:g} m")
        ax.legend(fontsize="small")
    ax.set(xlabel="sim time [s]", ylabel="separation [m]", title=f"{title}: separation of airborne drones")
    ax.grid(alpha=0.3)
    written.append(_save(fig, out_dir / "separation.png"))
    return written


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
