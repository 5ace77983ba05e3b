"""Positive control of the collision monitor on real processes: a drone made to touch a box is
counted, by name, in the world's report.

The planners keep clear of every box they are told about, so the box here is one only the world
knows: the world is started on a copy of the small scenario with one extra thin slab across
explorer-1's take-off column, while the router and the agent get the original file. AUTO_TAKEOFF
climbs straight up from the start to 3 m, into the slab (its faces at 2.5 and 3.5 m), and the
explorer hovers there while it plans its way to the coverage ring, so the contact lasts long
enough for the world to see it even under load. Processes: router, autopilot, explorer, world
(no GCS, no photographers: the take-off needs neither).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from protocol import keys
from protocol.keys import RunNamespace
from protocol.messages import AgentReady
from protocol.scenario import load_scenario
from protocol.transport.bus import BusConfig, open_bus
from tests.multiprocess.conftest import SCENARIOS

DRONE = "explorer-1"
SLAB = "hidden-slab"
SLAB_Z_M = (2.5, 3.5)  # [m] its bottom and top faces; the take-off ends at 3 m
RADIUS_M = 0.3  # [m] the monitor's vehicle radius
FLOWN_PAST_M = 8.0  # [m] of flight after which the take-off through the slab is long over


def _world_only_scenario(original: Path, start: tuple[float, float, float], tmp_path: Path) -> Path:
    """A copy of `original` with a 2 x 2 x 1 m slab over `start`."""
    raw = json.loads(original.read_text())
    raw["obstacles"].append(
        {
            "name": SLAB,
            "label": "Test only: a box the agents are not told about",
            "center_W": [start[0], start[1], sum(SLAB_Z_M) / 2],
            "size_m": [2.0, 2.0, SLAB_Z_M[1] - SLAB_Z_M[0]],
            "yaw_rad": 0.0,
        }
    )
    path = tmp_path / "small-with-hidden-slab.json"
    path.write_text(json.dumps(raw))
    return path


def _wait_ready(endpoint: str, run_id: str, drone: str, timeout_s: float) -> None:
    with open_bus(BusConfig(router_endpoint=endpoint), RunNamespace(run_id)) as bus:
        inbox = bus.subscribe(keys.ready(bus.ns, "*"), AgentReady, capacity=64)
        deadline = time.time() + timeout_s
        while time.time() < deadline:
            if any(msg.drone_id == drone for _key, msg in inbox.drain()):
                return
            time.sleep(0.1)
    raise AssertionError(f"{drone} did not report ready within {timeout_s:.0f} s")


def _report(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}  # not written yet (it is replaced atomically, never half-written)


@pytest.mark.timeout(90)
def test_a_drone_taking_off_through_a_box_is_counted_as_a_collision(procs, run_id, tmp_path):
    agents_scenario = SCENARIOS / "small.json"
    spec = load_scenario(agents_scenario).drone(DRONE)
    start = spec.start_W
    world_scenario = _world_only_scenario(agents_scenario, start, tmp_path)
    assert SLAB not in {b.name for b in load_scenario(agents_scenario).boxes()}, "the agents must not know it"
    assert SLAB in {b.name for b in load_scenario(world_scenario).boxes()}

    _router, endpoint = procs.start_router(run_id)
    common = ["--run", run_id, "--router", endpoint, "--log-level", "warning"]
    _autopilot, port = procs.start_autopilot(
        DRONE, *common, f"--start={','.join(f'{c:.3f}' for c in start)}", f"--yaw-rad={spec.yaw_rad:.6f}", "--sysid=1"
    )
    agent = procs.start(
        DRONE,
        "agents.explorer",
        *common,
        "--id",
        DRONE,
        "--autopilot-port",
        str(port),
        "--scenario",
        str(agents_scenario),
        "--team",
        DRONE,
    )
    # As the launcher does: the clock starts with the world, once the agent is ready.
    _wait_ready(endpoint, run_id, DRONE, timeout_s=45.0)
    out = tmp_path / "world"
    world = procs.start(
        "world", "sim.world", *common, "--scenario", str(world_scenario), "--speed", "2", "--out", str(out)
    )

    # Until the collision shows, or the drone has flown well past the slab (3 m up, then off
    # towards its ring): the report is one snapshot, so a collision on the way is in it by then.
    path = out / "world_report.json"
    deadline = time.time() + 60.0
    while time.time() < deadline:
        report = _report(path)
        if report.get("collisions") or report.get("distance_m", {}).get(DRONE, 0.0) > FLOWN_PAST_M:
            break
        assert world.poll() is None, f"the world exited with {world.returncode} (log {tmp_path / 'world.log'})"
        assert agent.poll() is None, f"{DRONE} exited with {agent.returncode} (log {tmp_path / (DRONE + '.log')})"
        time.sleep(0.2)
    else:
        raise AssertionError(f"{DRONE} neither collided nor flew {FLOWN_PAST_M} m within 60 s (logs in {tmp_path})")
    collisions = report["collisions"]
    assert collisions, (
        f"{DRONE} flew {report['distance_m'][DRONE]} m, up through {SLAB}, and no collision was counted ({path})"
    )
    first = collisions[0]
    assert (first["drone_id"], first["other"]) == (DRONE, SLAB), collisions
    # Where the take-off column meets the slab's contact band.
    x, y, z = first["p_W"]
    assert abs(x - start[0]) < 0.5 and abs(y - start[1]) < 0.5, first
    assert SLAB_Z_M[0] - RADIUS_M - 0.05 <= z <= SLAB_Z_M[1] + RADIUS_M, first
    assert first["t_s"] > 0.0
