"""Figure-eight tracking end to end: a real autopilot process, the real MAVSDK client streaming
p+v+a setpoints at 50 Hz wall through agents.vehicle, at speed factors 1 and 5.

What is judged is the autopilot's tracking, on its own ground truth at exact sim times. A
scheduler stall of either process (150-490 ms of wall time on these machines, docs/scp.md) leaves
the autopilot without fresh setpoints or behind its clock for a while, which says nothing about
its tracking: such windows (a gap in the test's stream or in the autopilot's truth rows, plus
RECOVER_S for the vehicle to get back onto the path) are left out of the score, counted and
printed, and enough undisturbed flight must remain to judge.
"""

import math
import time

import numpy as np
import pytest

from agents.vehicle import FlightMode, Setpoint, Vehicle
from protocol.clock import SimClock
from sim.autopilot.launch import StandaloneAutopilot

import autopilot_figure8 as figure8

pytestmark = pytest.mark.timeout(90)

CENTRE = (0.0, 0.0, 3.0)
STREAM_HZ = 50.0
GAP_WALL_S = 0.1  # [wall s] a stream or truth gap this long is a stall (both run at 50 Hz wall)
RECOVER_S = 2.0  # [sim s] after a stall, before the tracking is judged again
MIN_JUDGED_S = 4.0  # [sim s] of undisturbed flight needed to judge at all


def stall_windows(times_s: np.ndarray, gap_s: float) -> list[tuple[float, float]]:
    """(start, end + RECOVER_S) of every gap longer than `gap_s` in the sorted sim times."""
    idx = np.nonzero(np.diff(times_s) > gap_s)[0]
    return [(float(times_s[i]), float(times_s[i + 1]) + RECOVER_S) for i in idx]


def judged(t: float, windows, loops: int) -> bool:
    in_loops = figure8.RAMP_S <= t <= figure8.RAMP_S + loops * figure8.PERIOD_S
    return in_loops and not any(a <= t <= b for a, b in windows)


@pytest.mark.parametrize("speed, loops", [(1.0, 1), (5.0, 2)])
def test_figure8_through_mavsdk(speed, loops, tmp_path):
    clock = SimClock(epoch_wall_s=time.time(), speed=speed)
    truth_csv = tmp_path / "truth.csv"
    with StandaloneAutopilot(
        speed=speed, epoch_wall_s=clock.epoch_wall_s, extra_args=("--truth-csv", str(truth_csv))
    ) as ap:
        v = Vehicle.connect(autopilot_port=ap.port, timeout_s=10.0)
        try:
            v.wait_healthy()
            v.arm()
            v.take_off(CENTRE[2], timeout_s=20.0)
            assert v.telemetry.wait_for(lambda t: float(np.linalg.norm(t.velocity_W)) < 0.05, 10.0)
            p, vel, a = figure8.reference(0.0, CENTRE)
            v.offboard_start(Setpoint.pva(p, vel, a, yaw_rad=0.0))
            assert v.telemetry.wait_for(lambda t: t.flight_mode is FlightMode.OFFBOARD, 2.0)
            wall_minus_mono = time.time() - time.monotonic()
            v.telemetry.record_positions(100000)
            t0 = clock.now_s()
            end = figure8.RAMP_S + loops * figure8.PERIOD_S
            sent = []  # sim time (since t0) of every setpoint sent
            next_wall = time.monotonic()
            while True:
                t = clock.now_s() - t0
                if t > end:
                    break
                p, vel, a = figure8.reference(t, CENTRE)
                v.set_pva(p, vel, a, yaw_rad=0.0)
                sent.append(t)
                next_wall += 1.0 / STREAM_HZ
                time.sleep(max(0.0, next_wall - time.monotonic()))  # paces the stream (the stimulus)
            samples = v.telemetry.recorded_positions()
            assert v.flight_mode is FlightMode.OFFBOARD
        finally:
            v.close()
        assert ap.stop() == 0
    truth = np.loadtxt(truth_csv, delimiter=",", skiprows=1, usecols=range(11))
    t_truth = truth[:, 0] - t0
    windows = stall_windows(np.array(sent), GAP_WALL_S * speed) + stall_windows(t_truth, GAP_WALL_S * speed)
    # Ground truth from the autopilot itself, at exact sim times (50 Hz wall).
    rows = [(t, row) for t, row in zip(t_truth, truth) if judged(t, windows, loops)]
    e = np.array([math.dist(figure8.reference(t, CENTRE)[0], row[1:4]) for t, row in rows])
    # What the agent sees: telemetry samples, timed by their arrival (adds link latency).
    arrivals = np.array([mono for mono, _p, _ in samples])
    seen = []
    for mono, p_W, _ in samples:
        t = (mono + wall_minus_mono - clock.epoch_wall_s) * speed - t0
        if judged(t, windows, loops):
            seen.append(math.dist(figure8.reference(t, CENTRE)[0], p_W))
    s_ = np.array(seen)
    judged_s = len(e) * float(np.median(np.diff(t_truth)))
    rms, worst = float(np.sqrt(np.mean(e * e))), float(e.max())
    rms_seen = float(np.sqrt(np.mean(s_ * s_)))
    print(
        f"speed {speed:g}: {len(windows)} stall windows left out {windows}; judged {judged_s:.1f} s sim; "
        f"truth {len(e)} samples rms {rms:.3f} m max {worst:.3f} m; "
        f"telemetry {len(s_)} samples rms {rms_seen:.3f} m max {s_.max():.3f} m"
    )
    assert judged_s >= MIN_JUDGED_S, f"only {judged_s:.1f} s of undisturbed flight (stalls {windows})"
    # Truth rows and telemetry at ~50 Hz wall (median spacing: a stall moves a few, not the median).
    assert float(np.median(np.diff(t_truth))) <= 1.5 * speed / 50.0
    assert float(np.median(np.diff(arrivals))) <= 1.5 / 50.0
    assert rms <= 0.15
    assert worst <= 0.4
    assert rms_seen <= 0.15
