"""The collision and separation monitor against hand-computed values.

A drone is a sphere: it touches a box when the box's signed distance at its centre is below the
vehicle radius, and another drone when their centres are closer than two radii. Between two
consecutive states of a drone it flies the straight segment, and two drones are judged on their
closest approach while both move linearly. Every case has its distances (and the time of first
contact along the segment) worked out in the comment beside it; boundary cases use values exact
in binary so that "strictly below" is tested, not a rounding error.
"""

from __future__ import annotations

import math

import pytest

from protocol.geometry import OrientedBox
from protocol.messages import VehicleState
from sim.world.safety import CollisionEvent, SafetyMonitor

# x, y in [-5, 5], z in [0, 10].
CUBE = OrientedBox.from_size((0.0, 0.0, 5.0), (10.0, 10.0, 10.0), name="cube")
# 0.4 m thin along x: x in [-0.2, 0.2]; y in [-5, 5], z in [0, 10].
THIN = OrientedBox.from_size((0.0, 0.0, 5.0), (0.4, 10.0, 10.0), name="thin")
T_ABS = 1e-4  # [s] the contact search pins first contact far closer than this on these segments


def state(drone_id: str, t_s: float, p_W, in_air: bool = True) -> VehicleState:
    return VehicleState(
        t_s=t_s,
        drone_id=drone_id,
        p_W=tuple(float(c) for c in p_W),
        v_W=(0.0, 0.0, 0.0),
        q_BW=(1.0, 0.0, 0.0, 0.0),
        w_B=(0.0, 0.0, 0.0),
        armed=True,
        in_air=in_air,
    )


def fly(mon: SafetyMonitor, t_s: float, **positions) -> list[CollisionEvent]:
    """One state of each drone (underscores for dashes) at `t_s`, all in the air."""
    return mon.update([state(k.replace("_", "-"), t_s, p) for k, p in positions.items()])


def at(*xyz: float) -> tuple[float, ...]:
    return xyz


def pairs(events: list[CollisionEvent]) -> list[tuple[str, str]]:
    return [(e.drone_id, e.other) for e in events]


# --- drone against box, swept between states ---------------------------------------------------


def test_a_thin_box_between_two_states_is_one_collision_at_first_contact():
    # 15 m/s along x: x = -0.8 at t = 10.0, x = 0.7 at t = 10.1, both clear of the 0.4 m box by
    # more than the radius (0.6 and 0.5 m from its faces). The sphere first touches when x =
    # -0.2 - 0.3 = -0.5: 0.3 m into the 1.5 m segment, tau = 0.2, t = 10.02.
    mon = SafetyMonitor([THIN], vehicle_radius_m=0.3)
    assert fly(mon, 10.0, explorer_1=at(-0.8, 1.0, 5.0)) == []
    new = fly(mon, 10.1, explorer_1=at(0.7, 1.0, 5.0))
    assert pairs(new) == [("explorer-1", "thin")]
    assert new[0].t_s == pytest.approx(10.02, abs=T_ABS)
    assert new[0].p_W == pytest.approx((-0.5, 1.0, 5.0), abs=1e-3)
    # Past it and on: no contact, nothing more.
    assert fly(mon, 10.2, explorer_1=at(2.2, 1.0, 5.0)) == []
    assert len(mon.collisions) == 1


def test_entering_contact_with_a_box_is_one_collision_until_the_drone_leaves():
    mon = SafetyMonitor([CUBE], vehicle_radius_m=0.3)
    track = [
        (0.0, 5.5, []),  # 0.5 m from the +x face: clear
        (1.0, 5.2, [("explorer-1", "cube")]),  # 0.2 m < 0.3: contact began on the way in
        (2.0, 5.0, []),  # on the face (0 m): still the same contact
        (3.0, 4.0, []),  # 1 m inside (-1 m): still the same contact
        (4.0, 5.25, []),  # 0.25 m: still in contact
        (5.0, 5.5, []),  # 0.5 m: contact ends
        (6.0, 5.125, [("explorer-1", "cube")]),  # 0.125 m: in again -> a second collision
    ]
    for t_s, x, expected in track:
        assert pairs(fly(mon, t_s, explorer_1=at(x, 0.0, 5.0))) == expected, (t_s, x)
    # First contact at x = 5.3: 0.2 m into 5.5 -> 5.2 (tau 2/3), and into 5.5 -> 5.125 (tau 0.2 / 0.375).
    assert [c.t_s for c in mon.collisions] == pytest.approx([2.0 / 3.0, 5.0 + 0.2 / 0.375], abs=T_ABS)
    assert [c.p_W for c in mon.collisions] == [pytest.approx((5.3, 0.0, 5.0), abs=1e-3)] * 2


