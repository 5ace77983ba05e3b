"""One autopilot attached to a run: MAVLink to its agent, ground truth to the world.

    python -m sim.autopilot.node --run RUN --router EP --drone-id ID --mavlink-port P --start x,y,z
    python -m sim.autopilot.node --run RUN --router EP --drone-id ID --mavlink-listen 0 --start x,y,z

`--mavlink-port P`: the agent listens on P (PX4 convention; the agent's `--mavlink-port P`).
`--mavlink-listen P`: the autopilot binds P itself (0: any free port) before it waits for the clock,
prints `READY udp://127.0.0.1:<port>` on stdout and answers whoever talks to it (the agent's
`--autopilot-port <port>`); the launcher starts every autopilot this way, so no port is chosen by
a bind that is then let go.

The vehicle's physics follow the run's sim clock (announced by the world); its ground-truth state
goes out on `sim/truth/<id>` as a VehicleState at the autopilot's state rate. Without a world,
use `--standalone` (sim/autopilot/__main__.py).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from protocol import keys
from protocol.keys import RunNamespace
from protocol.messages import VehicleState
from protocol.transport.bus import BusConfig, open_bus
from protocol.transport.ports import ready_line
from protocol.transport.runtime import (
    OneLineArgumentParser,
    add_common_args,
    mark_run,
    run_main,
    setup_logging,
    stop_on_signals,
    vec3_arg,
    wait_for_clock,
)
from sim.autopilot.config import AutopilotConfig, gust_seed_for
from sim.autopilot.core import AutopilotState
from sim.autopilot.dynamics import VehicleModel
from sim.autopilot.main import open_link, run
from sim.autopilot.modes import LandedState


def to_vehicle_state(drone_id: str, s: AutopilotState) -> VehicleState:
    return VehicleState(
        t_s=s.t_s,
        drone_id=drone_id,
        p_W=s.p_W,
        v_W=s.v_W,
        q_BW=s.q_BW,
        w_B=s.w_B,
        armed=s.armed,
        in_air=s.landed_state != LandedState.ON_GROUND,
    )


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--standalone" in argv:  # one vehicle for any MAVLink client, no run, no Zenoh
        from sim.autopilot.__main__ import main as standalone_main

        return standalone_main(argv)
    parser = OneLineArgumentParser(prog="flocksight autopilot", description=__doc__.split("\n")[0])
    add_common_args(parser)
    parser.add_argument("--drone-id", required=True, help="the drone this autopilot flies, e.g. explorer-1")
    port = parser.add_mutually_exclusive_group(required=True)
    port.add_argument("--mavlink-port", type=int, help="UDP port its client listens on (PX4 convention)")
    port.add_argument(
        "--mavlink-listen",
        type=int,
        metavar="PORT",
        help="bind this UDP port (0: any free one), print 'READY udp://127.0.0.1:<port>' and "
        "answer whoever talks to it (the agent's --autopilot-port)",
    )
    parser.add_argument("--start", type=vec3_arg, default=(0.0, 0.0, 0.0), help="start x,y,z [m] world ENU")
    parser.add_argument("--yaw-rad", type=float, default=0.0, help="start heading [rad] ENU (0 = east)")
    parser.add_argument("--sysid", type=int, default=1, help="MAVLink system id")
    parser.add_argument("--model", choices=[m.value for m in VehicleModel], default=VehicleModel.RIGID_BODY_6DOF.value)
    parser.add_argument("--seed", type=int, default=0, help="the run's seed (its gusts are drawn from it)")
    args = parser.parse_args(argv)
    mark_run(args.run)

    def body() -> int:
        setup_logging(args.log_level, f"autopilot-{args.drone_id}")
        port = (
            {"mavlink_listen_port": args.mavlink_listen}
            if args.mavlink_listen is not None
            else {"mavlink_port": args.mavlink_port}
        )
        cfg = AutopilotConfig(
            drone_id=args.drone_id,
            sysid=args.sysid,
            model=VehicleModel(args.model),
            start_W=tuple(args.start),
            yaw_rad=args.yaw_rad,
            gust_seed=gust_seed_for(args.seed, args.drone_id),
            **port,
        )
        stop = stop_on_signals()
        link = open_link(cfg)  # bound before the clock starts: the agent needs its port to get ready
        try:
            if link.target is None:
                print(ready_line(cfg.host, link.local_port), flush=True)
            with open_bus(BusConfig(router_endpoint=args.router), RunNamespace(args.run)) as bus:
                clock = wait_for_clock(bus, stop, member=f"autopilot-{args.drone_id}")
                key = keys.truth(bus.ns, args.drone_id)

                def publish(_t_s: float, state: AutopilotState) -> None:
                    bus.publish(key, to_vehicle_state(args.drone_id, state))

                try:
                    return run(cfg, clock, on_state=publish, stop=stop, link=link)
                finally:
                    close = getattr(clock, "close", None)
                    if close is not None:  # the lockstep's membership
                        close()
        finally:
            link.close()

    return run_main(body, "autopilot")


if __name__ == "__main__":
    sys.exit(main())
