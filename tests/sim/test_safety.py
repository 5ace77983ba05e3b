"""The collision and separation monitor against hand-computed values, and how the world feeds it.

A drone is a sphere: it touches a box when the box's signed distance at its centre is below the
vehicle radius, and another drone when their centres are closer than two radii. Every case below
has its distances worked out in the comment beside it; boundary cases use values exact in binary
so that "strictly below" is tested, not a rounding error.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from protocol import keys
from protocol.geometry import OrientedBox
from protocol.messages import VehicleState
from protocol.scenario import load_scenario
from sim.world.main import _STATE_TIMEOUT_S, World
from sim.world.safety import CollisionEvent, SafetyMonitor
from sim.world.scene import Scene
from tests.agents.fakes import FakeClock
from tests.fake_bus import FakeBus

SMALL = Path(__file__).resolve().parents[2] / "deploy" / "scenarios" / "small.json"

# x, y in [-5, 5], z in [0, 10].
CUBE = OrientedBox.from_size((0.0, 0.0, 5.0), (10.0, 10.0, 10.0), name="cube")


def at(*xyz: float) -> np.ndarray:
    return np.array(xyz, dtype=float)


def flying(**positions: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, bool]]:
    """Positions keyed by drone id (underscores for dashes), every drone in the air."""
    pos = {k.replace("_", "-"): v for k, v in positions.items()}
    return pos, {k: True for k in pos}


# --- drone against box -------------------------------------------------------------------------


def test_entering_contact_with_a_box_is_one_collision_until_the_drone_leaves():
    mon = SafetyMonitor([CUBE], vehicle_radius_m=0.3)
    track = [
        (0.0, 5.5, []),  # 0.5 m from the +x face: clear
        (1.0, 5.2, [("explorer-1", "cube")]),  # 0.2 m < 0.3: contact begins -> a collision
        (2.0, 5.0, []),  # on the face (0 m): still the same contact
        (3.0, 4.0, []),  # 1 m inside (-1 m): still the same contact
        (4.0, 5.25, []),  # 0.25 m: still in contact
        (5.0, 5.5, []),  # 0.5 m: contact ends
        (6.0, 5.125, [("explorer-1", "cube")]),  # 0.125 m: in again -> a second collision
    ]
    for t_s, x, expected in track:
        new = mon.update(t_s, *flying(explorer_1=at(x, 0.0, 5.0)))
        assert [(e.drone_id, e.other) for e in new] == expected, (t_s, x)
    assert mon.collisions == [
        CollisionEvent(1.0, "explorer-1", "cube", (5.2, 0.0, 5.0)),
        CollisionEvent(6.0, "explorer-1", "cube", (5.125, 0.0, 5.0)),
    ]


def test_contact_needs_a_distance_strictly_below_the_radius():
    mon = SafetyMonitor([CUBE], vehicle_radius_m=0.5)
    assert mon.update(0.0, *flying(explorer_1=at(5.5, 0.0, 5.0))) == []  # exactly 0.5 m: not contact
    assert len(mon.update(1.0, *flying(explorer_1=at(5.4375, 0.0, 5.0)))) == 1  # 0.4375 m


def test_a_box_edge_is_measured_as_a_sphere_not_per_axis():
    mon = SafetyMonitor([CUBE], vehicle_radius_m=0.3)
    # 0.25 m beyond two faces at once: sqrt(0.25^2 + 0.25^2) = 0.354 m from the edge, clear,
    # although each axis alone is within the radius.
    assert mon.update(0.0, *flying(explorer_1=at(5.25, 5.25, 5.0))) == []
    # 0.2 m beyond two faces: sqrt(0.08) = 0.283 m < 0.3.
    assert [e.other for e in mon.update(1.0, *flying(explorer_1=at(5.2, 5.2, 5.0)))] == ["cube"]


def test_a_drone_on_the_ground_is_never_counted():
    # A drone parked at the foot of a structure (its base at z = 0) touches it by the distance
    # alone; on the ground it is not a collision, and neither is a drone with no in-air flag.
    mon = SafetyMonitor([CUBE], vehicle_radius_m=0.3)
    p = {"explorer-1": at(5.1, 0.0, 0.0), "photographer-1": at(0.0, 5.1, 0.0)}  # 0.1 m from faces
    for t_s in (0.0, 1.0, 2.0):
        assert mon.update(t_s, p, {"explorer-1": False}) == []
    # Lifting off in the same place is an entry into contact.
    new = mon.update(3.0, p, {"explorer-1": True, "photographer-1": False})
    assert [(e.drone_id, e.other) for e in new] == [("explorer-1", "cube")]
    assert len(mon.collisions) == 1


def test_landing_in_contact_ends_it_and_taking_off_again_is_a_new_collision():
    mon = SafetyMonitor([CUBE], vehicle_radius_m=0.3)
    p = {"explorer-1": at(5.1, 0.0, 0.2)}
    assert len(mon.update(0.0, p, {"explorer-1": True})) == 1
    assert mon.update(1.0, p, {"explorer-1": False}) == []
    assert len(mon.update(2.0, p, {"explorer-1": True})) == 1
    assert len(mon.collisions) == 2


def test_a_yawed_box_is_measured_in_its_own_frame():
    # 10 m long, 2 m wide, turned 45 deg: its long axis runs along world (1, 1) / sqrt(2).
    slab = OrientedBox.from_size((0.0, 0.0, 5.0), (10.0, 2.0, 10.0), yaw_rad=math.pi / 4, name="slab")
    s = math.sqrt(0.5)
    cases = [
        # World (3, 3) is local (3 sqrt 2, 0) = (4.24, 0): inside. Unturned, it would be 2 m clear.
        (at(3.0, 3.0, 5.0), True),
        # World (4, 0) is local (2.83, -2.83): 1.83 m from the long face. Unturned: inside.
        (at(4.0, 0.0, 5.0), False),
        # Local (0, 1.2): 0.2 m off the long face, contact; local (0, 1.4): 0.4 m, clear.
        (at(-1.2 * s, 1.2 * s, 5.0), True),
        (at(-1.4 * s, 1.4 * s, 5.0), False),
    ]
    for p, touching in cases:
        mon = SafetyMonitor([slab], vehicle_radius_m=0.3)
        new = mon.update(0.0, *flying(photographer_1=p))
        assert [(e.drone_id, e.other) for e in new] == ([("photographer-1", "slab")] if touching else []), p


def test_each_box_is_its_own_contact():
    near = OrientedBox.from_size((11.0, 0.0, 5.0), (1.0, 10.0, 10.0), name="post")  # x in [10.5, 11.5]
    mon = SafetyMonitor([CUBE, near], vehicle_radius_m=0.3)
    assert [e.other for e in mon.update(0.0, *flying(explorer_1=at(5.2, 0.0, 5.0)))] == ["cube"]
    assert [e.other for e in mon.update(1.0, *flying(explorer_1=at(10.3, 0.0, 5.0)))] == ["post"]
    assert [e.other for e in mon.update(2.0, *flying(explorer_1=at(10.4, 0.0, 5.0)))] == []


# --- drone against drone -----------------------------------------------------------------------


def test_two_drones_closer_than_two_radii_collide_once():
    mon = SafetyMonitor([], vehicle_radius_m=0.25)  # contact below 0.5 m between centres
    steps = [
        (0.0, 0.5, []),  # exactly 0.5 m: not contact
        (1.0, 0.375, [("explorer-1", "photographer-1")]),  # entry; named in id order
        (2.0, 0.125, []),  # still in contact
        (3.0, 1.0, []),  # apart
        (4.0, 0.25, [("explorer-1", "photographer-1")]),  # a second collision
    ]
    for t_s, gap_m, expected in steps:
        new = mon.update(t_s, *flying(photographer_1=at(0.0, 0.0, 5.0), explorer_1=at(gap_m, 0.0, 5.0)))
        assert [(e.drone_id, e.other) for e in new] == expected, (t_s, gap_m)
    assert mon.collisions[0].p_W == (0.375, 0.0, 5.0)  # where the first-named drone was


def test_drones_on_the_ground_side_by_side_do_not_collide():
    mon = SafetyMonitor([], vehicle_radius_m=0.3)
    p = {"photographer-1": at(0.0, 0.0, 0.0), "photographer-2": at(0.2, 0.0, 0.0)}
    assert mon.update(0.0, p, {"photographer-1": False, "photographer-2": False}) == []
    assert mon.update(1.0, p, {"photographer-1": True, "photographer-2": False}) == []  # one up
    assert [(e.drone_id, e.other) for e in mon.update(2.0, p, {"photographer-1": True, "photographer-2": True})] == [
        ("photographer-1", "photographer-2")
    ]


# --- separation --------------------------------------------------------------------------------


def test_separation_covers_airborne_drones_only():
    mon = SafetyMonitor([], vehicle_radius_m=0.3)
    p = {
        "explorer-1": at(0.0, 0.0, 10.0),
        "photographer-1": at(3.0, 4.0, 10.0),  # 5 m from explorer-1
        "photographer-2": at(0.0, -6.0, 10.0),  # 6 m from explorer-1, sqrt(9 + 100) from p-1
        "photographer-3": at(3.0, 4.5, 10.0),
    }  # 0.5 m from photographer-1, but on the ground
    in_air = {"explorer-1": True, "photographer-1": True, "photographer-2": True, "photographer-3": False}
    assert mon.update(0.0, p, in_air) == []
    s = mon.samples[-1]
    assert s.t_s == 0.0
    assert s.min_m == pytest.approx(5.0)
    assert s.mean_m == pytest.approx((5.0 + 6.0 + math.sqrt(109.0)) / 3.0)
    assert s.min_photographers_m == pytest.approx(math.sqrt(109.0))  # explorer pairs excluded
    assert mon.min_separation_m == pytest.approx(5.0)
    assert mon.min_photographer_separation_m == pytest.approx(math.sqrt(109.0))


def test_the_minimum_separation_is_the_minimum_over_time():
    mon = SafetyMonitor([], vehicle_radius_m=0.3)
    mon.update(0.0, *flying(photographer_1=at(0.0, 0.0, 5.0), photographer_2=at(8.0, 0.0, 5.0)))
    mon.update(1.0, *flying(photographer_1=at(0.0, 0.0, 5.0), photographer_2=at(2.0, 0.0, 5.0)))
    mon.update(2.0, *flying(photographer_1=at(0.0, 0.0, 5.0), photographer_2=at(6.0, 0.0, 5.0)))
    assert [s.min_m for s in mon.samples] == pytest.approx([8.0, 2.0, 6.0])
    assert mon.min_separation_m == pytest.approx(2.0)
    assert mon.min_photographer_separation_m == pytest.approx(2.0)


def test_fewer_than_two_drones_in_the_air_give_no_separation():
    mon = SafetyMonitor([], vehicle_radius_m=0.3)
    mon.update(
        0.0,
        {"explorer-1": at(0.0, 0.0, 5.0), "photographer-1": at(1.0, 0.0, 0.0)},
        {"explorer-1": True, "photographer-1": False},
    )
    mon.update(1.0, {}, {})
    assert [(s.min_m, s.mean_m, s.min_photographers_m) for s in mon.samples] == [(math.inf,) * 3] * 2
    assert mon.min_separation_m == math.inf and mon.min_photographer_separation_m == math.inf
    # An explorer and a photographer give an overall minimum but no photographer minimum.
    mon.update(2.0, *flying(explorer_1=at(0.0, 0.0, 5.0), photographer_1=at(4.0, 0.0, 5.0)))
    assert mon.min_separation_m == pytest.approx(4.0)
    assert mon.min_photographer_separation_m == math.inf


# --- how the world feeds the monitor -----------------------------------------------------------


class WorldHarness:
    """A World over the small scenario, fed truth states by hand at wall times the test chooses."""

    def __init__(self) -> None:
        self.bus, self.clock = FakeBus(run="t-safety"), FakeClock()
        self.world = World(self.bus, Scene(load_scenario(SMALL)), self.clock, None)

    def send(
        self, drone_id: str, p_W: tuple[float, float, float], in_air: bool = True, key_id: str | None = None
    ) -> None:
        state = VehicleState(
            t_s=self.clock.t,
            drone_id=drone_id,
            p_W=p_W,
            v_W=(0.0, 0.0, 0.0),
            q_BW=(1.0, 0.0, 0.0, 0.0),
            w_B=(0.0, 0.0, 0.0),
            armed=True,
            in_air=in_air,
        )
        self.bus.deliver(keys.truth(self.bus.ns, key_id or drone_id), state)

    def step(self, wall_s: float) -> None:
        self.clock.t = wall_s  # speed 1: sim time follows the wall
        self.world.step(wall_s)

    @property
    def collisions(self) -> list[tuple[str, str]]:
        return [(c["drone_id"], c["other"]) for c in self.world.report()["collisions"]]


# The small scenario's block: x, y in [-6, 6], z in [0, 12].
TOUCHING_BLOCK = (6.1, 0.0, 5.0)  # 0.1 m from its +x face
CLEAR = (10.0, 0.0, 5.0)


def test_the_world_reports_a_collision_with_a_scenario_box():
    h = WorldHarness()
    h.send("explorer-1", CLEAR)
    h.step(0.0)
    h.send("explorer-1", TOUCHING_BLOCK)
    h.step(0.1)
    assert h.collisions == [("explorer-1", "block")]
    report = h.world.report()["collisions"][0]
    assert report["t_s"] == 0.1 and report["p_W"] == TOUCHING_BLOCK


def test_the_world_keeps_a_silent_drone_for_the_state_timeout_then_drops_it():
    h = WorldHarness()
    h.send("explorer-1", TOUCHING_BLOCK)
    h.send("photographer-1", (10.0, 0.0, 5.0))
    h.send("photographer-2", (10.0, 3.0, 5.0))  # 3 m from photographer-1
    h.step(0.0)
    assert h.collisions == [("explorer-1", "block")]
    # No more truth from anyone: within the timeout the last states stand (the contact goes on,
    # no second collision; the pair's separation is still measured) ...
    h.step(0.5 * _STATE_TIMEOUT_S)
    assert h.collisions == [("explorer-1", "block")]
    assert h.world.safety.samples[-1].min_photographers_m == pytest.approx(3.0)
    # ... beyond it they are dropped: a silent drone is not kept as airborne for separation.
    h.send("photographer-1", (10.0, 0.0, 5.0))  # only photographer-1 still talks
    h.step(1.5 * _STATE_TIMEOUT_S)
    assert h.world.safety.samples[-1].min_m == math.inf
    # A drone flying through where a silent one was last seen does not collide with that ghost.
    h.send("photographer-1", (10.0, 3.1, 5.0))  # 0.1 m from photographer-2's last position
    h.step(1.6 * _STATE_TIMEOUT_S)
    assert h.collisions == [("explorer-1", "block")]
    # Within the timeout the same fly-through would count (the world trusts the last second).
    h.send("photographer-1", (10.0, 0.0, 5.0))
    h.send("photographer-2", (10.0, 3.0, 5.0))
    h.step(2.0 * _STATE_TIMEOUT_S)
    h.send("photographer-1", (10.0, 2.9, 5.0))
    h.step(2.5 * _STATE_TIMEOUT_S)
    assert h.collisions[-1] == ("photographer-1", "photographer-2")


def test_a_gap_in_truth_longer_than_the_timeout_ends_a_contact():
    # Conservative on purpose: after a silence the world cannot tell whether the drone left and
    # came back, so a drone heard again in contact is counted again (over-counting, never missing).
    h = WorldHarness()
    h.send("explorer-1", TOUCHING_BLOCK)
    h.step(0.0)
    h.step(2.0 * _STATE_TIMEOUT_S)
    h.send("explorer-1", TOUCHING_BLOCK)
    h.step(2.1 * _STATE_TIMEOUT_S)
    assert h.collisions == [("explorer-1", "block")] * 2


def test_the_world_ignores_a_state_published_under_another_drones_key():
    h = WorldHarness()
    h.send("explorer-1", TOUCHING_BLOCK, key_id="photographer-1")
    h.step(0.0)
    assert h.collisions == [] and h.world.safety.samples[-1].min_m == math.inf


def test_the_world_does_not_count_a_drone_on_the_ground():
    h = WorldHarness()
    h.send("explorer-1", (6.1, 0.0, 0.0), in_air=False)  # parked at the foot of the block
    h.step(0.0)
    h.send("explorer-1", (6.1, 0.0, 0.0), in_air=False)
    h.step(0.1)
    assert h.collisions == []
