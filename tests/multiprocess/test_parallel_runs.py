"""Two runs on one machine at the same time see none of each other's traffic."""
from __future__ import annotations

import time

import pytest
import zenoh

from protocol import keys
from protocol.bus import BusConfig, client_config, open_bus
from protocol.keys import RunNamespace
from protocol.messages import DroneStatus, VehicleState
from tests.multiprocess.conftest import SCENARIOS


def _traffic(bus, drone: str) -> None:
    ns = bus.ns
    bus.publish(keys.truth(ns, drone), VehicleState(t_s=1.0, drone_id=drone, p_W=(0.0, -10.0, 5.0), v_W=(0, 0, 0),
                                                    q_BW=(1, 0, 0, 0), w_B=(0, 0, 0), armed=True, in_air=True))
    bus.publish(keys.up(ns, drone, keys.STATUS), DroneStatus(t_s=1.0, drone_id=drone, role="explorer",
                                                             p_W=(0, 0, 0), v_W=(0, 0, 0), yaw_rad=0.0,
                                                             activity="idle"))


@pytest.mark.timeout(90)
def test_parallel_runs_are_isolated(procs, run_id):
    runs = [f"{run_id}a", f"{run_id}b"]
    endpoints = {}
    for run in runs:
        _p, endpoints[run] = procs.start_router(run)
        procs.start(f"world-{run}", "sim.world", "--run", run, "--router", endpoints[run],
                    "--scenario", str(SCENARIOS / "small.json"))
    seen: dict[str, set[str]] = {}
    sessions = []
    try:
        # A raw session per run listening to *every* key, not only the run's own namespace.
        subs = {}
        for run in runs:
            s = zenoh.open(client_config(BusConfig(router_endpoint=endpoints[run])))
            sessions.append(s)
            subs[run] = s.declare_subscriber("**", zenoh.handlers.RingChannel(10000))
        with open_bus(BusConfig(router_endpoint=endpoints[runs[0]]), RunNamespace(runs[0])) as bus_a, \
                open_bus(BusConfig(router_endpoint=endpoints[runs[1]]), RunNamespace(runs[1])) as bus_b:
            end = time.time() + 3.0
            while time.time() < end:
                _traffic(bus_a, "explorer-1")
                _traffic(bus_b, "explorer-1")
                time.sleep(0.05)
            time.sleep(0.5)
        for run in runs:
            keys_seen = set()
            while (sample := subs[run].try_recv()) is not None:
                keys_seen.add(str(sample.key_expr))
            seen[run] = keys_seen
    finally:
        for s in sessions:
            s.close()
    for run, other in ((runs[0], runs[1]), (runs[1], runs[0])):
        assert f"flocksight/{run}/clock" in seen[run], f"{run}: its own world's clock is heard"
        assert f"flocksight/{run}/gcs/in/explorer-1/status" in seen[run], f"{run}: its relay works"
        assert not [k for k in seen[run] if not k.startswith(f"flocksight/{run}/")], \
            f"{run} heard keys of another run: {sorted(k for k in seen[run] if other in k)[:5]}"
