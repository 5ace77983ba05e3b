"""ScpConfig: defaults from the camera model, checks naming the field, loading from a file."""

import json
import math

import pytest

from agents.planners.scp import ScpConfig
from protocol.errors import ConfigError


def test_defaults_follow_the_camera_and_the_paper():
    cfg = ScpConfig()
    assert math.degrees(cfg.half_fov_x_rad) == pytest.approx(40.0)
    assert math.degrees(cfg.half_fov_y_rad) == pytest.approx(math.degrees(math.atan(360 / 762.7)), abs=1e-2)
    assert (cfg.eps_pos_m, cfg.eps_vel_m_s, cfg.thrust_max_n, cfg.v_max_m_s) == (0.5, 0.1, 51.0, 10.0)
    assert cfg.vehicle.mass_kg == 2.08 and cfg.vehicle.inertia_kg_m2 == (0.02, 0.02, 0.04)
    p = cfg.precise()
    assert p.tol_time_rel < cfg.tol_time_rel and p.tr_growth < cfg.tr_growth


@pytest.mark.parametrize(
    "kw,field",
    [
        ({"margin_m": -1.0}, "margin_m"),
        ({"rk4_steps": 5}, "rk4_steps"),
        ({"clearance_m": 3.0}, "clearance_m"),
        ({"thrust_max_n": 10.0}, "thrust"),
        ({"omega_max_rad_s": (1.0, 0.0, 1.0)}, "omega_max_rad_s"),
    ],
)
def test_bad_values_name_the_field(kw, field):
    with pytest.raises(ConfigError, match=field):
        ScpConfig(**kw)


def test_from_file(tmp_path):
    f = tmp_path / "scp.json"
    f.write_text(json.dumps({"margin_m": 2.0, "omega_max_rad_s": [5, 5, 2], "vehicle": {"mass_kg": 1.9}}))
    cfg = ScpConfig.from_file(f)
    assert cfg.margin_m == 2.0 and cfg.omega_max_rad_s == (5, 5, 2) and cfg.vehicle.mass_kg == 1.9
    f.write_text(json.dumps({"margin": 2.0}))
    with pytest.raises(ConfigError, match="margin: unknown"):
        ScpConfig.from_file(f)
    with pytest.raises(ConfigError, match="cannot read"):
        ScpConfig.from_file(tmp_path / "missing.json")
