"""Two runs on one machine at the same time see none of each other's traffic."""

from __future__ import annotations

import time

import pytest
import zenoh

from protocol import keys
from protocol.keys import RunNamespace
from protocol.messages import DroneStatus, VehicleState
from protocol.transport.bus import BusConfig, client_config, open_bus
from tests.multiprocess.conftest import SCENARIOS

_RELAYED_ENOUGH = 20  # own relayed status samples each listener hears before the check


def _traffic(bus, drone: str) -> None:
    ns = bus.ns
    bus.publish(
        keys.truth(ns, drone),
        VehicleState(
            t_s=1.0,
            drone_id=drone,
            p_W=(0.0, -10.0, 5.0),
            v_W=(0, 0, 0),
            q_BW=(1, 0, 0, 0),
            w_B=(0, 0, 0),
            armed=True,
            in_air=True,
        ),
    )
    bus.publish(
        keys.up(ns, drone, keys.STATUS),
        DroneStatus(
            t_s=1.0, drone_id=drone, role="explorer", p_W=(0, 0, 0), v_W=(0, 0, 0), yaw_rad=0.0, activity="idle"
        ),
    )


@pytest.mark.timeout(90)
def test_parallel_runs_are_isolated(procs, run_id):
    runs = [f"{run_id}a", f"{run_id}b"]
    endpoints = {}
    for run in runs:
        _p, endpoints[run] = procs.start_router(run)
        procs.start(
            f"world-{run}",
            "sim.world",
            "--run",
            run,
            "--router",
            endpoints[run],
            "--scenario",
            str(SCENARIOS / "small.json"),
        )
    seen: dict[str, set[str]] = {run: set() for run in runs}
    relayed = {run: 0 for run in runs}
    sessions = []
    try:
        # A raw session per run listening to *every* key, not only the run's own namespace.
        subs = {}
        for run in runs:
            s = zenoh.open(client_config(BusConfig(router_endpoint=endpoints[run])))
            sessions.append(s)
            subs[run] = s.declare_subscriber("**", zenoh.handlers.RingChannel(10000))
        with (
            open_bus(BusConfig(router_endpoint=endpoints[runs[0]]), RunNamespace(runs[0])) as bus_a,
            open_bus(BusConfig(router_endpoint=endpoints[runs[1]]), RunNamespace(runs[1])) as bus_b,
        ):
            # Both runs publish side by side until each listener has heard its own world's clock and
            # plenty of its own relayed traffic: by then the other run's traffic, sent alongside,
            # would have reached it too if the runs were not isolated.
            deadline = time.monotonic() + 30.0

            def heard_enough(run: str) -> bool:
                return f"flocksight/{run}/clock" in seen[run] and relayed[run] >= _RELAYED_ENOUGH

            while not all(heard_enough(run) for run in runs):
                assert time.monotonic() < deadline, f"own traffic not heard within 30 s: {relayed}, {seen}"
                _traffic(bus_a, "explorer-1")
                _traffic(bus_b, "explorer-1")
                time.sleep(0.05)  # publishing pace, not a wait
                for run in runs:
                    while (sample := subs[run].try_recv()) is not None:
                        key = str(sample.key_expr)
                        seen[run].add(key)
                        relayed[run] += key == f"flocksight/{run}/gcs/in/explorer-1/status"
    finally:
        for s in sessions:
            s.close()
    for run, other in ((runs[0], runs[1]), (runs[1], runs[0])):
        assert f"flocksight/{run}/clock" in seen[run], f"{run}: its own world's clock is heard"
        assert f"flocksight/{run}/gcs/in/explorer-1/status" in seen[run], f"{run}: its relay works"
        assert not [k for k in seen[run] if not k.startswith(f"flocksight/{run}/")], (
            f"{run} heard keys of another run: {sorted(k for k in seen[run] if other in k)[:5]}"
        )