def test_a_drone_staying_inside_across_several_states_is_one_collision():
    mon = SafetyMonitor([CUBE], vehicle_radius_m=0.3)
    for k, t_s in enumerate((0.0, 0.02, 0.04, 0.06, 0.08)):
        fly(mon, t_s, photographer_1=at(3.0 - k, 0.0, 5.0))  # 2 m inside and going deeper
    assert pairs(mon.collisions) == [("photographer-1", "cube")]
    assert mon.collisions[0].t_s == 0.0  # already inside at its first state


def test_a_segment_grazing_the_grown_box_is_contact_and_one_passing_beside_it_is_not():
    # Along y at x = 5.25: 0.25 m from the +x face, within the radius, while beside it. The
    # sphere first touches the edge x = 5, y = -5: sqrt(0.25^2 + (y + 5)^2) = 0.3 at
    # y = -5 - sqrt(0.0275) = -5.16583, which is (8 - 5.16583) / 16 = 0.17714 into the segment.
    mon = SafetyMonitor([CUBE], vehicle_radius_m=0.3)
    fly(mon, 0.0, explorer_1=at(5.25, -8.0, 5.0))
    new = fly(mon, 1.0, explorer_1=at(5.25, 8.0, 5.0))
    assert pairs(new) == [("explorer-1", "cube")]
    assert new[0].t_s == pytest.approx((8.0 - 5.0 - math.sqrt(0.0275)) / 16.0, abs=T_ABS)
    assert new[0].p_W[1] == pytest.approx(-5.0 - math.sqrt(0.0275), abs=1e-3)
    # Parallel to the face at 0.35 m: never within 0.3 m.
    mon = SafetyMonitor([CUBE], vehicle_radius_m=0.3)
    fly(mon, 0.0, explorer_1=at(5.35, -8.0, 5.0))
    assert fly(mon, 1.0, explorer_1=at(5.35, 8.0, 5.0)) == []


def test_a_swept_box_edge_is_measured_as_a_sphere_not_as_the_grown_box():
    # The line x + y = 10.5 cuts the corner of the box grown by 0.3 m (it holds (5.25, 5.25)),
    # but passes |5 + 5 - 10.5| / sqrt(2) = 0.354 m from the edge x = y = 5: clear of the sphere.
    mon = SafetyMonitor([CUBE], vehicle_radius_m=0.3)
    fly(mon, 0.0, explorer_1=at(3.5, 7.0, 5.0))
    assert fly(mon, 1.0, explorer_1=at(7.0, 3.5, 5.0)) == []
    # The line x + y = 10.3 passes 0.3 / sqrt(2) = 0.212 m from it: contact.
    fly(mon, 2.0, explorer_1=at(3.3, 7.0, 5.0))
    assert pairs(fly(mon, 3.0, explorer_1=at(7.0, 3.3, 5.0))) == [("explorer-1", "cube")]


def test_contact_needs_a_distance_strictly_below_the_radius():
    mon = SafetyMonitor([CUBE], vehicle_radius_m=0.5)
    assert fly(mon, 0.0, explorer_1=at(5.5, 0.0, 5.0)) == []  # exactly 0.5 m: not contact
    assert fly(mon, 1.0, explorer_1=at(5.5, 0.0, 5.0)) == []  # hovering there: still not
    new = fly(mon, 2.0, explorer_1=at(5.4375, 0.0, 5.0))  # 0.4375 m: contact from just after t = 1
    assert pairs(new) == [("explorer-1", "cube")] and new[0].t_s == pytest.approx(1.0, abs=T_ABS)


