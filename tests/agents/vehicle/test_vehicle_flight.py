"""The whole flight through the real MAVSDK client against a standalone autopilot process.

One autopilot process and one connected Vehicle for the module; the tests run in order and each
leaves the vehicle where the next one starts (connect -> telemetry -> arm -> take-off ->
offboard position / velocity / p+v+a -> stop -> land), as an agent would fly it.

Both ways of meeting the autopilot are flown: the 6-DoF vehicle listens on a port it bound and
reported (how the launcher connects its agents), the point mass sends to a port the client
listens on (the PX4 convention outside clients and the attach examples use).
"""

import math
import time

import numpy as np
import pytest

from agents.vehicle import FlightError, FlightMode, FlightResult, Setpoint, Vehicle
from protocol.clock import SimClock
from sim.autopilot.launch import StandaloneAutopilot

from px4_port import unused_udp_port

pytestmark = pytest.mark.timeout(60)

START = (4.0, -3.0, 0.0)
START_YAW_DEG = 30.0
TAKEOFF_ALT_M = 3.0


# The default 6-DoF vehicle in real time, and the point mass at twice real time.
MODELS = [("rigid_body_6dof", 1.0, "autopilot listens"), ("point_mass", 2.0, "client listens")]


@pytest.fixture(scope="module", params=MODELS, ids=[m for m, _, _ in MODELS])
def model_speed(request):
    return request.param[:2]


@pytest.fixture(scope="module")
def sim_clock(model_speed):
    """The autopilot's sim clock (shared through its --epoch-wall-s)."""
    return SimClock(epoch_wall_s=time.time(), speed=model_speed[1])


@pytest.fixture(scope="module")
def vehicle(model_speed, sim_clock):
    model, speed = model_speed
    autopilot_listens = dict((m, form) for m, _, form in MODELS)[model] == "autopilot listens"
    port = None if autopilot_listens else unused_udp_port()
    with StandaloneAutopilot(
        port,
        start=START,
        yaw_deg=START_YAW_DEG,
        sysid=7,
        model=model,
        speed=speed,
        drone_id="photographer-7",
        epoch_wall_s=sim_clock.epoch_wall_s,
    ) as ap:
        v = (
            Vehicle.connect(autopilot_port=ap.port, timeout_s=10.0)
            if autopilot_listens
            else Vehicle.connect(ap.port, timeout_s=10.0)
        )
        try:
            yield v
        finally:
            v.close()
            code = ap.stop()
            assert code == 0, ap.stderr_text()[-2000:]


def wait(pred, timeout_s, step_s=0.05):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(step_s)
    return pred()


def test_connect_and_telemetry_are_sane(vehicle):
    v = vehicle
    assert v.sysid == 7
    v.wait_healthy(timeout_s=10.0)
    np.testing.assert_allclose(v.position_W, START, atol=1e-3)
    np.testing.assert_allclose(v.velocity_W, 0.0, atol=1e-3)
    np.testing.assert_allclose(v.home_W, START, atol=1e-3)
    # Level, heading 30 deg ENU: q = [cos 15, 0, 0, sin 15].
    h = math.radians(START_YAW_DEG / 2)
    np.testing.assert_allclose(v.q_BW, (math.cos(h), 0.0, 0.0, math.sin(h)), atol=1e-5)
    assert v.yaw_rad == pytest.approx(math.radians(START_YAW_DEG), abs=1e-5)
    assert v.armed is False
    assert v.in_air is False
    assert v.flight_mode is FlightMode.HOLD
    b = v.battery
    assert 14.0 < b.voltage_v < 17.0 and b.remaining == pytest.approx(1.0, abs=0.01)
    assert v.health.all_ok


def test_offboard_start_without_setpoint_is_denied(vehicle):
    with pytest.raises(FlightError) as err:
        vehicle.offboard_start()
    assert err.value.result is FlightResult.DENIED
    assert vehicle.flight_mode is FlightMode.HOLD


def test_arm(vehicle):
    vehicle.arm()
    assert vehicle.armed
    assert vehicle.in_air is False


def test_take_off_to_the_set_altitude(vehicle):
    vehicle.take_off(TAKEOFF_ALT_M, timeout_s=20.0)
    assert vehicle.in_air
    assert vehicle.flight_mode is FlightMode.HOLD
    assert wait(lambda: np.linalg.norm(vehicle.velocity_W) < 0.05, 10.0), vehicle.velocity_W  # settled
    p = vehicle.position_W
    print(f"take-off: z = {p[2]:.3f} m for {TAKEOFF_ALT_M} m")
    assert p[2] == pytest.approx(START[2] + TAKEOFF_ALT_M, abs=0.3)
    np.testing.assert_allclose(p[:2], START[:2], atol=0.1)


