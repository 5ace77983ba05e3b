"""Figure-eight tracking end to end: a real autopilot process, the real MAVSDK client streaming
p+v+a setpoints at 50 Hz wall through agents.vehicle, at speed factors 1 and 5."""
import math
import time

import numpy as np
import pytest

import autopilot_figure8 as figure8
from agents.vehicle import FlightMode, Setpoint, Vehicle
from protocol.clock import SimClock
from sim.autopilot.launch import StandaloneAutopilot, free_udp_port

pytestmark = pytest.mark.timeout(60)

CENTRE = (0.0, 0.0, 3.0)
STREAM_HZ = 50.0


@pytest.mark.parametrize("speed", [1.0, 5.0])
def test_figure8_through_mavsdk(speed, tmp_path):
    port = free_udp_port()
    clock = SimClock(epoch_wall_s=time.time(), speed=speed)
    truth_csv = tmp_path / "truth.csv"
    with StandaloneAutopilot(port, speed=speed, epoch_wall_s=clock.epoch_wall_s,
                             extra_args=("--truth-csv", str(truth_csv))) as ap:
        v = Vehicle.connect(port, timeout_s=10.0)
        try:
            v.wait_healthy()
            v.arm()
            v.take_off(CENTRE[2], timeout_s=20.0)
            time.sleep(1.0 / speed)
            p, vel, a = figure8.reference(0.0, CENTRE)
            v.offboard_start(Setpoint.pva(p, vel, a, yaw_rad=0.0))
            assert v.telemetry.wait_for(lambda t: t.flight_mode is FlightMode.OFFBOARD, 2.0)
            wall_minus_mono = time.time() - time.monotonic()
            v.telemetry.record_positions(100000)
            t0 = clock.now_s()
            end = figure8.RAMP_S + figure8.PERIOD_S
            next_wall = time.monotonic()
            while True:
                t = clock.now_s() - t0
                if t > end:
                    break
                p, vel, a = figure8.reference(t, CENTRE)
                v.set_pva(p, vel, a, yaw_rad=0.0)
                next_wall += 1.0 / STREAM_HZ
                time.sleep(max(0.0, next_wall - time.monotonic()))
            samples = v.telemetry.recorded_positions()
            assert v.flight_mode is FlightMode.OFFBOARD
        finally:
            v.close()
        assert ap.stop() == 0
    # Ground truth from the autopilot itself, at exact sim times (50 Hz wall).
    truth = np.loadtxt(truth_csv, delimiter=",", skiprows=1, usecols=range(11))
    errors = [math.dist(figure8.reference(row[0] - t0, CENTRE)[0], row[1:4])
              for row in truth if figure8.scored(row[0] - t0)]
    e = np.array(errors)
    rms, worst = float(np.sqrt(np.mean(e * e))), float(e.max())
    # What the agent sees: telemetry samples, timed by their arrival (adds link latency).
    seen = []
    for mono, p_W, _ in samples:
        t = (mono + wall_minus_mono - clock.epoch_wall_s) * speed - t0
        if figure8.scored(t):
            seen.append(math.dist(figure8.reference(t, CENTRE)[0], p_W))
    s_ = np.array(seen)
    rms_seen = float(np.sqrt(np.mean(s_ * s_)))
    print(f"speed {speed:g}: truth {len(e)} samples rms {rms:.3f} m max {worst:.3f} m; "
          f"telemetry {len(s_)} samples rms {rms_seen:.3f} m max {s_.max():.3f} m")
    assert len(e) > 0.8 * 50.0 * figure8.PERIOD_S / speed
    assert len(s_) > 0.8 * 50.0 * figure8.PERIOD_S / speed  # telemetry kept coming at ~50 Hz
    assert rms <= 0.15
    assert worst <= 0.4
    assert rms_seen <= 0.15
