"""Giving way: hover at a spot while drones we owe the way stand in it, up to the patience.

A sub-machine of every flight step, over the pure checks of agents.planners.deconflict:

    WAITING --(nobody in the way)----------------------------> CLEAR
       |  --(the patience ran out, still someone)-------------> GAVE_UP
       `--(they wait for us in turn and we go first; only
           when the caller may fly round them)----------------> WENT_FIRST

It re-checks every RECHECK_S while it hovers. Having given up at a spot, the same wait there within
REWAIT_S ends at once (GAVE_UP): waiting again would help nobody. While it waits, the drone's
status names the drones it waits for (`FlightContext.giving_way_to`), which is how the others
learn that we wait for them.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from enum import Enum

import numpy as np

from agents.core.flight_context import FlightContext
from agents.planners.deconflict import DeconflictConfig, goes_first, patience_for
from protocol.messages import TrafficEntry

log = logging.getLogger(__name__)

RECHECK_S = 0.5  # [s] between two looks at the traffic while hovering
REWAIT_S = 5.0  # [s] after the patience ran out, the same spot is not waited at again this soon


class Outcome(Enum):
    WAITING = "waiting"
    CLEAR = "clear"
    GAVE_UP = "gave_up"
    WENT_FIRST = "went_first"


class GiveWay:
    """One drone's giving way under one config (its patience follows its place in the team)."""

    def __init__(self, fc: FlightContext, cfg: DeconflictConfig = DeconflictConfig()) -> None:
        self.fc = fc
        self.cfg = cfg
        self.patience_s = patience_for(fc.drone_id, fc.team, cfg)
        self.outcome = Outcome.CLEAR
        self.entries: list[TrafficEntry] = []  # the drones in the way at the last look
        self._blocking: Callable[[float], list[TrafficEntry]] = lambda now_s: []
        self._at = np.zeros(3)
        self._t0_s = self._next_s = 0.0
        self._may_go_first = False
        self._gave_up: tuple[np.ndarray, float] | None = None  # where and when the patience last ran out

    @property
    def went_first(self) -> bool:
        return self.outcome is Outcome.WENT_FIRST

    def begin(
        self,
        now_s: float,
        at_W: np.ndarray,
        yaw_rad: float,
        blocking: Callable[[float], list[TrafficEntry]],
        may_go_first: bool = False,
    ) -> Outcome:
        """Start waiting at `at_W` while `blocking(now)` names drones; the outcome so far (CLEAR
        or GAVE_UP at once, else WAITING: call `tick` until it is not)."""
        self._blocking, self._at, self._t0_s, self._may_go_first = (
            blocking,
            np.asarray(at_W, float),
            now_s,
            may_go_first,
        )
        self.entries = blocking(now_s)
        if not self.entries:
            return self._end(Outcome.CLEAR, now_s)
        gave_up = self._gave_up
        if gave_up is not None and now_s - gave_up[1] <= REWAIT_S and np.linalg.norm(self._at - gave_up[0]) < 0.5:
            return self._end(Outcome.GAVE_UP, now_s, remember=False)
        self.fc.waits += 1
        self.fc.leave_contract(f"giving way to {_names(self.entries)}")
        log.info("giving way to %s", _names(self.entries))
        self.fc.controls.hover(self._at, yaw_rad, now_s)
        return self._look(now_s)

    def tick(self, now_s: float) -> Outcome:
        if self.outcome is Outcome.WAITING and now_s >= self._next_s:
            self.entries = self._blocking(now_s)
            if not self.entries:
                log.info("way clear after %.1f s", now_s - self._t0_s)
                return self._end(Outcome.CLEAR, now_s)
            return self._look(now_s)
        return self.outcome

    def _look(self, now_s: float) -> Outcome:
        if now_s - self._t0_s >= self.patience_s:
            return self._end(Outcome.GAVE_UP, now_s)
        self.fc.giving_way_to = tuple(sorted(e.drone_id for e in self.entries))
        if self._may_go_first and goes_first(self.fc.drone_id, self.entries, self.cfg):
            log.info("%s waiting for us in turn; going first", _names(self.entries))
            return self._end(Outcome.WENT_FIRST, now_s)
        self._next_s = now_s + RECHECK_S
        self.outcome = Outcome.WAITING
        return self.outcome

    def _end(self, outcome: Outcome, now_s: float, remember: bool = True) -> Outcome:
        self.outcome = outcome
        self.fc.giving_way_to = ()
        if outcome is not Outcome.CLEAR:
            if outcome is Outcome.GAVE_UP and remember:
                self._gave_up = (self._at.copy(), now_s)
        else:
            self.entries = []
        return outcome


def _names(entries: list[TrafficEntry]) -> str:
    return ", ".join(e.drone_id for e in entries)
