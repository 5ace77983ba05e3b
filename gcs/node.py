"""The GCS process: the bus side of GcsCore, the outbox for its orders, and the ledger file.

    python -m gcs --run RUN --router EP --scenario FILE [--team ID,ID,...] [--out DIR]

It hears drones only on `gcs/in/<id>/...` (what the relay lets through) and speaks only on
`gcs/out/<id>/...`. Assignments and commands stay in its outbox until the drone acknowledges them.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path

from gcs.core import GcsCore
from gcs.records import GcsConfig, Outgoing, Site
from protocol import keys, topics
from protocol.compute import charged_s
from protocol.errors import ConfigError, DecodeError
from protocol.home_slots import home_slots
from protocol.keys import RunNamespace
from protocol.messages import Ack, AssignmentProgress, DroneStatus, FlightPlan, PhotoRecord, PoiDetections
from protocol.scenario import Scenario, load_scenario
from protocol.topics import Route
from protocol.transport.bus import Bus, BusConfig, open_bus
from protocol.transport.lockstep import LockstepClock
from protocol.transport.outbox import Outbox
from protocol.transport.runtime import (
    OneLineArgumentParser,
    Stopped,
    add_common_args,
    mark_run,
    run_main,
    setup_logging,
    stop_on_signals,
    wait_for_clock,
    write_json_atomic,
)

log = logging.getLogger(__name__)

_LOOP_PERIOD_S = 0.02  # [wall s]
_STATUS_PERIOD_S = 0.5  # [wall s; sim s under the lockstep]
_LEDGER_PERIOD_S = 2.0  # [wall s]
TRAFFIC_PERIOD_S = 0.5  # [sim s] how often drones in comm hear where the others are


def site_from_scenario(scenario: Scenario, team: Sequence[str]) -> Site:
    return Site(
        antenna_W=scenario.antenna_W,
        d_comm_m=scenario.comm.d_comm_m,
        homes_W=home_slots(scenario, team),
        team=tuple(team),
    )


class GcsNode:
    """`step(now)` once per loop; with `tick_s` (under the lockstep) a step whose CPU time, as the
    compute model charges it (protocol/compute.py), is more than a tick keeps what it decided
    until that much sim time has passed, as a real GCS's computer would (clustering a large
    batch): the GCS takes no new input meanwhile."""

    def __init__(self, bus: Bus, core: GcsCore, out_dir: Path | None, tick_s: float | None = None) -> None:
        self.bus = bus
        self.core = core
        self.out_dir = out_dir
        self.tick_s = tick_s
        self._held: list[Outgoing] = []  # decided, still "being computed"
        self._busy_until_s = -1.0
        self.charged_s = 0.0  # [sim s] steps that cost more than a tick, in total
        self.outbox = Outbox(resend_interval_s=1.0)
        self._events_written = 0
        self._next_traffic_s = 0.0
        self._inbox = bus.subscribe(keys.gcs_in(bus.ns, "*", "*"), topics.carried(topics.UPLINK), capacity=4096)

    def step(self, now_s: float) -> None:
        if now_s < self._busy_until_s - 1e-9:
            return
        cpu0 = time.thread_time()
        out, self._held = self._held, []
        out += self._decide(now_s)
        cost = charged_s(time.thread_time() - cpu0)
        if self.tick_s is not None and cost > self.tick_s:
            self._busy_until_s = now_s + cost
            self._held = out
            self.charged_s += cost
            return
        self._send(out, now_s)

    def _decide(self, now_s: float) -> list[Outgoing]:
        out: list[Outgoing] = []
        for key, msg in self._inbox.drain():
            parts = keys.split_link_key(self.bus.ns, key)
            if parts is None or parts[1] != msg.drone_id:
                # A drone speaks only for itself: the relay gated this key on that drone's link.
                self.bus.note_reject(
                    key, DecodeError("sender_mismatch", f"{type(msg).__name__} claims drone {msg.drone_id!r}")
                )
                continue
            if isinstance(msg, DroneStatus):
                self.core.on_status(msg, now_s)
            elif isinstance(msg, PoiDetections):
                out += self.core.on_detections(msg, now_s)
            elif isinstance(msg, AssignmentProgress):
                out += self.core.on_progress(msg, now_s)
            elif isinstance(msg, PhotoRecord):
                out += self.core.on_photo(msg, now_s)
            elif isinstance(msg, FlightPlan):
                out += self.core.on_flight_plan(msg, now_s)
            elif isinstance(msg, Ack):
                self.outbox.ack(msg.kind, msg.ids)
                self.core.on_drone_ack(msg, now_s)
        out += self.core.tick(now_s)
        if now_s >= self._next_traffic_s:
            self._next_traffic_s = now_s + TRAFFIC_PERIOD_S
            out += self.core.traffic(now_s)
        return out

    def _send(self, out: list[Outgoing], now_s: float) -> None:
        for o in out:
            topic = topics.on_link(Route.DOWN, o.topic)
            key = topic.pub_key(self.bus.ns, o.drone_id)
            if o.queue is not None:
                self.outbox.put(topic, o.queue[1], key, o.msg)  # the outbox refuses a topic not ACKED
            else:
                self.bus.publish(key, o.msg)
        for key, msg in self.outbox.due(now_s):
            self.bus.publish(key, msg)

    def write_events(self) -> None:
        """Append the core's new events to events.jsonl."""
        if self.out_dir is None:
            return
        new = self.core.events[self._events_written :]
        if new:
            with open(self.out_dir / "events.jsonl", "a", encoding="utf-8") as f:
                for event in new:
                    f.write(json.dumps(event) + "\n")
            self._events_written += len(new)

    def write_ledger(self) -> None:
        if self.out_dir is not None:
            ledger = self.core.ledger()
            ledger["rejected_messages"] = {f"{k} ({r})": n for (k, r), n in self.bus.rejected.items()}
            write_json_atomic(self.out_dir / "gcs_ledger.json", ledger)


