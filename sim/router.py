"""The run's hub: a Zenoh router session with the relay inside it.

The relay forwards the uplink topics from `up/<id>/` to `gcs/in/<id>/` and the downlink topics
from `gcs/out/<id>/` to `down/<id>/` (`protocol/topics.py`) only while `LinkGate` says the drone's
link is open, and never drone to drone; a key of no link topic is withheld and counted as a
rejection. It forwards bytes as they are (a radio does not parse), counts what it passes and
withholds per drone, and can add loss and latency for tests. On start it prints
`READY <endpoint>` so a launcher that asked for port 0 learns the real one.

    python -m sim.router --run RUN --scenario FILE [--listen tcp/127.0.0.1:0]
"""

from __future__ import annotations

import heapq
import logging
import re
import sys
import threading
import time
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from protocol import keys, topics
from protocol.errors import DecodeError
from protocol.keys import RunNamespace
from protocol.messages import ClockInfo, LinkCount, RelayStats
from protocol.scenario import Scenario, load_scenario
from protocol.topics import Route
from protocol.transport.bus import Bus, open_router_bus, router_locators
from protocol.transport.lockstep import TICK_S, TickMaster
from protocol.transport.runtime import (
    CLOCK,
    OneLineArgumentParser,
    mark_run,
    run_main,
    setup_logging,
    speed_arg,
    stop_on_signals,
    wait_for_clock,
    write_json_atomic,
)
from protocol.vocabulary import DRONE_ID_PATTERN
from sim.relay import LinkGate, RelayConfig

log = logging.getLogger(__name__)

_LOOP_SLEEP_S = 0.002  # relay polling period [wall s]: sub-ms forwarding cost, ~2 ms added latency
_STATS_PERIOD_S = 1.0  # [wall s]
_STATS_TICKS = 50  # under the lockstep: relay stats every 50 ticks (1 sim s)


class Relay:
    """Drains the link sides, gates each message on the drone's link state and forwards it."""

    def __init__(self, bus: Bus, gate: LinkGate, cfg: RelayConfig, rng: np.random.Generator) -> None:
        self._bus = bus
        self._gate = gate
        self._cfg = cfg
        self._rng = rng
        ns = bus.ns
        self._truth = bus.subscribe(topics.TRUTH, capacity=1024)
        self._up = bus.subscribe_raw(keys.up(ns, "*", "**"), capacity=4096)
        self._down = bus.subscribe_raw(keys.gcs_out(ns, "*", "**"), capacity=4096)
        self._delayed: list[tuple[float, int, str, bytes]] = []
        self._seq = 0
        self.counts: dict[str, list[int]] = defaultdict(lambda: [0, 0, 0, 0])  # up fwd/drop, down fwd/drop

    def step(self, wall_s: float) -> None:
        for _key, state in self._truth.drain():
            self._gate.update_pose(state.drone_id, np.asarray(state.p_W), wall_s)
        for key, payload in self._up.drain():
            self._route(key, payload, wall_s, upward=True)
        for key, payload in self._down.drain():
            self._route(key, payload, wall_s, upward=False)
        while self._delayed and self._delayed[0][0] <= wall_s:
            _, _, out_key, payload = heapq.heappop(self._delayed)
            self._bus.publish_raw(out_key, payload)

    def _route(self, key: str, payload: bytes, wall_s: float, upward: bool) -> None:
        parts = keys.split_link_key(self._bus.ns, key)
        if parts is None:
            return
        _side, drone_id, name = parts
        try:
            topic = topics.on_link(Route.UP if upward else Route.DOWN, name)
        except ValueError as err:  # not the radio's traffic: never forwarded
            self._bus.note_reject(key, DecodeError("unknown_topic", str(err)))
            return
        out_key = topic.sub_key(self._bus.ns, drone_id)
        counts = self.counts[drone_id]
        base = 0 if upward else 2
        if not self._gate.is_open(drone_id, wall_s) or (
            self._cfg.loss_prob > 0.0 and self._rng.random() < self._cfg.loss_prob
        ):
            counts[base + 1] += 1
            return
        counts[base] += 1
        if self._cfg.latency_s > 0.0:
            self._seq += 1
            heapq.heappush(self._delayed, (wall_s + self._cfg.latency_s, self._seq, out_key, payload))
        else:
            self._bus.publish_raw(out_key, payload)

    def stats(self, t_s: float, wall_s: float) -> RelayStats:
        links = tuple(
            LinkCount(
                drone_id=d,
                up_forwarded=c[0],
                up_dropped=c[1],
                down_forwarded=c[2],
                down_dropped=c[3],
                in_comm=self._gate.is_open(d, wall_s),
            )
            for d, c in sorted(self.counts.items())
            if _valid_id(d)
        )
        return RelayStats(t_s=t_s, links=links)


def _valid_id(drone_id: str) -> bool:
    return re.fullmatch(DRONE_ID_PATTERN, drone_id) is not None


