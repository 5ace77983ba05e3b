"""The pilot re-enters offboard when the autopilot falls back to hold while it streams."""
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
