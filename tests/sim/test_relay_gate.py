"""The radio gate: range, line of sight through boxes, stale poses."""

from pathlib import Path

import numpy as np
import pytest

from protocol.errors import ConfigError
from protocol.scenario import load_scenario
from sim.relay import LinkGate, RelayConfig, link_open

SMALL = load_scenario(Path(__file__).parents[2] / "deploy" / "scenarios" / "small.json")
ANTENNA = np.array(SMALL.antenna_W)  # (0, -22, 3)


def test_in_range_with_clear_line():
    assert link_open(np.array([0.0, -10.0, 5.0]), ANTENNA, SMALL.boxes(), 50.0)


def test_beyond_d_max_with_clear_line():
    p = np.array([-60.0, -22.0, 5.0])
    assert np.linalg.norm(p - ANTENNA) > 50.0
    assert not link_open(p, ANTENNA, SMALL.boxes(), 50.0)
    assert link_open(p, ANTENNA, SMALL.boxes(), 70.0)


def test_blocked_by_the_wall_within_range():
    p = np.array([40.0, -22.0, 5.0])  # 40 m away, the wall at x = 30 in between
    assert not link_open(p, ANTENNA, SMALL.boxes(), 50.0)
    assert link_open(p, ANTENNA, [], 50.0)
    assert link_open(np.array([40.0, -22.0, 25.0]), ANTENNA, SMALL.boxes(), 50.0)  # over the wall (top 16 m)


def test_gate_follows_poses_and_closes_when_stale():
    gate = LinkGate(ANTENNA, SMALL.boxes(), RelayConfig(d_max_m=50.0, pose_timeout_s=1.0))
    assert not gate.is_open("explorer-1", 100.0)  # never seen
    gate.update_pose("explorer-1", np.array([0.0, -10.0, 5.0]), 100.0)
    assert gate.is_open("explorer-1", 100.5)
    assert not gate.is_open("explorer-1", 101.5)  # pose too old
    gate.update_pose("explorer-1", np.array([40.0, -22.0, 5.0]), 101.5)
    assert not gate.is_open("explorer-1", 101.6)


def test_relay_config_names_the_bad_field():
    with pytest.raises(ConfigError, match="relay.loss_prob"):
        RelayConfig(loss_prob=1.5)
    with pytest.raises(ConfigError, match="relay.d_max_m"):
        RelayConfig(d_max_m=0.0)