def run(
    run_id: str,
    scenario: Scenario,
    listen: str,
    cfg: RelayConfig,
    seed: int,
    stop: threading.Event,
    lockstep_speed: float | None = None,
    out_dir: Path | None = None,
) -> int:
    """The router until `stop`; with `lockstep_speed` (0: as fast as the processes go) it is also
    the lockstep's master, and the relay forwards each tick's traffic at the tick's end."""
    ns = RunNamespace(run_id)
    gate = LinkGate(np.asarray(scenario.antenna_W), scenario.boxes(), cfg)
    with open_router_bus(listen, ns) as bus:
        locators = router_locators(bus.session)
        print(f"READY {locators[0] if locators else listen}", flush=True)
        relay = Relay(bus, gate, cfg, np.random.default_rng(seed))
        try:
            if lockstep_speed is None:
                _relay_in_real_time(bus, relay, stop)
            else:
                _relay_in_lockstep(bus, relay, stop, run_id, lockstep_speed, out_dir)
        finally:
            log.info("relay counts (up fwd, up drop, down fwd, down drop): %s", dict(relay.counts))
    return 0


def _relay_in_real_time(bus: Bus, relay: Relay, stop: threading.Event) -> None:
    clock_thread_stop = threading.Event()
    # The router starts before the world, so sim time is learnt in the background.
    threading.Thread(target=_learn_clock, args=(bus, clock_thread_stop), daemon=True).start()
    next_stats = time.time() + _STATS_PERIOD_S
    try:
        while not stop.is_set():
            now = time.time()
            relay.step(now)
            if now >= next_stats:
                next_stats = now + _STATS_PERIOD_S
                t_s = CLOCK.clock.now_s() if CLOCK.clock is not None else 0.0
                bus.publish(topics.RELAY_STATS, relay.stats(t_s, now))
            time.sleep(_LOOP_SLEEP_S)
    finally:
        clock_thread_stop.set()


def _relay_in_lockstep(
    bus: Bus, relay: Relay, stop: threading.Event, run_id: str, speed: float, out_dir: Path | None
) -> None:
    """The master grants ticks from the world's joining on; at each tick's end the relay forwards
    what was sent in it (gated on the poses of that tick), before the next grant."""

    def at_tick_end(k: int) -> None:
        now_s = k * TICK_S
        relay.step(now_s)
        if k % _STATS_TICKS == 0:
            bus.publish(topics.RELAY_STATS, relay.stats(now_s, now_s))

    master = TickMaster(bus, TICK_S, speed, start_when="world", at_tick_end=at_tick_end)
    CLOCK.clock = master
    announcing = threading.Event()
    announcer = threading.Thread(target=_announce, args=(bus, master, run_id, speed, announcing), daemon=True)
    announcer.start()
    try:
        master.run(stop)
    finally:
        announcing.set()
        announcer.join(timeout=2.0)
        master.close()
        report = master.report()
        log.info("lockstep: %s", report)
        if out_dir is not None:
            write_json_atomic(out_dir / "lockstep.json", report)


def _announce(bus: Bus, master: TickMaster, run_id: str, speed: float, stop: threading.Event) -> None:
    """ClockInfo on wall time: how every process learns that this run is in lockstep."""
    epoch = time.time()
    while not stop.is_set():
        info = ClockInfo(t_s=master.now_s(), run=run_id, epoch_wall_s=epoch, speed=speed, lockstep=True, tick_s=TICK_S)
        bus.publish(topics.CLOCK, info)
        stop.wait(0.5)


def _learn_clock(bus: Bus, stop: threading.Event) -> None:
    try:
        wait_for_clock(bus, stop, timeout_s=3600.0)
    except Exception:  # the clock only stamps log lines and stats here
        pass


def main(argv: Sequence[str] | None = None) -> int:
    parser = OneLineArgumentParser(prog="flocksight router", description=__doc__.split("\n")[0])
    parser.add_argument("--run", required=True)
    parser.add_argument("--scenario", required=True, help="scenario file (obstacles and GCS antenna)")
    parser.add_argument("--listen", default="tcp/127.0.0.1:7447", help="endpoint to listen on; port 0 picks one")
    parser.add_argument("--d-max", type=float, default=None, help="radio range [m] (default: the scenario's)")
    parser.add_argument("--loss", type=float, default=0.0, help="extra drop probability for tests")
    parser.add_argument("--latency", type=float, default=0.0, help="extra latency [wall s] for tests")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None, help="folder for lockstep.json (the clock's report)")
    parser.add_argument(
        "--lockstep",
        type=speed_arg,
        default=None,
        metavar="SPEED",
        help="be the lockstep clock's master: at most SPEED sim s per wall s ('max': no cap)",
    )
    parser.add_argument("--log-level", default="warning")
    args = parser.parse_args(argv)
    mark_run(args.run)

    def body() -> int:
        setup_logging(args.log_level, "router")
        scenario = load_scenario(args.scenario)
        cfg = RelayConfig(
            d_max_m=args.d_max if args.d_max is not None else scenario.comm.d_max_m,
            loss_prob=args.loss,
            latency_s=args.latency,
        )
        return run(
            args.run,
            scenario,
            args.listen,
            cfg,
            args.seed,
            stop_on_signals(),
            args.lockstep,
            Path(args.out) if args.out else None,
        )

    return run_main(body, "router")


if __name__ == "__main__":
    sys.exit(main())
