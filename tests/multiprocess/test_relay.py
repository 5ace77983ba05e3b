"""The relay withholds drone <-> GCS traffic out of range or line of sight, and passes it again after."""
from __future__ import annotations

import time

import pytest

from protocol import keys
from protocol.bus import BusConfig, open_bus
from protocol.keys import RunNamespace
from protocol.messages import Ack, DroneStatus, RelayStats, VehicleState

IN_COMM = (0.0, -10.0, 5.0)
BEYOND_RANGE = (-60.0, -22.0, 5.0)  # 60 m from the antenna, clear line
BEHIND_WALL = (40.0, -22.0, 5.0)  # 40 m away, the wall at x = 30 in between


def _state(drone: str, p, t: float) -> VehicleState:
    return VehicleState(t_s=t, drone_id=drone, p_W=p, v_W=(0, 0, 0), q_BW=(1, 0, 0, 0), w_B=(0, 0, 0),
                        armed=True, in_air=True)


def _status(drone: str, t: float) -> DroneStatus:
    return DroneStatus(t_s=t, drone_id=drone, role="explorer", p_W=(0, 0, 0), v_W=(0, 0, 0), yaw_rad=0.0,
                       activity="exploring")


def _exchange(bus, drone: str, p, seconds: float = 0.6) -> tuple[int, int]:
    """Put the drone at p, send up and down for a while; (messages the GCS got, the drone got)."""
    ns = bus.ns
    to_gcs = bus.subscribe(keys.gcs_in(ns, drone, "*"), DroneStatus)
    to_drone = bus.subscribe(keys.down(ns, drone, "*"), Ack)
    time.sleep(0.2)
    end = time.time() + seconds
    while time.time() < end:
        bus.publish(keys.truth(ns, drone), _state(drone, p, time.time()))
        time.sleep(0.05)  # the relay judges the new pose before traffic is sent
        bus.publish(keys.up(ns, drone, keys.STATUS), _status(drone, time.time()))
        bus.publish(keys.gcs_out(ns, drone, keys.ACK), Ack(t_s=1.0, drone_id=drone, kind="photo", ids=("x",)))
    time.sleep(0.3)
    got_gcs, got_drone = len(to_gcs.drain()), len(to_drone.drain())
    to_gcs.close()
    to_drone.close()
    return got_gcs, got_drone


@pytest.mark.timeout(90)
def test_relay_gates_on_range_and_line_of_sight(procs, run_id):
    _router, endpoint = procs.start_router(run_id)
    with open_bus(BusConfig(router_endpoint=endpoint), RunNamespace(run_id)) as bus:
        up, down = _exchange(bus, "explorer-1", IN_COMM)
        assert up > 0 and down > 0, "in range with a clear line: traffic passes both ways"
        assert _exchange(bus, "explorer-1", BEYOND_RANGE) == (0, 0), "beyond d_max: withheld"
        up, down = _exchange(bus, "explorer-1", IN_COMM)
        assert up > 0 and down > 0, "back in range: passes again"
        assert _exchange(bus, "explorer-1", BEHIND_WALL) == (0, 0), "line blocked by the wall: withheld"
        up, down = _exchange(bus, "explorer-1", IN_COMM)
        assert up > 0 and down > 0, "line clear again: passes again"

        stats_inbox = bus.subscribe(keys.relay_stats(bus.ns), RelayStats)
        deadline = time.time() + 5.0
        stats = None
        while time.time() < deadline and stats is None:
            for _k, s in stats_inbox.drain():
                stats = s
            time.sleep(0.1)
        assert stats is not None
        link = next(l for l in stats.links if l.drone_id == "explorer-1")
        assert link.up_forwarded > 0 and link.up_dropped > 0
        assert link.down_forwarded > 0 and link.down_dropped > 0


@pytest.mark.timeout(60)
def test_relay_never_forwards_drone_to_drone(procs, run_id):
    _router, endpoint = procs.start_router(run_id)
    with open_bus(BusConfig(router_endpoint=endpoint), RunNamespace(run_id)) as bus:
        ns = bus.ns
        other_drone = bus.subscribe(keys.down(ns, "photographer-1", "**"), DroneStatus)
        gcs = bus.subscribe(keys.gcs_in(ns, "*", "*"), DroneStatus)
        time.sleep(0.2)
        for _ in range(10):
            for d in ("explorer-1", "photographer-1"):
                bus.publish(keys.truth(ns, d), _state(d, IN_COMM, time.time()))
            time.sleep(0.05)
            bus.publish(keys.up(ns, "explorer-1", keys.STATUS), _status("explorer-1", time.time()))
        time.sleep(0.3)
        assert len(gcs.drain()) > 0
        assert other_drone.drain() == []


@pytest.mark.timeout(60)
def test_unknown_drone_position_means_no_link(procs, run_id):
    _router, endpoint = procs.start_router(run_id)
    with open_bus(BusConfig(router_endpoint=endpoint), RunNamespace(run_id)) as bus:
        gcs = bus.subscribe(keys.gcs_in(bus.ns, "*", "*"), DroneStatus)
        time.sleep(0.2)
        for _ in range(5):
            bus.publish(keys.up(bus.ns, "explorer-9", keys.STATUS), _status("explorer-9", time.time()))
            time.sleep(0.05)
        time.sleep(0.3)
        assert gcs.drain() == []