def run(
    run_id: str,
    router: str,
    scenario: Scenario,
    team: Sequence[str],
    cfg: GcsConfig,
    out_dir: Path | None,
    stop: threading.Event,
) -> int:
    ns = RunNamespace(run_id)
    core = GcsCore(cfg, site_from_scenario(scenario, team))
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    with open_bus(BusConfig(router_endpoint=router), ns) as bus:
        clock = wait_for_clock(bus, stop, member="gcs")
        lockstep = isinstance(clock, LockstepClock)
        node = GcsNode(bus, core, out_dir, clock.tick_s if isinstance(clock, LockstepClock) else None)
        # Status on sim time under the lockstep (a tick is the GCS's loop), else on wall time.
        status_time = clock.now_s if lockstep else time.time
        next_status = next_ledger = 0.0
        last_state = core.state
        try:
            while not stop.is_set():
                now_s = clock.now_s()
                node.step(now_s)
                if core.state != last_state:
                    log.info("mission %s -> %s %s", last_state, core.state, core.end_reason)
                    last_state = core.state
                    next_status = 0.0
                if status_time() >= next_status:
                    next_status = status_time() + _STATUS_PERIOD_S
                    bus.publish(topics.GCS_STATUS, core.status(now_s))
                if time.time() >= next_ledger:  # files for people: on wall time
                    next_ledger = time.time() + _LEDGER_PERIOD_S
                    node.write_ledger()
                    node.write_events()
                if isinstance(clock, LockstepClock):
                    clock.advance(stop)
                else:
                    time.sleep(_LOOP_PERIOD_S)
        except Stopped:
            pass
        finally:
            node.write_ledger()
            node.write_events()
            if isinstance(clock, LockstepClock):
                clock.close()
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = OneLineArgumentParser(prog="flocksight gcs", description=__doc__.split("\n")[0])
    add_common_args(parser)
    parser.add_argument("--scenario", required=True, help="scenario file (site and team)")
    parser.add_argument("--team", default=None, help="comma-separated drone ids (default: the scenario's)")
    parser.add_argument("--cluster-size", type=int, default=3, help="N_C, POIs per cluster")
    parser.add_argument("--mission-timeout", type=float, default=3600.0, help="[sim s] wind the mission up after this")
    parser.add_argument("--out", default=None, help="folder for gcs_ledger.json")
    parser.add_argument(
        "--approve-plans",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="photographers propose each flight for approval (default on)",
    )
    args = parser.parse_args(argv)
    mark_run(args.run)

    def body() -> int:
        setup_logging(args.log_level, "gcs")
        scenario = load_scenario(args.scenario)
        team = [d.drone_id for d in scenario.drones] if args.team is None else [t for t in args.team.split(",") if t]
        known = {d.drone_id for d in scenario.drones}
        for t in team:
            if t not in known:
                raise ConfigError(f"--team: {t!r} is not a drone of scenario {scenario.name!r}")
        cfg = GcsConfig(
            cluster_size=args.cluster_size, mission_timeout_s=args.mission_timeout, approve_plans=args.approve_plans
        )
        return run(args.run, args.router, scenario, team, cfg, Path(args.out) if args.out else None, stop_on_signals())

    return run_main(body, "gcs")


if __name__ == "__main__":
    sys.exit(main())
