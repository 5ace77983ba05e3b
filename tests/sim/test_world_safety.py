"""How the world feeds the safety monitor: every truth state it receives, as the bus delivers it.

The world's loop may run far slower than the autopilots publish (a busy host): it must judge
every state that arrived since its last iteration, so a drone that passes through a thin box, or
another drone, between two iterations is counted. Here the world's own `step` is driven by hand,
with truth states delivered on the bus at the autopilots' rate and the loop stepping only every
0.5 s of sim time.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from protocol import keys
from protocol.scenario import load_scenario
from sim.world.main import _STATE_TIMEOUT_S, World
from sim.world.scene import Scene
from tests.agents.fakes import FakeClock
from tests.fake_bus import FakeBus
from tests.sim.test_safety import state

SMALL = Path(__file__).resolve().parents[2] / "deploy" / "scenarios" / "small.json"
STATE_PERIOD_S = 0.02  # [s] the autopilots' truth rate (50 Hz)
SLOW_LOOP_S = 0.5  # [s] between two iterations of a world made slow
# A 0.4 m slab standing across y = 0 east of the small scenario's block: x in [11.8, 12.2].
SLAB = {"name": "thin-slab", "center_W": [12.0, 0.0, 5.0], "size_m": [0.4, 6.0, 10.0], "yaw_rad": 0.0}
SPEED_M_S = 15.0


def scenario_with(tmp_path: Path, *boxes: dict) -> Path:
    """The small scenario with extra obstacles."""
    raw = json.loads(SMALL.read_text())
    raw["obstacles"].extend({"label": "test only", **b} for b in boxes)
    path = tmp_path / "small-plus.json"
    path.write_text(json.dumps(raw))
    return path


class WorldHarness:
    """A World over a scenario, fed truth states by hand and stepped at times the test chooses."""

    def __init__(self, scenario: Path = SMALL) -> None:
        self.bus, self.clock = FakeBus(run="t-safety"), FakeClock()
        self.world = World(self.bus, Scene(load_scenario(scenario)), self.clock, None)

    def send(self, drone_id: str, t_s: float, p_W, in_air: bool = True, key_id: str | None = None) -> None:
        """A truth state of `drone_id` stamped `t_s`, delivered as the bus would."""
        self.bus.deliver(keys.truth(self.bus.ns, key_id or drone_id), state(drone_id, t_s, p_W, in_air))

    def step(self, wall_s: float) -> None:
        self.clock.t = wall_s  # speed 1: sim time follows the wall
        self.world.step(wall_s)

    def fly(self, flights: dict, duration_s: float, loop_s: float, every: int = 1) -> None:
        """Deliver each drone's states at the truth rate (`flights`: id -> position at time t; only
        every `every`-th state, as an overflowing inbox would) and step the world every `loop_s`."""
        n = round(duration_s / STATE_PERIOD_S)
        next_loop_s = 0.0
        for k in range(n + 1):
            t_s = k * STATE_PERIOD_S
            if k % every == 0 or k == n:
                for drone_id, where in flights.items():
                    self.send(drone_id, t_s, where(t_s))
            if t_s >= next_loop_s - 1e-9:
                self.step(t_s)
                next_loop_s += loop_s

    @property
    def collisions(self) -> list[tuple[str, str]]:
        return [(c["drone_id"], c["other"]) for c in self.world.report()["collisions"]]


def through_slab(t_s: float) -> tuple[float, float, float]:
    """East along y = 0 at 15 m/s from x = 7 (clear of the block) to x = 17, then hovering."""
    return (7.0 + SPEED_M_S * min(t_s, 10.0 / SPEED_M_S), 0.0, 5.0)


# --- positive controls: what a slow loop steps over is counted --------------------------------


def test_a_drone_through_a_thin_box_between_two_slow_loop_iterations_is_counted(tmp_path):
    h = WorldHarness(scenario_with(tmp_path, SLAB))
    h.fly({"explorer-1": through_slab}, duration_s=1.0, loop_s=SLOW_LOOP_S)
    # The loop ran at t = 0, 0.5, 1.0: the drone's latest states then were at x = 7, 14.5 and 17,
    # all clear of the slab; the states in between went through it.
    assert h.collisions == [("explorer-1", "thin-slab")]
    first = h.world.report()["collisions"][0]
    # First contact at x = 11.8 - 0.3 = 11.5, 4.5 m from the start: t = 0.3 s.
    assert first["t_s"] == pytest.approx(0.3, abs=1e-4)
    assert first["p_W"] == pytest.approx([11.5, 0.0, 5.0], abs=1e-3)


def into_slab_and_back(t_s: float) -> tuple[float, float, float]:
    """East at 15 m/s from x = 7 to the slab's middle (x = 12, at t = 1/3), straight back at
    15 m/s, hovering at x = 7 from t = 2/3."""
    return (max(7.0, 12.0 - SPEED_M_S * abs(t_s - 1.0 / 3.0)), 0.0, 5.0)


def test_a_drone_dipping_into_a_box_and_out_between_two_slow_loop_iterations_is_counted(tmp_path):
    # The loop's latest states (x = 7, 9.5 and 7 at t = 0, 0.5, 1.0) and the straight segments
    # between them never come near the slab: only the states in between show the dip.
    h = WorldHarness(scenario_with(tmp_path, SLAB))
    h.fly({"explorer-1": into_slab_and_back}, duration_s=1.0, loop_s=SLOW_LOOP_S)
    assert h.collisions == [("explorer-1", "thin-slab")]
    assert h.world.report()["collisions"][0]["t_s"] == pytest.approx(0.3, abs=1e-4)  # at x = 11.5


def test_states_lost_to_an_overflowing_inbox_are_spanned_by_the_sweep(tmp_path):
    # Only every 25th state arrives (0.5 s apart: x = 7, 14.5, 17): none is near the slab, and
    # the straight segment between the states that did arrive crosses it.
    h = WorldHarness(scenario_with(tmp_path, SLAB))
    h.fly({"explorer-1": through_slab}, duration_s=1.0, loop_s=SLOW_LOOP_S, every=25)
    assert h.collisions == [("explorer-1", "thin-slab")]
    assert h.world.report()["collisions"][0]["t_s"] == pytest.approx(0.3, abs=1e-4)


def test_two_drones_crossing_between_two_slow_loop_iterations_are_counted():
    # At right angles at 10 m/s, 0.2 m apart in height, crossing (20, -20) at t = 0.25; at every
    # iteration of the loop they are metres apart. The explorer comes within 0.6 m of the
    # photographer when sqrt(2 * (10 dt)^2 + 0.04) = 0.6: dt = 0.04, t = 0.21.
    h = WorldHarness()
    h.fly(
        {
            "explorer-1": lambda t: (17.5 + 10.0 * t, -20.0, 5.0),
            "photographer-1": lambda t: (20.0, -22.5 + 10.0 * t, 5.2),
        },
        duration_s=1.0,
        loop_s=SLOW_LOOP_S,
    )
    assert h.collisions == [("explorer-1", "photographer-1")]
    first = h.world.report()["collisions"][0]
    assert first["t_s"] == pytest.approx(0.21) and first["p_W"] == pytest.approx([19.6, -20.0, 5.0])
    assert h.world.report()["min_separation_m"] == pytest.approx(0.2)


# --- the world's other rules --------------------------------------------------------------

# The small scenario's block: x, y in [-6, 6], z in [0, 12].
TOUCHING_BLOCK = (6.1, 0.0, 5.0)  # 0.1 m from its +x face
CLEAR = (10.0, 0.0, 5.0)


def test_the_world_reports_a_collision_with_a_scenario_box():
    h = WorldHarness()
    h.send("explorer-1", 0.0, CLEAR)
    h.step(0.0)
    h.send("explorer-1", 0.1, TOUCHING_BLOCK)
    h.step(0.1)
    assert h.collisions == [("explorer-1", "block")]
    report = h.world.report()["collisions"][0]
    # First contact at x = 6.3: 3.7 m of the 3.9 m from CLEAR, flown in 0.1 s.
    assert report["t_s"] == pytest.approx(0.1 * 3.7 / 3.9, abs=1e-5)
    assert report["p_W"] == pytest.approx([6.3, 0.0, 5.0], abs=1e-3)


def test_a_silent_drone_is_judged_on_its_next_state_or_dropped_after_the_timeout():
    h = WorldHarness()
    h.send("photographer-1", 0.0, (10.0, 0.0, 5.0))
    h.send("photographer-2", 0.0, (10.0, 3.0, 5.0))  # 3 m from photographer-1
    h.step(0.0)
    assert h.world.safety.samples[-1].min_photographers_m == pytest.approx(3.0)
    # photographer-2 falls silent; photographer-1 flies to 0.1 m from where it was last seen.
    h.send("photographer-1", 0.5 * _STATE_TIMEOUT_S, (10.0, 2.9, 5.0))
    h.step(0.5 * _STATE_TIMEOUT_S)
    assert h.collisions == []  # not known yet: where photographer-2 is now is not known
    # Heard again within the timeout, where it was: its segment spans the silence, and the pair
    # was 0.1 m apart at t = 0.5 timeouts.
    h.send("photographer-2", 0.8 * _STATE_TIMEOUT_S, (10.0, 3.0, 5.0))
    h.step(0.8 * _STATE_TIMEOUT_S)
    assert h.collisions == [("photographer-1", "photographer-2")]
    # Silent beyond the timeout, photographer-2 is dropped: no contact with a ghost of it.
    h.send("photographer-1", 1.5 * _STATE_TIMEOUT_S, (10.0, 0.0, 5.0))
    h.step(1.5 * _STATE_TIMEOUT_S)
    h.send("photographer-1", 1.9 * _STATE_TIMEOUT_S, (10.0, 2.9, 5.0))  # 0.1 m from where photographer-2 was last seen
    h.step(1.9 * _STATE_TIMEOUT_S)
    assert h.collisions == [("photographer-1", "photographer-2")]
    assert h.world.safety.samples[-1].min_m == math.inf  # one drone known: no pair


def test_a_gap_in_truth_longer_than_the_timeout_ends_a_contact():
    # Conservative on purpose: after a silence the world cannot tell whether the drone left and
    # came back, so a drone heard again in contact is counted again (over-counting, never missing).
    h = WorldHarness()
    h.send("explorer-1", 0.0, TOUCHING_BLOCK)
    h.step(0.0)
    h.step(2.0 * _STATE_TIMEOUT_S)
    h.send("explorer-1", 2.1 * _STATE_TIMEOUT_S, TOUCHING_BLOCK)
    h.step(2.1 * _STATE_TIMEOUT_S)
    assert h.collisions == [("explorer-1", "block")] * 2


def test_the_world_ignores_a_state_published_under_another_drones_key():
    h = WorldHarness()
    h.send("explorer-1", 0.0, TOUCHING_BLOCK, key_id="photographer-1")
    h.step(0.0)
    assert h.collisions == [] and h.world.safety.samples == []


def test_the_world_does_not_count_a_drone_on_the_ground():
    h = WorldHarness()
    h.send("explorer-1", 0.0, (6.1, 0.0, 0.0), in_air=False)  # parked at the foot of the block
    h.step(0.0)
    h.send("explorer-1", 0.1, (6.1, 0.0, 0.0), in_air=False)
    h.step(0.1)
    assert h.collisions == []
    assert math.isinf(h.world.report()["min_separation_m"])