def test_offboard_position_setpoint_reaches_target(vehicle):
    v = vehicle
    v.offboard_start(Setpoint.position(v.position_W, yaw_rad=v.yaw_rad))
    assert wait(lambda: v.flight_mode is FlightMode.OFFBOARD, 2.0)
    target = np.array([7.0, 1.0, 5.0])
    v.set_position(target, yaw_rad=math.pi / 2)  # face north
    assert wait(lambda: np.linalg.norm(v.position_W - target) < 0.1 and np.linalg.norm(v.velocity_W) < 0.1, 15.0), (
        v.position_W
    )
    # The turn can finish after the move (a quick 45-degree-tilt move beats a 90-degree turn).
    assert wait(lambda: abs(v.yaw_rad - math.pi / 2) < 0.02, 5.0), v.yaw_rad
    assert v.flight_mode is FlightMode.OFFBOARD


def theil_sen_slope(ts, ys) -> float:
    """Median of the pairwise slopes over pairs at least 0.2 s apart: a few late samples (a
    stalled process) do not move it, unlike a least-squares fit."""
    ts, ys = np.asarray(ts), np.asarray(ys)
    i, j = np.triu_indices(len(ts), 1)
    far = ts[j] - ts[i] >= 0.2
    return float(np.median((ys[j] - ys[i])[far] / (ts[j] - ts[i])[far]))


def test_offboard_velocity_setpoint_reaches_velocity(vehicle, sim_clock):
    v = vehicle
    vel = np.array([-1.5, 1.0, 0.0])
    v.set_velocity(vel, yaw_rate_rad_s=0.4)
    assert wait(lambda: np.linalg.norm(v.velocity_W - vel) < 0.1, 5.0), v.velocity_W
    # Turning at 0.4 rad/s of sim time while moving: the heading against the shared sim clock over
    # 1.5 s of sim time, sampled as telemetry arrives (unwrapped, robust slope).
    samples = []

    def collect(t) -> bool:
        samples.append((sim_clock.now_s(), t.yaw_rad))
        return samples[-1][0] - samples[0][0] >= 1.5

    assert v.telemetry.wait_for(collect, 10.0)
    ts, yaws = zip(*samples)
    assert theil_sen_slope(ts, np.unwrap(yaws)) == pytest.approx(0.4, rel=0.15)
    np.testing.assert_allclose(v.velocity_W, vel, atol=0.1)


def test_offboard_pva_setpoint_reaches_target(vehicle):
    v = vehicle
    target = np.array([4.0, -3.0, 4.0])
    v.set_pva(target, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), yaw_rad=0.0)
    assert wait(lambda: np.linalg.norm(v.position_W - target) < 0.1 and np.linalg.norm(v.velocity_W) < 0.1, 15.0), (
        v.position_W
    )
    assert v.yaw_rad == pytest.approx(0.0, abs=0.02)


def test_offboard_stop_holds(vehicle):
    v = vehicle
    v.offboard_stop()
    assert wait(lambda: v.flight_mode is FlightMode.HOLD, 2.0)
    p0 = v.position_W
    time.sleep(2.0)  # the stimulus: 2 s with no setpoint stream; hold keeps the vehicle in place
    assert v.flight_mode is FlightMode.HOLD
    np.testing.assert_allclose(v.position_W, p0, atol=0.1)
    assert v.in_air


def test_return_to_launch_then_hold(vehicle):
    # In the air RTL is accepted; switch straight back to hold (the flight goes on).
    vehicle.return_to_launch()
    assert wait(lambda: vehicle.flight_mode is FlightMode.RETURN_TO_LAUNCH, 2.0)
    vehicle.hold()
    assert wait(lambda: vehicle.flight_mode is FlightMode.HOLD, 2.0)


def test_disarm_in_air_is_denied(vehicle):
    with pytest.raises(FlightError) as err:
        vehicle.disarm()
    assert err.value.result is FlightResult.DENIED
    assert vehicle.armed


def test_land_then_disarmed_on_the_ground(vehicle):
    v = vehicle
    xy = v.position_W[:2]
    v.land()
    assert wait(lambda: v.flight_mode is FlightMode.LAND, 2.0)
    v.wait_landed(timeout_s=30.0, disarmed=True)
    assert v.armed is False and v.in_air is False
    p = v.position_W
    assert p[2] == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(p[:2], xy, atol=0.2)
    np.testing.assert_allclose(v.velocity_W, 0.0, atol=1e-6)
    assert v.battery.remaining < 1.0  # flying used charge
    with pytest.raises(FlightError) as err:
        v.return_to_launch()  # nothing to return from on the ground
    assert err.value.result is FlightResult.DENIED
