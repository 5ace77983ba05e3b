"""Tracking on the pure core (no I/O): p+v+a setpoints of a figure-eight, both vehicle models,
at the setpoint spacings that 20-50 Hz wall streaming gives at speed factors 1 and 5."""

import math

import numpy as np
import pytest

from sim.autopilot.config import AutopilotConfig
from sim.autopilot.controller import TrajectorySetpoint as Setpoint
from sim.autopilot.core import AutopilotCore
from sim.autopilot.dynamics import VehicleModel
from sim.autopilot.modes import CommandResult, NavMode

import autopilot_figure8 as figure8

CENTRE = (2.0, -1.0, 3.0)


def fly_figure8(model: VehicleModel, spacing_s: float, jitter_s: float = 0.0, seed: int = 0):
    rng = np.random.default_rng(seed)
    core = AutopilotCore(AutopilotConfig(model=model, start_W=(CENTRE[0], CENTRE[1], 0.0)))
    assert core.arm()[0] is CommandResult.ACCEPTED
    assert core.takeoff(CENTRE[2])[0] is CommandResult.ACCEPTED
    core.advance_to(core.t_s + 6.0)
    assert core.modes.mode is NavMode.AUTO_LOITER
    p, v, a = figure8.reference(0.0, CENTRE)
    core.offboard_setpoint(Setpoint(0.0, p_W=p, v_W=v, a_W=a, yaw_rad=0.0))
    assert core.set_mode(6, 0)[0] is CommandResult.ACCEPTED
    t0 = core.t_s
    errors = []
    next_sp = t0
    end = t0 + figure8.RAMP_S + figure8.PERIOD_S
    while core.t_s < end:
        if core.t_s >= next_sp:
            # The client samples the trajectory at its own (slightly late) time.
            p, v, a = figure8.reference(core.t_s - t0, CENTRE)
            core.offboard_setpoint(Setpoint(0.0, p_W=p, v_W=v, a_W=a, yaw_rad=0.0))
            next_sp += spacing_s + (rng.uniform(0.0, jitter_s) if jitter_s else 0.0)
        core.step()
        t = core.t_s - t0
        if figure8.scored(t):
            ref, _, _ = figure8.reference(t, CENTRE)
            errors.append(math.dist(ref, core.x[0:3]))
        assert core.modes.mode is NavMode.OFFBOARD
    e = np.array(errors)
    return float(np.sqrt(np.mean(e * e))), float(e.max())


@pytest.mark.parametrize("model", [VehicleModel.RIGID_BODY_6DOF, VehicleModel.POINT_MASS])
@pytest.mark.parametrize(
    "spacing_s, jitter_s",
    [
        (0.02, 0.0),  # 50 Hz at speed 1
        (0.05, 0.01),  # 20 Hz at speed 1 (MAVSDK's repeat rate) with jitter
        (0.25, 0.05),  # 20 Hz wall at speed 5
    ],
)
def test_figure8_tracking(model, spacing_s, jitter_s):
    rms, worst = fly_figure8(model, spacing_s, jitter_s)
    print(f"{model.value} spacing {spacing_s}s: rms {rms:.3f} m, max {worst:.3f} m")
    assert rms <= 0.15
    assert worst <= 0.4


def test_reference_is_within_5_m_s():
    speeds = [math.hypot(*figure8.reference(k * 0.01)[1][:2]) for k in range(1300)]
    assert max(speeds) <= 5.0
    assert max(speeds) > 4.5


def test_without_propagation_a_sparse_stream_tracks_worse():
    """The propagation is what makes sparse setpoints work: holding each sample still (a
    velocity-free, acceleration-free copy) at 0.25 s spacing must be clearly worse."""
    core = AutopilotCore(AutopilotConfig(start_W=(CENTRE[0], CENTRE[1], 0.0)))
    core.arm()
    core.takeoff(CENTRE[2])
    core.advance_to(core.t_s + 6.0)
    p, _, _ = figure8.reference(0.0, CENTRE)
    core.offboard_setpoint(Setpoint(0.0, p_W=p, yaw_rad=0.0))
    core.set_mode(6, 0)
    t0 = core.t_s
    next_sp = t0
    errors = []
    while core.t_s < t0 + figure8.RAMP_S + figure8.PERIOD_S:
        if core.t_s >= next_sp:
            p, _, _ = figure8.reference(core.t_s - t0, CENTRE)
            core.offboard_setpoint(Setpoint(0.0, p_W=p, yaw_rad=0.0))
            next_sp += 0.25
        core.step()
        t = core.t_s - t0
        if figure8.scored(t):
            errors.append(math.dist(figure8.reference(t, CENTRE)[0], core.x[0:3]))
    assert float(np.sqrt(np.mean(np.square(errors)))) > 0.3
