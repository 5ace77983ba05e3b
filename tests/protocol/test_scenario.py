"""Scenario files: bundled ones load; every kind of bad file names its field."""

import copy
import json
from pathlib import Path

import pytest

from protocol.errors import ConfigError
from protocol.scenario import load_scenario, scenario_from_dict

BUNDLED = Path(__file__).parents[2] / "deploy" / "scenarios"
SMALL = json.loads((BUNDLED / "small.json").read_text())


@pytest.mark.parametrize(
    "name, n_boxes, sets",
    [("mbs", 4, {"10": 10, "50": 50}), ("powerline", 9, {"10": 10, "50": 50}), ("small", 2, {"4": 4})],
)
def test_bundled_scenarios_load(name, n_boxes, sets):
    s = load_scenario(BUNDLED / f"{name}.json")
    assert len(s.obstacles) == n_boxes
    assert {k: len(v) for k, v in s.poi_sets.items()} == sets


def test_mbs_matches_the_benchmark():
    s = load_scenario(BUNDLED / "mbs.json")
    assert s.gcs_W == (0.0, -25.0, 0.0)
    assert [d.drone_id for d in s.drones_of("explorer")] == ["explorer-1", "explorer-2"]
    assert s.drone("explorer-2").start_W[:2] == (80.0, -40.0)
    assert s.comm.d_max_m == 50.0 and s.comm.d_comm_m == 15.0


def _err(mutate) -> str:
    raw = copy.deepcopy(SMALL)
    mutate(raw)
    with pytest.raises(ConfigError) as err:
        scenario_from_dict(raw)
    return str(err.value)


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda r: r.pop("gcs_W"), "gcs_W: missing"),
        (lambda r: r.update(format="v0"), "format"),
        (lambda r: r.update(surprise=1), "surprise: unknown field"),
        (lambda r: r["obstacles"][0].update(size_m=[1, -1, 1]), "obstacles[0].size_m"),
        (lambda r: r["obstacles"][1].update(center_W=[1, 2]), "obstacles[1].center_W"),
        (lambda r: r["drones"][0].update(id="robot-1"), "drones[0].id"),
        (lambda r: r["drones"][1].update(id="explorer-1"), "drones[1].id: explorer-1 appears twice"),
        (lambda r: r["drones"][0].update(start_W=[0, 0, 5]), "drones[0].start_W: explorer-1 starts inside"),
        (lambda r: r["poi_sets"].update({"4": []}), "poi_sets.4"),
        (lambda r: r["poi_sets"]["4"].__setitem__(1, [1, "x", 2]), "poi_sets.4[1][1]"),
        (lambda r: r["comm"].update(d_comm_m=80), "comm.d_comm_m"),
        (lambda r: r["workspace"].update(min_W=[20, -15, 0]), "workspace: min_W.x"),
        (lambda r: r.update(default_poi_set="9"), "default_poi_set"),
        (lambda r: r.update(gcs_W=[0, 0, 5]), "gcs_W: lies inside"),
    ],
)
def test_bad_fields_are_named(mutate, field):
    assert field in _err(mutate)


def test_file_errors_name_the_file(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_scenario(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{ not json")
    with pytest.raises(ConfigError, match="bad.json: not valid JSON"):
        load_scenario(bad)
    with pytest.raises(ConfigError, match="pois: scenario 'small' has no POI set '50'"):
        load_scenario(BUNDLED / "small.json").pois("50")