def test_a_box_edge_is_measured_as_a_sphere_not_per_axis():
    # First states, judged where they are. 0.25 m beyond two faces at once: sqrt(0.25^2 +
    # 0.25^2) = 0.354 m from the edge, clear, although each axis alone is within the radius.
    assert fly(SafetyMonitor([CUBE], vehicle_radius_m=0.3), 0.0, explorer_1=at(5.25, 5.25, 5.0)) == []
    # 0.2 m beyond two faces: sqrt(0.08) = 0.283 m < 0.3.
    new = fly(SafetyMonitor([CUBE], vehicle_radius_m=0.3), 0.0, explorer_1=at(5.2, 5.2, 5.0))
    assert pairs(new) == [("explorer-1", "cube")]


def test_a_drone_on_the_ground_is_never_counted():
    # A drone parked at the foot of a structure (its base at z = 0) touches it by the distance
    # alone; on the ground it is not a collision.
    mon = SafetyMonitor([CUBE], vehicle_radius_m=0.3)
    for t_s in (0.0, 1.0, 2.0):
        assert mon.update([state("explorer-1", t_s, (5.1, 0.0, 0.0), in_air=False)]) == []
    # Lifting off in the same place is an entry into contact, at the first state in the air (the
    # way from the last state on the ground is not swept: it started on the ground).
    new = mon.update([state("explorer-1", 3.0, (5.1, 0.0, 0.0))])
    assert pairs(new) == [("explorer-1", "cube")] and new[0].t_s == 3.0
    assert len(mon.collisions) == 1


def test_landing_in_contact_ends_it_and_taking_off_again_is_a_new_collision():
    mon = SafetyMonitor([CUBE], vehicle_radius_m=0.3)
    assert len(mon.update([state("explorer-1", 0.0, (5.1, 0.0, 0.2))])) == 1
    assert mon.update([state("explorer-1", 1.0, (5.1, 0.0, 0.2), in_air=False)]) == []
    assert len(mon.update([state("explorer-1", 2.0, (5.1, 0.0, 0.2))])) == 1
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
        new = fly(SafetyMonitor([slab], vehicle_radius_m=0.3), 0.0, photographer_1=p)
        assert pairs(new) == ([("photographer-1", "slab")] if touching else []), p


def test_each_box_is_its_own_contact():
    near = OrientedBox.from_size((11.0, 0.0, 5.0), (1.0, 10.0, 10.0), name="post")  # x in [10.5, 11.5]
    mon = SafetyMonitor([CUBE, near], vehicle_radius_m=0.3)
    assert [e.other for e in fly(mon, 0.0, explorer_1=at(5.2, 0.0, 5.0))] == ["cube"]
    # 5.2 -> 10.3: out of the cube, into the post at x = 10.2 (tau 5.0 / 5.1).
    new = fly(mon, 1.0, explorer_1=at(10.3, 0.0, 5.0))
    assert [e.other for e in new] == ["post"] and new[0].t_s == pytest.approx(5.0 / 5.1, abs=T_ABS)
    assert [e.other for e in fly(mon, 2.0, explorer_1=at(10.4, 0.0, 5.0))] == []


def test_a_state_not_newer_than_the_last_is_ignored():
    mon = SafetyMonitor([THIN], vehicle_radius_m=0.3)
    fly(mon, 1.0, explorer_1=at(-0.8, 0.0, 5.0))
    # A late copy from before, on the far side: sweeping back to it would cross the box.
    assert fly(mon, 0.5, explorer_1=at(0.7, 0.0, 5.0)) == []
    assert fly(mon, 1.0, explorer_1=at(0.7, 0.0, 5.0)) == []
    assert mon.collisions == []


def test_a_forgotten_drone_starts_anew():
    mon = SafetyMonitor([THIN], vehicle_radius_m=0.3)
    fly(mon, 0.0, explorer_1=at(-0.8, 0.0, 5.0))
    mon.forget(["explorer-1"])
    assert fly(mon, 5.0, explorer_1=at(0.7, 0.0, 5.0)) == []  # no segment across the silence
    fly(mon, 5.1, explorer_1=at(0.1, 0.0, 5.0))  # in contact
    mon.forget(["explorer-1", "never-heard"])
    assert pairs(fly(mon, 5.2, explorer_1=at(0.1, 0.0, 5.0))) == [("explorer-1", "thin")]  # a new contact
    assert len(mon.collisions) == 2
