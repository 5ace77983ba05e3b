"""The planner's yaw rate reaches the autopilot and is used there, link by link, by hand:
trajectory sample -> Pilot -> Vehicle.set_pva -> OffboardControl (raw SET_POSITION_TARGET_LOCAL_NED,
type mask 0: heading and rate given) -> autopilot decoding -> flight modes -> attitude controller
(yaw rate fed forward)."""

import json
import math
import threading

import numpy as np
import pytest

from agents.pilot import Pilot
from agents.trajectory import Run
from agents.vehicle import FlightMode, Setpoint
from agents.vehicle.offboard import OffboardControl, rate_type_mask

# A 20 m run east at 5 m altitude, turning from yaw 0 to 1 rad over the way, v_max 2, a_max 2:
# 1 s (1 m) of acceleration, 9 s of cruise. At t = 5 s: s = 1 + 2 * 4 = 9 m, yaw = 9/20 rad, and
# the yaw rate is (1 rad / 20 m) * 2 m/s = 0.1 rad/s.
RUN = Run(np.array([[0.0, 0.0, 5.0], [20.0, 0.0, 5.0]]), np.array([0.0, 1.0]), 2.0, 2.0)


def test_a_turning_run_samples_its_yaw_rate():
    sp = RUN.sample(5.0)
    assert np.allclose(sp.p_W, [9.0, 0.0, 5.0]) and np.allclose(sp.v_W, [2.0, 0.0, 0.0])
    assert sp.yaw_rad == pytest.approx(0.45) and sp.yaw_rate_rad_s == pytest.approx(0.1)


class StillClock:
    speed = 1.0

    def __init__(self) -> None:
        self.t = 0.0

    def now_s(self) -> float:
        return self.t


class RecordingVehicle:
    flight_mode, in_air = FlightMode.OFFBOARD, True

    def __init__(self) -> None:
        self.pva: list[tuple] = []
        self.seen = threading.Event()

    def set_position(self, p_W, yaw_rad) -> None:
        pass

    def set_pva(self, p_W, v_W, a_W, yaw_rad=None, yaw_rate_rad_s=None) -> None:
        self.pva.append((tuple(p_W), yaw_rad, yaw_rate_rad_s))
        self.seen.set()


def test_the_pilot_streams_the_yaw_rate_with_the_heading():
    clock, vehicle, stop = StillClock(), RecordingVehicle(), threading.Event()
    pilot = Pilot(vehicle, clock, stop, rate_hz=50.0)
    pilot.start(np.array([0.0, 0.0, 5.0]), 0.0)
    try:
        pilot.set_leg(RUN)  # at clock 0: the leg's t = 5 s is clock 5
        clock.t = 5.0
        vehicle.pva.clear()
        vehicle.seen.clear()
        assert vehicle.seen.wait(5.0), "the pilot sent no p+v+a setpoint"
    finally:
        stop.set()
        pilot.halt()
    p_W, yaw, rate = vehicle.pva[-1]
    assert p_W == pytest.approx((9.0, 0.0, 5.0))
    assert yaw == pytest.approx(0.45) and rate == pytest.approx(0.1)


class FakeOffboard:
    def __init__(self) -> None:
        self.pva = []

    def set_position_velocity_acceleration_ned(self, pos, vel, acc) -> None:
        self.pva.append((pos, vel, acc))


class FakeDirect:
    def __init__(self) -> None:
        self.sent = []

    def send_message(self, msg) -> None:
        self.sent.append(msg)


def offboard_control() -> OffboardControl:
    oc = OffboardControl.__new__(OffboardControl)  # no MAVSDK system: fake plugin and raw sender
    oc._offboard, oc._direct, oc._system, oc._sysid, oc._has_setpoint = FakeOffboard(), FakeDirect(), None, 1, False
    return oc


def test_a_pva_setpoint_carries_heading_and_rate_with_type_mask_zero():
    sp = Setpoint.pva((9.0, 0.0, 5.0), (2.0, 0.0, 0.0), (0.0, 0.0, 0.0), yaw_rad=0.45, yaw_rate_rad_s=0.1)
    assert (sp.yaw_rad, sp.yaw_rate_rad_s) == (0.45, 0.1)
    assert rate_type_mask(sp) == 0x0000  # nothing ignored: p, v, a, yaw and yaw rate all given
    assert rate_type_mask(Setpoint.pva((0, 0, 5), (0, 0, 0), (0, 0, 0), yaw_rate_rad_s=0.1)) == 0x0400
    assert rate_type_mask(Setpoint.position((0, 0, 5), yaw_rate_rad_s=0.1)) == 0x05F8
    oc = offboard_control()
    oc.set(sp)
    pos, vel, _acc = oc._offboard.pva[-1]
    # the plugin's 20 Hz repeats say "keep the heading command", so they do not drop the rate
    assert math.isnan(pos.yaw_deg) and math.isnan(vel.yaw_deg)
    assert (pos.north_m, pos.east_m, pos.down_m) == pytest.approx((0.0, 9.0, -5.0))
    f = json.loads(oc._direct.sent[-1].fields_json)
    assert f["type_mask"] == 0
    assert f["yaw"] == pytest.approx(math.pi / 2 - 0.45)  # NED heading from north, clockwise
    assert f["yaw_rate"] == pytest.approx(-0.1)  # about down
    assert (f["x"], f["y"], f["z"], f["vx"], f["vy"]) == pytest.approx((0.0, 9.0, -5.0, 0.0, 2.0))
