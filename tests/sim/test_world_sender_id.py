"""The world trusts a truth state or a capture request only on its own drone's key.

A state on `sim/truth/A` naming drone B, or a capture on `sim/camera/A/capture` naming B, is
refused (one log line, a counter) and changes nothing: no ground truth for B, no photo for B.
The same message naming A is used.
"""

import logging
from pathlib import Path

import pytest

from protocol import keys
from protocol.messages import CaptureRequest, PhotoRecord, VehicleState
from protocol.scenario import load_scenario
from sim.world.main import World
from sim.world.scene import Scene
from tests.agents.fakes import FakeClock
from tests.fake_bus import FakeBus

SMALL = load_scenario(Path(__file__).parents[2] / "deploy" / "scenarios" / "small.json")
WALL_S = 100.0


def _state(drone: str, p_W=(0.0, -10.0, 5.0)) -> VehicleState:
    return VehicleState(
        t_s=1.0, drone_id=drone, p_W=p_W, v_W=(0, 0, 0), q_BW=(1, 0, 0, 0), w_B=(0, 0, 0), armed=True, in_air=True
    )


@pytest.fixture
def world() -> World:
    clock = FakeClock()
    clock.t = 1.0
    return World(FakeBus(), Scene(SMALL), clock, out_dir=None)


def _refusal_logged(caplog, key: str, claimed: str) -> bool:
    return any(
        key in r.getMessage() and "sender_mismatch" in r.getMessage() and repr(claimed) in r.getMessage()
        for r in caplog.records
    )


def test_truth_claiming_another_drone_is_refused_and_changes_nothing(world, caplog):
    key = keys.truth(world.bus.ns, "photographer-1")
    with caplog.at_level(logging.WARNING):
        assert world.bus.deliver(key, _state("photographer-2")) == 1
        world.step(WALL_S)
    assert world.states == {} and world.flights.takeoff_s == {}, "no ground truth for either drone"
    assert world.bus.rejected == {(key, "sender_mismatch"): 1}
    assert _refusal_logged(caplog, key, "photographer-2"), caplog.text


def test_truth_from_the_keys_own_drone_is_used(world):
    key = keys.truth(world.bus.ns, "photographer-1")
    world.bus.deliver(key, _state("photographer-1"))
    world.step(WALL_S)
    assert world.bus.rejected == {}
    assert set(world.states) == {"photographer-1"}
    assert world.flights.takeoff_s == {"photographer-1": 1.0}


def test_capture_claiming_another_drone_gives_no_photo(world, caplog):
    # Both drones have fresh ground truth, so only the sender check stands between a forged
    # request and a photo taken from photographer-2's pose.
    for drone, p_W in (("photographer-1", (0.0, -10.0, 5.0)), ("photographer-2", (5.0, -10.0, 5.0))):
        world.bus.deliver(keys.truth(world.bus.ns, drone), _state(drone, p_W))
    world.step(WALL_S)
    world.bus.take()
    key = keys.camera_capture(world.bus.ns, "photographer-1")
    with caplog.at_level(logging.WARNING):
        world.bus.deliver(key, CaptureRequest(t_s=1.0, drone_id="photographer-2", photo_id="photographer-2/ph1"))
        world.step(WALL_S)
    assert [m for _k, m in world.bus.take() if isinstance(m, PhotoRecord)] == [], "no photo for the forger"
    assert world.photos == 0
    assert world.bus.rejected == {(key, "sender_mismatch"): 1}
    assert _refusal_logged(caplog, key, "photographer-2"), caplog.text

    world.bus.deliver(key, CaptureRequest(t_s=1.0, drone_id="photographer-1", photo_id="photographer-1/ph1"))
    world.step(WALL_S)
    photos = [(k, m) for k, m in world.bus.take() if isinstance(m, PhotoRecord)]
    assert [(k, m.drone_id, m.photo_id, m.p_W) for k, m in photos] == [
        (keys.camera_photo(world.bus.ns, "photographer-1"), "photographer-1", "photographer-1/ph1", (0.0, -10.0, 5.0))
    ]
    assert world.photos == 1 and world.bus.rejected == {(key, "sender_mismatch"): 1}
