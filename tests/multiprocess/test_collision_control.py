"""Positive control of the collision monitor on real processes: a drone made to touch a box is
counted, by name, in the world's report.

The planners keep clear of every box they are told about, so the box here is one only the world
knows: the world is started on a copy of the small scenario with one extra thin slab across
explorer-1's take-off column, while the router and the agent get the original file. AUTO_TAKEOFF
climbs straight up from the start to 3 m, into the slab (its faces at 2.5 and 3.5 m), and the
explorer hovers there while it plans its way to the coverage ring, so the contact lasts long
enough for the world to see it even under load. A second test makes the slab thin (0.1 m, at half
the take-off height, which the climb crosses in about 0.5 s of sim time) and the world slow (its
loop every 2 s wall, 4 s sim): the world sees the climb only through every state it drains, so
the pass is counted although no loop of the world ever ran while the drone was in the slab.
Processes: router, autopilot, explorer, world (no GCS, no photographers: the take-off needs neither).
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
THIN_SLAB_Z_M = (1.45, 1.55)  # [m] crossed by the climb at 1.5 m/s
SLOW_LOOP_S = 2.0  # [wall s] the slow world's loop period (4 s of sim time at speed 2)
RADIUS_M = 0.3  # [m] the monitor's vehicle radius
FLOWN_PAST_M = 8.0  # [m] of flight after which the take-off through the slab is long over


def _world_only_scenario(
    original: Path, start: tuple[float, float, float], tmp_path: Path, slab_z_m: tuple[float, float]
) -> Path:
    """A copy of `original` with a 2 x 2 m slab over `start`, from slab_z_m[0] to slab_z_m[1] up."""
    raw = json.loads(original.read_text())
    raw["obstacles"].append(
        {
            "name": SLAB,
            "label": "Test only: a box the agents are not told about",
            "center_W": [start[0], start[1], sum(slab_z_m) / 2],
            "size_m": [2.0, 2.0, slab_z_m[1] - slab_z_m[0]],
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
    _first_collision_in_slab(procs, run_id, tmp_path, SLAB_Z_M)


@pytest.mark.timeout(90)
def test_a_drone_climbing_through_a_thin_box_is_counted_by_a_slow_world(procs, run_id, tmp_path):
    first = _first_collision_in_slab(procs, run_id, tmp_path, THIN_SLAB_Z_M, "--loop-period-s", str(SLOW_LOOP_S))
    # Judged on the states in the slab, not at the world's loop: first contact on the way up.
    assert first["p_W"][2] == pytest.approx(THIN_SLAB_Z_M[0] - RADIUS_M, abs=0.05), first


def _first_collision_in_slab(procs, run_id: str, tmp_path: Path, slab_z_m: tuple[float, float], *world_args: str):
    """Fly explorer-1's take-off through a slab only the world knows of; returns the world's first
    collision, checked to be with the slab, in the take-off column, within its contact band."""
    agents_scenario = SCENARIOS / "small.json"
    spec = load_scenario(agents_scenario).drone(DRONE)
    start = spec.start_W
    world_scenario = _world_only_scenario(agents_scenario, start, tmp_path, slab_z_m)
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
        "world", "sim.world", *common, "--scenario", str(world_scenario), "--speed", "2", "--out", str(out), *world_args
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
    assert slab_z_m[0] - RADIUS_M - 0.05 <= z <= slab_z_m[1] + RADIUS_M, first
    assert first["t_s"] > 0.0
    return first
