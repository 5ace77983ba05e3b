"""python -m sim.autopilot --standalone --mavlink-port P [options]: one vehicle, no world, no Zenoh.

``--mavlink-port P``: the PX4 convention, the client listens on P (MAVSDK ``udpin://127.0.0.1:P``).
``--mavlink-listen P``: the autopilot binds P itself (0: any free port), prints
``READY udp://127.0.0.1:<port>`` on stdout once bound, and answers whoever talks to it (MAVSDK
``udpout://127.0.0.1:<port>``).

Bad arguments print one line naming the argument and exit with code 2. SIGTERM and Ctrl-C stop
the vehicle cleanly (exit code 0).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import math
import signal
import sys
import threading
from typing import NoReturn

from protocol.clock import SimClock
from protocol.errors import ConfigError
from protocol.transport.ports import ready_line
from sim.autopilot.config import AutopilotConfig
from sim.autopilot.dynamics import VehicleModel
from sim.autopilot.main import LinkError, open_link, run

PROG = "sim.autopilot"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, no usage block
        sys.stderr.write(f"{PROG}: error: {message}\n")
        raise SystemExit(2)


def _int_in(lo: int, hi: int):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"must be in [{lo}, {hi}], got {value}")
        return value

    return parse


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def _speed(text: str) -> float:
    value = _finite(text)
    if not 0.0 < value <= 100.0:
        raise argparse.ArgumentTypeError(f"must be in (0, 100], got {value:g}")
    return value


def _xyz(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected x,y,z in metres, got {text!r}")
    x, y, z = (_finite(p.strip()) for p in parts)
    if z < 0.0:
        raise argparse.ArgumentTypeError(f"z must be >= 0 (the floor), got {z:g}")
    return (x, y, z)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog=f"python -m {PROG}", description="PX4-like software autopilot (MAVLink 2/UDP)")
    p.add_argument(
        "--standalone",
        action="store_true",
        help="run one vehicle without a world or Zenoh (required for this entry point)",
    )
    port = p.add_mutually_exclusive_group(required=True)
    port.add_argument(
        "--mavlink-port", type=_int_in(1, 65535), help="UDP port the client listens on (udpin://127.0.0.1:PORT)"
    )
    port.add_argument(
        "--mavlink-listen",
        type=_int_in(0, 65535),
        metavar="PORT",
        help="bind this UDP port (0: any free one), print 'READY udp://127.0.0.1:<port>' "
        "and answer whoever talks to it (udpout://127.0.0.1:<port>)",
    )
    p.add_argument("--config", default=None, help="AutopilotConfig as .json/.toml; the options below override it")
    p.add_argument("--start", type=_xyz, default=None, help="start x,y,z [m] world ENU (0,0,0)")
    p.add_argument("--yaw-deg", type=_finite, default=None, help="start heading [deg] ENU (0 = east)")
    p.add_argument("--speed", type=_speed, default=1.0, help="sim speed factor (0, 100]")
    p.add_argument(
        "--epoch-wall-s",
        type=_finite,
        default=None,
        help="wall time (Unix s) of sim t = 0, to share a clock (default: now)",
    )
    p.add_argument("--sysid", type=_int_in(1, 254), default=None, help="MAVLink system id (1)")
    p.add_argument("--drone-id", default=None, help="drone id for log lines (default drone-<sysid>)")
    p.add_argument(
        "--model",
        choices=[m.value for m in VehicleModel],
        default=None,
        help=f"vehicle physics (default {VehicleModel.RIGID_BODY_6DOF.value})",
    )
    p.add_argument(
        "--truth-csv",
        default=None,
        help="write the ground truth (t_s, p_W, v_W, q_BW, armed, mode) to this CSV at the state rate",
    )
    p.add_argument(
        "--log-level",
        type=str.upper,
        default="WARNING",
        choices=["DEBUG", "INFO", "WARNING", "ERROR"],
        help="log level (default WARNING)",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if not args.standalone:
        sys.stderr.write(
            f"{PROG}: error: argument --standalone: required (to attach a vehicle to a "
            "run, use python -m sim.autopilot.node or flocksight autopilot --run ...)\n"
        )
        return 2
    logging.basicConfig(
        level=args.log_level, stream=sys.stderr, format="%(asctime)s %(levelname)s %(name)s: %(message)s"
    )
    try:
        base = AutopilotConfig.from_file(args.config) if args.config else AutopilotConfig()
        overrides = (
            {"mavlink_listen_port": args.mavlink_listen}
            if args.mavlink_listen is not None
            else {"mavlink_port": args.mavlink_port, "mavlink_listen_port": None}
        )
        if args.sysid is not None:
            overrides["sysid"] = args.sysid
        if args.model is not None:
            overrides["model"] = VehicleModel(args.model)
        if args.start is not None:
            overrides["start_W"] = args.start
        if args.yaw_deg is not None:
            overrides["yaw_rad"] = math.radians(args.yaw_deg)
        if args.drone_id is not None:
            overrides["drone_id"] = args.drone_id
        elif not args.config:
            overrides["drone_id"] = f"drone-{overrides.get('sysid', base.sysid)}"
        cfg = dataclasses.replace(base, **overrides)
        clock = (
            SimClock.starting_now(speed=args.speed)
            if args.epoch_wall_s is None
            else SimClock(epoch_wall_s=args.epoch_wall_s, speed=args.speed)
        )
    except ConfigError as exc:
        sys.stderr.write(f"{PROG}: error: {exc}\n")
        return 2
    try:
        link = open_link(cfg)
    except LinkError as exc:
        sys.stderr.write(f"{PROG}: error: {exc}\n")
        return 1
    if link.target is None:  # listening: say where, once bound (a launcher reads this line)
        print(ready_line(cfg.host, link.local_port), flush=True)
    stop = threading.Event()

    def _on_signal(signum, frame) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, _on_signal)
    signal.signal(signal.SIGINT, _on_signal)
    if args.truth_csv is None:
        return run(cfg, clock, stop=stop, link=link)
    try:
        out = open(args.truth_csv, "w", encoding="utf-8")
    except OSError as exc:
        link.close()
        sys.stderr.write(f"{PROG}: error: argument --truth-csv: {exc}\n")
        return 2
    with out:
        out.write("t_s,x_m,y_m,z_m,vx_m_s,vy_m_s,vz_m_s,qw,qx,qy,qz,armed,mode\n")

        def on_state(t_s, s) -> None:
            out.write(
                "%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.7f,%.7f,%.7f,%.7f,%d,%s\n"  # noqa: UP031 (reads as the header)
                % (t_s, *s.p_W, *s.v_W, *s.q_BW, s.armed, s.mode.name)
            )

        return run(cfg, clock, on_state=on_state, stop=stop, link=link)


if __name__ == "__main__":
    sys.exit(main())
