"""The monitor's drone-drone contact and separation, judged on closest approach, by hand.

Two drones are in contact when their centres are closer than two radii. Between their states they
move linearly, so the pair is judged on the closest approach over the time both are known, not
on snapshots: two drones that cross between their states are counted.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.world.safety import SafetyMonitor
from sim.world.tracks import AT_END, OUT, SWEPT, Track
from tests.sim.test_safety import T_ABS, at, fly, pairs, state


def test_two_drones_crossing_between_their_states_collide_at_first_contact():
    # At right angles, 0.2 m apart at tau = 0.5 of [0, 1]; the states are 1.42 m apart at both
    # ends. b - a = (1 - 2t, 2t - 1, 0.2): within 0.6 m from 2 (2t - 1)^2 = 0.32, t = 0.3.
    mon = SafetyMonitor([], vehicle_radius_m=0.3)
    assert fly(mon, 0.0, explorer_1=at(-1.0, 0.0, 5.0), photographer_1=at(0.0, -1.0, 5.2)) == []
    new = fly(mon, 1.0, explorer_1=at(1.0, 0.0, 5.0), photographer_1=at(0.0, 1.0, 5.2))
    assert pairs(new) == [("explorer-1", "photographer-1")]
    assert new[0].t_s == pytest.approx(0.3) and new[0].p_W == pytest.approx((-0.4, 0.0, 5.0))
    assert mon.min_separation_m == pytest.approx(0.2)
    assert mon.samples[-1].min_m == pytest.approx(0.2)  # the closest approach, not the ends
    assert mon.samples[-1].mean_m == pytest.approx(math.sqrt(2.04))  # at the end: (1, -1, 0.2)


def test_drones_with_their_own_time_stamps_are_compared_at_the_same_instants():
    # The same crossing at 2 m/s, a(t) = (-1 + 2t, 0, 5) and b(t) = (0, 2t - 1, 5.2), but each
    # drone's states at its own instants (a at 0, 1, 2; b at 0.25, 0.75, 1.25): interpolated
    # at each other's instants, the first contact is again at t = 0.3.
    mon = SafetyMonitor([], vehicle_radius_m=0.3)
    a = [state("explorer-1", t, (-1.0 + 2.0 * t, 0.0, 5.0)) for t in (0.0, 1.0, 2.0)]
    b = [state("photographer-1", t, (0.0, 2.0 * t - 1.0, 5.2)) for t in (0.25, 0.75, 1.25)]
    new = mon.update(a + b)
    assert pairs(new) == [("explorer-1", "photographer-1")] and new[0].t_s == pytest.approx(0.3)
    assert mon.min_separation_m == pytest.approx(0.2)


def test_a_pair_is_judged_only_once_both_are_known_at_that_time():
    # b's states lag: the crossing at t = 0.3 is judged once b is heard past it.
    mon = SafetyMonitor([], vehicle_radius_m=0.3)
    mon.update([state("photographer-1", 0.0, (0.0, -1.0, 5.2))])
    assert mon.update([state("explorer-1", t, (-1.0 + 2.0 * t, 0.0, 5.0)) for t in (0.0, 0.5, 1.0)]) == []
    new = mon.update([state("photographer-1", 1.0, (0.0, 1.0, 5.2))])
    assert pairs(new) == [("explorer-1", "photographer-1")] and new[0].t_s == pytest.approx(0.3)


def test_parallel_drones_not_touching_never_collide():
    # Side by side 0.7 m apart (contact below 0.6 m), 15 m/s, states every 0.02 s.
    mon = SafetyMonitor([], vehicle_radius_m=0.3)
    for k in range(10):
        fly(mon, 0.02 * k, photographer_1=at(0.3 * k, 0.0, 5.0), photographer_2=at(0.3 * k, 0.7, 5.0))
    assert mon.collisions == []
    assert mon.min_photographer_separation_m == pytest.approx(0.7)


def test_two_drones_closer_than_two_radii_collide_once():
    mon = SafetyMonitor([], vehicle_radius_m=0.25)  # contact below 0.5 m between centres
    steps = [
        (0.0, 0.5, []),  # exactly 0.5 m: not contact
        (1.0, 0.375, [("explorer-1", "photographer-1")]),  # entry (from just after t = 0); in id order
        (2.0, 0.125, []),  # still in contact
        (3.0, 1.0, []),  # apart
        (4.0, 0.25, [("explorer-1", "photographer-1")]),  # a second collision
    ]
    for t_s, gap_m, expected in steps:
        new = fly(mon, t_s, photographer_1=at(0.0, 0.0, 5.0), explorer_1=at(gap_m, 0.0, 5.0))
        assert pairs(new) == expected, (t_s, gap_m)
    # Gap 1 - 0.75 tau on [3, 4]: 0.5 at tau = 2/3; where the first-named drone was then.
    assert [c.t_s for c in mon.collisions] == pytest.approx([0.0, 3.0 + 2.0 / 3.0], abs=T_ABS)
    assert mon.collisions[1].p_W == pytest.approx((0.5, 0.0, 5.0))


def test_drones_on_the_ground_side_by_side_do_not_collide():
    mon = SafetyMonitor([], vehicle_radius_m=0.3)
    p1, p2 = (0.0, 0.0, 0.0), (0.2, 0.0, 0.0)
    assert mon.update([state("photographer-1", 0.0, p1, False), state("photographer-2", 0.0, p2, False)]) == []
    assert mon.update([state("photographer-1", 1.0, p1), state("photographer-2", 1.0, p2, False)]) == []  # one up
    new = mon.update([state("photographer-1", 2.0, p1), state("photographer-2", 2.0, p2)])
    assert pairs(new) == [("photographer-1", "photographer-2")] and new[0].t_s == 2.0  # at its take-off


# --- separation --------------------------------------------------------------------------------


def test_separation_covers_airborne_drones_only():
    mon = SafetyMonitor([], vehicle_radius_m=0.3)
    states = [
        state("explorer-1", 0.0, (0.0, 0.0, 10.0)),
        state("photographer-1", 0.0, (3.0, 4.0, 10.0)),  # 5 m from explorer-1
        state("photographer-2", 0.0, (0.0, -6.0, 10.0)),  # 6 m from explorer-1, sqrt(9 + 100) from p-1
        state("photographer-3", 0.0, (3.0, 4.5, 10.0), in_air=False),  # 0.5 m from p-1, on the ground
    ]
    assert mon.update(states) == []
    s = mon.samples[-1]
    assert s.t_s == 0.0
    assert s.min_m == pytest.approx(5.0)
    assert s.mean_m == pytest.approx((5.0 + 6.0 + math.sqrt(109.0)) / 3.0)
    assert s.min_photographers_m == pytest.approx(math.sqrt(109.0))  # explorer pairs excluded
    assert mon.min_separation_m == pytest.approx(5.0)
    assert mon.min_photographer_separation_m == pytest.approx(math.sqrt(109.0))


def test_the_minimum_separation_is_the_closest_approach_over_time():
    mon = SafetyMonitor([], vehicle_radius_m=0.3)
    fly(mon, 0.0, photographer_1=at(0.0, 0.0, 5.0), photographer_2=at(8.0, 1.0, 5.0))
    fly(mon, 1.0, photographer_1=at(0.0, 0.0, 5.0), photographer_2=at(4.0, 1.0, 5.0))
    # From x = 4 to x = -4 at y = 1: 1 m at mid-interval, sqrt(17) at both ends.
    fly(mon, 2.0, photographer_1=at(0.0, 0.0, 5.0), photographer_2=at(-4.0, 1.0, 5.0))
    assert [s.t_s for s in mon.samples] == [0.0, 1.0, 2.0]
    assert [s.min_m for s in mon.samples] == pytest.approx([math.sqrt(65.0), math.sqrt(17.0), 1.0])
    assert mon.samples[-1].mean_m == pytest.approx(math.sqrt(17.0))
    assert mon.min_separation_m == pytest.approx(1.0)
    assert mon.min_photographer_separation_m == pytest.approx(1.0)


def test_fewer_than_two_drones_in_the_air_give_no_separation():
    mon = SafetyMonitor([], vehicle_radius_m=0.3)
    mon.update([state("explorer-1", 0.0, (0.0, 0.0, 5.0)), state("photographer-1", 0.0, (1.0, 0.0, 0.0), False)])
    mon.update([state("explorer-1", 1.0, (0.0, 0.0, 5.0)), state("photographer-1", 1.0, (1.0, 0.0, 0.0), False)])
    assert [(s.min_m, s.mean_m, s.min_photographers_m) for s in mon.samples] == [(math.inf,) * 3] * 2
    assert mon.min_separation_m == math.inf and mon.min_photographer_separation_m == math.inf
    # An explorer and a photographer give an overall minimum but no photographer minimum.
    fly(mon, 2.0, explorer_1=at(0.0, 0.0, 5.0), photographer_1=at(4.0, 0.0, 5.0))
    assert mon.min_separation_m == pytest.approx(4.0)
    assert mon.min_photographer_separation_m == math.inf


def test_a_track_is_sampled_linearly_and_counts_from_its_first_state_in_the_air():
    track = Track()
    for t_s, x, up in ((1.0, 0.0, False), (2.0, 0.0, True), (3.0, 4.0, True)):
        assert track.add(state("explorer-1", t_s, (x, 0.0, 5.0), up))
    assert not track.add(state("explorer-1", 3.0, (9.0, 0.0, 5.0)))  # not newer: not kept
    times = np.array([0.0, 1.0, 1.5, 2.0, 2.5, 3.0])
    pos, how = track.sample(times)
    assert pos[:, 0] == pytest.approx([0.0, 0.0, 0.0, 0.0, 2.0, 4.0])  # held before its first state
    # [0, 1]: ends at its first state, on the ground; [1, 1.5]: on the ground; [1.5, 2]: ends at
    # its take-off state; [2, 2.5] and [2.5, 3]: in the air throughout.
    assert how.tolist() == [OUT, OUT, AT_END, SWEPT, SWEPT]
    track.keep_from(2.7)
    assert track.t_s == [2.0, 3.0]


def test_the_closest_approach_is_reported_with_its_instant_and_pair_on_aligned_states():
    # Two photographers crossing, each heard at its own instants (a at 0, 1, 2; b at 0.25, 0.75,
    # 1.25): a(t) = (-1 + 2t, 0, 5), b(t) = (0, 2t - 1, 5.2), b - a = (1 - 2t, 2t - 1, 0.2) is
    # shortest at t = 0.5, 0.2 m. Compared state by state instead (a at 1 against b at 0.75 or
    # 1.25) the nearest would be 0.54 m, at a time neither drone was there.
    mon = SafetyMonitor([], vehicle_radius_m=0.05)
    a = [state("photographer-2", t, (-1.0 + 2.0 * t, 0.0, 5.0)) for t in (0.0, 1.0, 2.0)]
    b = [state("photographer-1", t, (0.0, 2.0 * t - 1.0, 5.2)) for t in (0.25, 0.75, 1.25)]
    mon.update(a + b)
    closest = mon.closest_photographers
    assert closest is not None and closest.pair == ("photographer-1", "photographer-2")
    assert closest.t_s == pytest.approx(0.5) and closest.distance_m == pytest.approx(0.2)
    assert mon.closest == closest and mon.min_photographer_separation_m == pytest.approx(0.2)


def test_an_explorer_pair_closer_than_the_photographers_is_the_overall_closest_only():
    mon = SafetyMonitor([], vehicle_radius_m=0.05)
    fly(
        mon,
        0.0,
        explorer_1=at(0.0, 0.0, 5.0),
        explorer_2=at(1.0, 0.0, 5.0),
        photographer_1=at(0.0, 9.0, 5.0),
        photographer_2=at(5.0, 9.0, 5.0),
    )
    fly(
        mon,
        1.0,
        explorer_1=at(0.0, 0.0, 5.0),
        explorer_2=at(2.0, 0.0, 5.0),
        photographer_1=at(0.0, 9.0, 5.0),
        photographer_2=at(6.0, 9.0, 5.0),
    )
    assert mon.closest is not None and mon.closest.pair == ("explorer-1", "explorer-2")
    assert mon.closest.distance_m == pytest.approx(1.0) and mon.closest.t_s == pytest.approx(0.0)
    cp = mon.closest_photographers
    assert cp is not None and cp.pair == ("photographer-1", "photographer-2") and cp.distance_m == pytest.approx(5.0)
