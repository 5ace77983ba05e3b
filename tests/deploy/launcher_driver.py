"""`python -m deploy` with some of the launcher's children replaced by fakes and some of its
mission settings overridden, so tests can make the router or an agent fail to become ready.

    FLOCKSIGHT_TEST_FAKES='{"router": "silent", "photographer-1": "ready_idle"}' \
    FLOCKSIGHT_TEST_MISSION='{"endpoint_timeout_s": 2}' \
    python -m tests.deploy.launcher_driver run --scenario small ...

Fakes (a faked child runs `python -m tests.deploy.launcher_driver --fake KIND <its own arguments>`):
  silent      prints nothing and waits for SIGTERM: a router that never reports READY, an agent
              that never reports ready
  ready_idle  an agent that reports ready, then does nothing (the mission never ends)
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys

FAKES_ENV = "FLOCKSIGHT_TEST_FAKES"
MISSION_ENV = "FLOCKSIGHT_TEST_MISSION"


def _fake(kind: str, argv: list[str]) -> int:
    from protocol.transport.runtime import stop_on_signals

    stop = stop_on_signals()
    if kind == "silent":
        stop.wait()
        return 0
    if kind != "ready_idle":
        raise SystemExit(f"launcher_driver: unknown fake {kind!r}")
    from protocol import keys
    from protocol.keys import RunNamespace
    from protocol.messages import AgentReady
    from protocol.transport.bus import BusConfig, open_bus

    p = argparse.ArgumentParser()
    p.add_argument("--run", required=True)
    p.add_argument("--router", required=True)
    p.add_argument("--id", required=True)
    args, _rest = p.parse_known_args(argv)
    with open_bus(BusConfig(router_endpoint=args.router), RunNamespace(args.run)) as bus:
        while not stop.wait(0.5):  # the launcher may subscribe after our first announcement
            bus.publish(keys.ready(bus.ns, args.id), AgentReady(t_s=0.0, drone_id=args.id))
    return 0


def _launch(argv: list[str]) -> int:
    import deploy.launcher as launcher
    from deploy.cli import main

    fakes: dict[str, str] = json.loads(os.environ.get(FAKES_ENV, "{}"))
    overrides: dict[str, float] = json.loads(os.environ.get(MISSION_ENV, "{}"))
    spawn, run_mission = launcher.Launcher._spawn, launcher.run_mission

    def faked_spawn(self, name, module, args, capture_stdout=False):
        if name in fakes:
            module, args = "tests.deploy.launcher_driver", ["--fake", fakes[name], *args]
        return spawn(self, name, module, args, capture_stdout)

    launcher.Launcher._spawn = faked_spawn
    launcher.run_mission = lambda cfg: run_mission(dataclasses.replace(cfg, **overrides))
    return main(argv)


if __name__ == "__main__":
    argv = sys.argv[1:]
    sys.exit(_fake(argv[1], argv[2:]) if argv[:1] == ["--fake"] else _launch(argv))
