"""Each drone's recent truth states as a piecewise-linear track, sampled on a common timeline (pure).

The safety monitor judges drone-drone contact on the time both drones are known: between two
consecutive states a drone is taken to move in a straight line at constant speed, so on a
timeline that holds every state time of every drone, each pair of drones moves linearly between
two consecutive instants.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from protocol.messages import VehicleState

# How a drone counts on one interval of the timeline (`Track.sample`).
OUT = 0  # on the ground there, or not known: not judged
AT_END = 1  # it lifts off (or first appears) at the interval's end: judged at that instant only
SWEPT = 2  # in the air from start to end: judged all along


@dataclass
class Track:
    """A drone's truth states, oldest first, strictly increasing in time."""

    t_s: list[float] = field(default_factory=list)  # [s] sim time of each state
    p_W: list[tuple[float, float, float]] = field(default_factory=list)  # [m] [frame ENU]
    in_air: list[bool] = field(default_factory=list)

    def add(self, s: VehicleState) -> bool:
        """Append a state; False (and nothing kept) if it is not newer than the last one."""
        if self.t_s and s.t_s <= self.t_s[-1]:
            return False
        self.t_s.append(s.t_s)
        self.p_W.append(s.p_W)
        self.in_air.append(s.in_air)
        return True

    @property
    def last_s(self) -> float:
        return self.t_s[-1]

    def sample(self, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions (K+1, 3) at `times_s` (K+1 increasing instants that include every state time
        of this track between the first and the last instant) and how the drone counts on each of
        the K intervals between them (OUT, AT_END, SWEPT).

        A drone is SWEPT where both states around the interval are in the air; on the interval that
        ends at its take-off state (on the ground before, in the air there) or at the first state
        it was ever heard with, it counts AT_END: nothing is known of it before that instant."""
        t, air = np.asarray(self.t_s), np.asarray(self.in_air)
        p = np.asarray(self.p_W, float)
        pos = np.stack([np.interp(times_s, t, p[:, k]) for k in range(3)], axis=-1)
        ends = times_s[1:]
        after = np.searchsorted(t, ends, side="left")  # the state at or after each interval's end
        known = after < len(t)
        nxt = np.minimum(after, len(t) - 1)
        before = np.maximum(after - 1, 0)
        lands_on_state = known & (t[nxt] == ends) & air[nxt]
        swept = known & (after >= 1) & air[before] & air[nxt]
        at_end = lands_on_state & ((after == 0) | ~air[before])
        return pos, np.where(swept, SWEPT, np.where(at_end, AT_END, OUT))

    def keep_from(self, t_s: float) -> None:
        """Forget the states before the last one at or before `t_s` (the sweep is done up to there)."""
        k = max(int(np.searchsorted(self.t_s, t_s, side="right")) - 1, 0)
        del self.t_s[:k], self.p_W[:k], self.in_air[:k]
