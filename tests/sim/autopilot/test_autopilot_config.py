"""AutopilotConfig from files, and disturbances (drag, wind, gusts) through the closed loop."""

import json
import math

import pytest

from protocol.errors import ConfigError
from sim.autopilot.config import AutopilotConfig
from sim.autopilot.controller import TrajectorySetpoint as Setpoint
from sim.autopilot.core import AutopilotCore
from sim.autopilot.dynamics import GustParams, VehicleModel, VehicleParams


def test_from_toml_and_json(tmp_path):
    toml = tmp_path / "ap.toml"
    toml.write_text(
        'mavlink_port = 14600\nmodel = "point_mass"\nstart_W = [5.0, -25.0, 0.0]\n'
        "[vehicle]\ndrag_n_s_m = 0.3\n[params]\nMIS_TAKEOFF_ALT = 4.0\n"
    )
    c = AutopilotConfig.from_file(toml)
    assert c.mavlink_port == 14600 and c.model is VehicleModel.POINT_MASS
    assert c.start_W == (5.0, -25.0, 0.0) and c.vehicle.drag_n_s_m == 0.3
    assert c.vehicle.mass_kg == 2.08  # untouched defaults stay
    assert c.params == (("MIS_TAKEOFF_ALT", 4.0),)
    js = tmp_path / "ap.json"
    js.write_text(json.dumps({"sysid": 4, "gusts": {"sigma_m_s": 0.5, "mean_W_m_s": [1, 0, 0]}}))
    c = AutopilotConfig.from_file(js)
    assert c.sysid == 4 and c.gusts.mean_W_m_s == (1.0, 0.0, 0.0)


@pytest.mark.parametrize(
    "data, field",
    [
        ({"bogus": 1}, "autopilot.bogus"),
        ({"vehicle": {"mass_kg": "heavy"}}, "autopilot.vehicle.mass_kg"),
        ({"vehicle": {"mass": 2.0}}, "autopilot.vehicle.mass"),
        ({"model": "blimp"}, "autopilot.model"),
        ({"start_W": [1, 2]}, "autopilot.start_W"),
        ({"sysid": True}, "autopilot.sysid"),
        ({"params": {"MIS_TAKEOFF_ALT": 1000.0}}, "autopilot.params"),
        ({"vehicle": {"mass_kg": -1.0}}, "vehicle.mass_kg"),
    ],
)
def test_bad_config_names_the_field(data, field):
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        AutopilotConfig.from_dict(data)


def test_unreadable_file_is_a_config_error(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ConfigError, match="bad.json"):
        AutopilotConfig.from_file(bad)
    with pytest.raises(ConfigError, match="missing.toml"):
        AutopilotConfig.from_file(tmp_path / "missing.toml")


@pytest.mark.parametrize("model", list(VehicleModel))
def test_hold_against_wind_and_gusts(model):
    """Drag + 3 m/s mean wind + 1 m/s gusts: the velocity integrator keeps the hold point."""
    cfg = AutopilotConfig(
        model=model,
        vehicle=VehicleParams(drag_n_s_m=0.5),
        gusts=GustParams(mean_W_m_s=(3.0, 0.0, 0.0), sigma_m_s=1.0, tau_s=2.0),
        gust_seed=7,
    )
    core = AutopilotCore(cfg)
    core.arm()
    core.takeoff(5.0)
    core.advance_to(core.t_s + 15.0)
    worst = 0.0
    for _ in range(100):
        core.advance_to(core.t_s + 0.1)
        worst = max(worst, math.dist(core.x[0:3], (0.0, 0.0, 5.0)))
    assert worst < 0.3
    # The wind really acted: with no wind the same 10 s hold is exact.
    calm = AutopilotCore(AutopilotConfig(model=model, vehicle=VehicleParams(drag_n_s_m=0.5)))
    calm.arm()
    calm.takeoff(5.0)
    calm.advance_to(calm.t_s + 25.0)
    assert math.dist(calm.x[0:3], (0.0, 0.0, 5.0)) < 0.01
    assert worst > 0.01


def test_gusts_are_seeded():
    def run(seed):
        cfg = AutopilotConfig(vehicle=VehicleParams(drag_n_s_m=0.5), gust_seed=seed, gusts=GustParams(sigma_m_s=1.0))
        core = AutopilotCore(cfg)
        core.arm()
        core.takeoff(3.0)
        core.advance_to(8.0)
        return tuple(core.x)

    assert run(1) == run(1)
    assert run(1) != run(2)


def test_tracking_with_drag_uses_the_integrator():
    core = AutopilotCore(AutopilotConfig(vehicle=VehicleParams(drag_n_s_m=0.8)))
    core.arm()
    core.takeoff(3.0)
    core.advance_to(6.0)
    core.offboard_setpoint(Setpoint(0.0, v_W=(3.0, 0.0, 0.0), p_W=(math.nan, math.nan, 3.0), yaw_rad=0.0))
    core.set_mode(6, 0)
    for _ in range(80):
        core.offboard_setpoint(Setpoint(0.0, v_W=(3.0, 0.0, 0.0), p_W=(math.nan, math.nan, 3.0), yaw_rad=0.0))
        core.advance_to(core.t_s + 0.1)
    assert core.x[3] == pytest.approx(3.0, abs=0.05)
    assert core.x[2] == pytest.approx(3.0, abs=0.05)


def test_each_drone_of_a_run_draws_its_gusts_from_the_run_seed_its_own_way():
    from sim.autopilot.config import gust_seed_for

    # stable across processes and hosts (crc32 by hand, not Python's salted hash)
    assert gust_seed_for(3, "explorer-1") == 3241979784  # crc32(b"3/explorer-1")
    seeds = {gust_seed_for(s, d) for s in (0, 1) for d in ("explorer-1", "photographer-1", "photographer-2")}
    assert len(seeds) == 6  # one per drone and run seed: no two drones share a gust sequence
