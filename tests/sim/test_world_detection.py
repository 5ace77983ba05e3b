"""The world's explorer detection follows the truth states as they were flown, not its own loop:
a POI in view in only one of the states that arrive during a long world step (a busy host) is
still detected, stamped with that state's time."""

from __future__ import annotations

import math
from pathlib import Path

from protocol import keys
from protocol.geometry import quat_from_yaw
from protocol.messages import PoiDetections, VehicleState
from protocol.scenario import load_scenario
from sim.world.detection import DetectionConfig
from sim.world.main import World
from sim.world.scene import Scene
from tests.agents.fakes import FakeClock
from tests.fake_bus import FakeBus

SMALL = Path(__file__).parents[2] / "deploy" / "scenarios" / "small.json"
ME = "explorer-1"
SOUTH_OF_BLOCK = (0.0, -18.0, 5.0)  # 13.5 m from poi-000 on the block's -y face, (0, -4.5, 5)


def state(t_s: float, yaw_rad: float) -> VehicleState:
    return VehicleState(
        t_s=t_s,
        drone_id=ME,
        p_W=SOUTH_OF_BLOCK,
        v_W=(0.0, 0.0, 0.0),
        q_BW=tuple(float(x) for x in quat_from_yaw(yaw_rad)),
        w_B=(0.0, 0.0, 0.0),
        armed=True,
        in_air=True,
    )


TIMES = [round(0.08 * i, 2) for i in range(13)]  # [s] 0.00 ... 0.96


def pass_times() -> list[float]:
    """Where the passes fall: on the first state, then on the first state at least one detection
    period after the last pass (0.2 s: 0.00, 0.24, 0.48, 0.72, 0.96)."""
    out, due = [], -math.inf
    for t in TIMES:
        if t >= due:
            out.append(t)
            due = t + DetectionConfig().period_s
    return out


def detections(bus: FakeBus) -> list[PoiDetections]:
    return [m for k, m in bus.take() if k == keys.sensor_detections(bus.ns, ME)]


def test_a_poi_in_view_in_one_state_of_a_long_world_step_is_detected_at_that_states_time():
    bus, clock = FakeBus(run="t-detect"), FakeClock()
    world = World(bus, Scene(load_scenario(SMALL)), clock, None)
    looking_at_block, looking_away = math.pi / 2, -math.pi / 2
    # 50 Hz truth at speed 4 is a state every 0.08 s of sim time; the world's loop stalled for a
    # whole second, so all of them arrive before its next step. Only one state looks at the
    # block (the camera sweeping past it): the one the second detection pass falls on.
    in_view = pass_times()[1]
    for t in TIMES:
        bus.deliver(keys.truth(bus.ns, ME), state(t, looking_at_block if t == in_view else looking_away))
    clock.t = 1.0
    world.step(1.0)
    seen = detections(bus)
    assert [[p.poi_id for p in d.pois] for d in seen] == [["poi-000"]], "the one state in view is seen"
    assert seen[0].t_s == in_view and seen[0].pois[0].t_detected_s == in_view  # stamped with the pose's time
    assert world.detected == {"poi-000": in_view}


def test_detection_passes_come_one_period_apart_in_the_states_own_time():
    bus, clock = FakeBus(run="t-detect"), FakeClock()
    world = World(bus, Scene(load_scenario(SMALL)), clock, None)
    for t in TIMES:  # all in view
        bus.deliver(keys.truth(bus.ns, ME), state(t, math.pi / 2))
    clock.t = 1.0
    world.step(1.0)
    assert [d.t_s for d in detections(bus)] == pass_times() and len(pass_times()) >= 4
