"""The pilot re-enters offboard when the autopilot falls back to hold while it streams, and
reports gaps in its setpoint stream."""

import logging
import threading
import time

import numpy as np

from agents.pilot import Pilot
from agents.vehicle import FlightMode


class FakeVehicle:
    def __init__(self, mode: FlightMode, in_air: bool = True) -> None:
        self.flight_mode, self.in_air, self.starts = mode, in_air, 0

    def offboard_start(self, initial=None) -> None:
        self.starts += 1
        self.flight_mode = FlightMode.OFFBOARD


def check(mode: FlightMode, in_air: bool = True) -> int:
    vehicle = FakeVehicle(mode, in_air)
    pilot = Pilot(vehicle, clock=None, stop=None)
    pilot._keep_offboard()
    pilot._keep_offboard()  # once back in offboard, nothing more to do
    return vehicle.starts


def test_hold_in_the_air_is_left_for_offboard_once():
    assert check(FlightMode.HOLD) == 1


def test_offboard_landing_and_the_ground_are_left_alone():
    assert check(FlightMode.OFFBOARD) == 0
    assert check(FlightMode.LAND) == 0
    assert check(FlightMode.HOLD, in_air=False) == 0


class StallingVehicle:
    """Sends return at once, except those numbered in `stall_on`, which take `stall_s` of wall time
    (the process starved). Keeps the wall time each send returned at, as the pilot times its gaps."""

    flight_mode, in_air = FlightMode.OFFBOARD, True

    def __init__(self, stall_on: tuple[int, ...], stall_s: float) -> None:
        self.sent, self.stall_on, self.stall_s = 0, stall_on, stall_s
        self.returned: list[float] = []

    def set_position(self, p_W, yaw_rad) -> None:
        self.sent += 1
        if self.sent in self.stall_on:
            time.sleep(self.stall_s)  # the stimulus: this send stalls the stream
        self.returned.append(time.monotonic())


class WallClock:
    speed = 4.0

    def now_s(self) -> float:
        return 4.0 * time.monotonic()


def test_a_stalled_setpoint_stream_is_counted_with_its_length(caplog):
    stop = threading.Event()
    vehicle = StallingVehicle(stall_on=(5, 12), stall_s=0.3)
    pilot = Pilot(vehicle, WallClock(), stop, rate_hz=50.0)
    with caplog.at_level(logging.WARNING, logger="agents.pilot"):
        pilot.start(np.array([0.0, 0.0, 5.0]), 0.0)
        deadline = time.monotonic() + 10.0
        while vehicle.sent < 20 and time.monotonic() < deadline:
            time.sleep(0.01)
        stop.set()
        pilot.halt()
    assert vehicle.sent >= 20, "the stream did not go on after the stall"
    # The two controlled 0.3 s stalls are counted and logged with their length. A busy host may add
    # gaps of its own, so the count is checked against the gaps the vehicle saw (every one over
    # 150 ms, give or take the 10 ms between the two clocks), not against exactly two.
    gaps = np.diff(vehicle.returned)
    assert pilot.stalls >= 2
    assert int(np.sum(gaps > 0.16)) <= pilot.stalls <= int(np.sum(gaps > 0.14)), (pilot.stalls, gaps)
    assert pilot.max_gap_s >= 0.3
    stalls_logged = [r.getMessage() for r in caplog.records if "setpoint stream stalled" in r.getMessage()]
    assert len(stalls_logged) == pilot.stalls
    assert sum(int(m.split("stalled ")[1].split(" ms")[0]) >= 300 for m in stalls_logged) >= 2, stalls_logged
