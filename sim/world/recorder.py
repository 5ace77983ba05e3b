"""The mission recorder: ground-truth trajectories and world events, streamed to JSON-lines files.

`recording.jsonl` holds one object per line: {"t_s", "kind": "state" | "event", ...}; states are
sampled at `state_period_s` of sim time per drone. Lines are flushed as they are written, so a
killed world loses at most the last line.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from protocol.messages import VehicleState


@dataclass
class FlightTimes:
    """When each drone first left the ground and last came back, with distance flown."""

    takeoff_s: dict[str, float] = field(default_factory=dict)
    landing_s: dict[str, float] = field(default_factory=dict)
    distance_m: dict[str, float] = field(default_factory=dict)
    _last: dict[str, VehicleState] = field(default_factory=dict)

    def update(self, s: VehicleState) -> None:
        prev = self._last.get(s.drone_id)
        if s.in_air and s.drone_id not in self.takeoff_s:
            self.takeoff_s[s.drone_id] = s.t_s
        if prev is not None:
            if prev.in_air and not s.in_air:
                self.landing_s[s.drone_id] = s.t_s
            self.distance_m[s.drone_id] = self.distance_m.get(s.drone_id, 0.0) + math.dist(prev.p_W, s.p_W)
        self._last[s.drone_id] = s


class Recorder:
    def __init__(self, out_dir: Path | None, state_period_s: float = 0.2) -> None:
        self._file: IO[str] | None = None
        if out_dir is not None:
            out_dir.mkdir(parents=True, exist_ok=True)
            self._file = open(out_dir / "recording.jsonl", "a", encoding="utf-8")
        self._period_s = state_period_s
        self._next_state_s: dict[str, float] = {}

    def state(self, s: VehicleState) -> None:
        if s.t_s < self._next_state_s.get(s.drone_id, -math.inf):
            return
        self._next_state_s[s.drone_id] = s.t_s + self._period_s
        self._write(
            {
                "t_s": round(s.t_s, 3),
                "kind": "state",
                "drone_id": s.drone_id,
                "p_W": [round(x, 3) for x in s.p_W],
                "v_W": [round(x, 3) for x in s.v_W],
                "q_BW": [round(x, 5) for x in s.q_BW],
                "in_air": s.in_air,
            }
        )

    def event(self, t_s: float, what: str, **details: Any) -> None:
        self._write({"t_s": round(t_s, 3), "kind": "event", "event": what, **details})

    def _write(self, obj: dict) -> None:
        if self._file is not None:
            self._file.write(json.dumps(obj) + "\n")
            self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
