"""The compute model: what a computation costs in sim time, whatever the host is doing.

Under the lockstep the sim waits for every process, so a plan would cost no flight time at all; a
real drone hovers while its onboard computer plans. The model charges the CPU seconds the
computation really used (its process's, measured by the kernel, so neither host load nor a paused
process changes them) times `ONBOARD_COMPUTE_FACTOR`: 1.0 says "the onboard computer is as fast as
one core of this host"; 2.0, half as fast.
"""

from __future__ import annotations

import os

ONBOARD_COMPUTE_FACTOR = 1.0  # [-] sim s charged per CPU s of this host

_CLK_TCK = os.sysconf("SC_CLK_TCK")


def process_cpu_s(pid: int) -> float:
    """CPU seconds (user + system) process `pid` has used so far; 0.0 if it is gone."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            stat = f.read()
    except OSError:
        return 0.0
    fields = stat[stat.rindex(b")") + 2 :].split()  # after "pid (comm) ": state is field 3
    return (int(fields[11]) + int(fields[12])) / _CLK_TCK  # utime, stime: fields 14 and 15


def charged_s(cpu_s: float, factor: float = ONBOARD_COMPUTE_FACTOR) -> float:
    """Sim seconds a computation of `cpu_s` CPU seconds costs onboard."""
    return cpu_s * factor
