"""The world process: owns the sim clock and plays every sensor that needs ground truth.

    python -m sim.world --run RUN --router EP --scenario FILE [--pois SET] [--speed X] [--out DIR]

It announces the clock, listens to every autopilot's truth state, runs the explorers' detection
camera, answers photographers' capture requests with photos and their quality terms, monitors
collisions and separation, records the mission and keeps `DIR/world_report.json` up to date.
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from protocol import keys
from protocol.camera import EXPLORER_CAMERA, PHOTOGRAPHER_CAMERA
from protocol.clock import SimClock
from protocol.errors import DecodeError
from protocol.keys import RunNamespace
from protocol.messages import CaptureRequest, ClockInfo, DetectedPoi, PhotoPoi, PhotoRecord, PoiDetections, VehicleState
from protocol.scenario import Scenario, load_scenario, role_of
from protocol.transport.bus import Bus, BusConfig, open_bus
from protocol.transport.lockstep import LockstepClock
from protocol.transport.runtime import (
    CLOCK,
    Clock,
    OneLineArgumentParser,
    Stopped,
    add_common_args,
    mark_run,
    positive_float_arg,
    run_main,
    setup_logging,
    stop_on_signals,
    wait_for_clock,
    write_json_atomic,
)
from sim.world.detection import DetectionConfig, detect_pois
from sim.world.recorder import FlightTimes, Recorder
from sim.world.safety import ClosestApproach, SafetyMonitor
from sim.world.scene import Scene
from sim.world.scoring import ScoringConfig, photo_quality

log = logging.getLogger(__name__)

_LOOP_PERIOD_S = 0.01  # [wall s]
_CLOCK_PERIOD_S = 0.5  # [wall s] how often the clock is re-announced
_REPORT_PERIOD_S = 2.0  # [wall s]
_STATE_TIMEOUT_S = 1.0  # [wall s] a state older than this is not used by sensors
# Truth states held between two loops: 4 s of 10 drones at 50 Hz. Beyond, the oldest are dropped
# and the safety sweep spans the gap with a straight segment between the states that did arrive.
_TRUTH_CAPACITY = 2048
# The safety check runs on what arrived since its last run: the sweep makes it exact at any rate,
# and its cost is mostly per call, so it runs at most this often [wall s].
_SAFETY_PERIOD_S = 0.05


class World:
    """Sensors and recording over the ground truth of every drone, and safety on every state of it."""

    def __init__(self, bus: Bus, scene: Scene, clock: Clock, out_dir: Path | None) -> None:
        self.bus = bus
        self.scene = scene
        self.clock = clock
        self.out_dir = out_dir
        self.scoring = ScoringConfig()
        self.detection = DetectionConfig()
        self.safety = SafetyMonitor(scene.boxes)
        self.flights = FlightTimes()
        self.recorder = Recorder(out_dir)
        self.states: dict[str, tuple[VehicleState, float]] = {}  # id -> (state, wall time received)
        self.detected: dict[str, float] = {}  # poi id -> first detection sim time
        self.photos = 0
        self._next_detection_s: dict[str, float] = {}
        self._unchecked: list[VehicleState] = []  # truth states not yet seen by the safety monitor
        self._next_safety_s = -math.inf  # [wall s]
        ns = bus.ns
        self._truth = bus.subscribe(keys.truth(ns, "*"), VehicleState, capacity=_TRUTH_CAPACITY)
        self._captures = bus.subscribe(keys.camera_capture(ns, "*"), CaptureRequest, capacity=256)

    def step(self, wall_s: float) -> None:
        now_s = self.clock.now_s()
        for key, state in self._truth.drain():
            if keys.last_segment(key) != state.drone_id:  # a state under another drone's key is not trusted
                self.bus.note_reject(key, DecodeError("sender_mismatch", f"state claims drone {state.drone_id!r}"))
                continue
            self.states[state.drone_id] = (state, wall_s)
            self.flights.update(state)
            self.recorder.state(state)
            self._detect_if_due(state)
            self._unchecked.append(state)
        fresh = {d: s for d, (s, seen) in self.states.items() if wall_s - seen <= _STATE_TIMEOUT_S}
        if wall_s >= self._next_safety_s:
            self._next_safety_s = wall_s + _SAFETY_PERIOD_S
            # A drone silent past the timeout is forgotten (no contact with where it was last seen).
            self.safety.forget(d for d in self.states if d not in fresh)
            self._check_safety()
        for key, req in self._captures.drain():
            if keys.last_segment(key.rsplit("/", 1)[0]) != req.drone_id:
                self.bus.note_reject(key, DecodeError("sender_mismatch", f"capture claims drone {req.drone_id!r}"))
                continue
            self._capture(req, fresh.get(req.drone_id), now_s)

    def _check_safety(self) -> None:
        """Every truth state that arrived, not the latest of each drone: the sweep between
        consecutive states catches what a slow loop would step over."""
        states, self._unchecked = self._unchecked, []
        for event in self.safety.update(states):
            log.warning("collision: %s with %s at %s", event.drone_id, event.other, event.p_W)
            self.recorder.event(event.t_s, "collision", drone_id=event.drone_id, other=event.other, p_W=event.p_W)

    def _detect_if_due(self, state: VehicleState) -> None:
        """A detection pass on this truth state if one is due by its own time stamp: passes follow
        the states as they were flown, not the world's loop, so a loop that falls behind (a busy
        host) makes them late, never fewer. The detection payload works in flight only: a camera
        on the ground (before take-off) would start the scoring clock at a moment that depends
        only on process start-up."""
        drone_id = state.drone_id
        if role_of(drone_id) != "explorer" or not state.in_air:
            return
        if state.t_s >= self._next_detection_s.get(drone_id, -math.inf):
            self._next_detection_s[drone_id] = state.t_s + self.detection.period_s
            self._detect(drone_id, state, state.t_s)

    def _detect(self, drone_id: str, state: VehicleState, now_s: float) -> None:
        seen = detect_pois(self.scene, EXPLORER_CAMERA, np.asarray(state.p_W), np.asarray(state.q_BW))
        if not seen:
            return
        for poi in seen:
            if poi.poi_id not in self.detected:
                self.detected[poi.poi_id] = now_s
                self.recorder.event(now_s, "poi_seen", drone_id=drone_id, poi_id=poi.poi_id)
        pois = tuple(DetectedPoi(poi_id=p.poi_id, p_W=_tup(p.p_W), n_W=_tup(p.n_W), t_detected_s=now_s) for p in seen)
        self.bus.publish(
            keys.sensor_detections(self.bus.ns, drone_id),
            PoiDetections(t_s=now_s, drone_id=drone_id, report_id="", pois=pois),
        )

    def _capture(self, req: CaptureRequest, state: VehicleState | None, now_s: float) -> None:
        if state is None:
            log.warning("capture %s from %s: no fresh state of that drone, no photo", req.photo_id, req.drone_id)
            return
        # Move the pose from the sample's time to the trigger's, along its velocity.
        p_W = np.asarray(state.p_W) + np.asarray(state.v_W) * max(0.0, min(req.t_s - state.t_s, 0.2))
        shown = []
        for poi in self.scene.pois:
            terms = photo_quality(
                PHOTOGRAPHER_CAMERA,
                self.scoring,
                poi.p_W,
                p_W,
                np.asarray(state.v_W),
                np.asarray(state.q_BW),
                self.scene.poi_visible(poi, p_W),
            )
            if terms.q > 0.0:
                shown.append(
                    PhotoPoi(
                        poi_id=poi.poi_id,
                        q=terms.q,
                        q_blur=terms.q_blur,
                        q_res=terms.q_res,
                        q_area=terms.q_area,
                        depth_m=terms.depth_m,
                    )
                )
        photo = PhotoRecord(
            t_s=req.t_s,
            drone_id=req.drone_id,
            photo_id=req.photo_id,
            p_W=_tup(p_W),
            v_W=state.v_W,
            q_BW=state.q_BW,
            pois=tuple(shown),
        )
        self.photos += 1
        self.recorder.event(
            now_s,
            "photo",
            drone_id=req.drone_id,
            photo_id=req.photo_id,
            pois={p.poi_id: round(p.q, 3) for p in shown},
            terms={p.poi_id: [round(p.q_blur, 3), round(p.q_res, 3), round(p.q_area, 3)] for p in shown},
            speed_m_s=round(float(np.linalg.norm(state.v_W)), 3),
        )
        self.bus.publish(keys.camera_photo(self.bus.ns, req.drone_id), photo)

    def report(self) -> dict:
        self._check_safety()  # what arrived since the last check counts in the report
        return {
            "collisions": [
                {"t_s": c.t_s, "drone_id": c.drone_id, "other": c.other, "p_W": c.p_W} for c in self.safety.collisions
            ],
            "min_separation_m": self.safety.min_separation_m,
            "min_photographer_separation_m": self.safety.min_photographer_separation_m,
            "closest_approach": _approach(self.safety.closest),
            "closest_photographer_approach": _approach(self.safety.closest_photographers),
            "takeoff_s": self.flights.takeoff_s,
            "landing_s": self.flights.landing_s,
            "distance_m": {k: round(v, 2) for k, v in self.flights.distance_m.items()},
            "pois_seen_by_explorers": self.detected,
            "photos_taken": self.photos,
            "separation_series": _downsample(self.safety.samples),
        }

    def close(self) -> None:
        self.recorder.close()


def _approach(a: ClosestApproach | None) -> dict | None:
    return None if a is None else {"t_s": round(a.t_s, 3), "pair": list(a.pair), "distance_m": round(a.distance_m, 3)}


def _tup(v: np.ndarray) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def _downsample(samples: list, period_s: float = 1.0) -> list[list[float]]:
    """[t, min, mean, min between photographers] at most once per `period_s` of sim time."""
    out, next_t = [], -1e18
    for s in samples:
        if s.t_s >= next_t:
            next_t = s.t_s + period_s
            out.append([round(s.t_s, 2), s.min_m, s.mean_m, s.min_photographers_m])
    return out


def run(
    run_id: str,
    router: str,
    scenario: Scenario,
    poi_set: str | None,
    speed: float,
    out_dir: Path | None,
    stop: threading.Event,
    loop_period_s: float = _LOOP_PERIOD_S,
    lockstep: bool = False,
) -> int:
    """The world until `stop`: in real time it owns the clock (announces it at `speed`); under
    the lockstep it joins the router's (its joining starts the ticks) and steps once per tick."""
    scene = Scene(scenario, poi_set)
    ns = RunNamespace(run_id)
    with open_bus(BusConfig(router_endpoint=router), ns) as bus:
        if lockstep:
            clock: Clock = wait_for_clock(bus, stop, member="world")
        else:
            clock = SimClock.starting_now(speed)
            CLOCK.clock = clock
        world = World(bus, scene, clock, out_dir)
        speed_label = "max" if math.isinf(clock.speed) else clock.speed
        world.recorder.event(0.0, "world_start", scenario=scenario.name, pois=len(scene.pois), speed=speed_label)
        reports = _Reports(world, out_dir)
        try:
            if isinstance(clock, LockstepClock):
                while not stop.is_set():
                    world.step(clock.now_s())  # freshness and safety periods in sim time
                    reports.write_if_due()
                    clock.advance(stop)
            else:
                next_clock = 0.0
                while not stop.is_set():
                    wall = time.time()
                    if wall >= next_clock:
                        next_clock = wall + _CLOCK_PERIOD_S
                        info = ClockInfo(t_s=clock.now_s(), run=run_id, epoch_wall_s=clock.epoch_wall_s, speed=speed)
                        bus.publish(keys.clock(ns), info)
                    world.step(wall)
                    reports.write_if_due()
                    stop.wait(loop_period_s)
        except Stopped:
            pass
        finally:
            reports.write()
            world.close()
            if isinstance(clock, LockstepClock):
                log.info("lockstep: %d messages arrived late %s", clock.gate.late, clock.gate.late_keys)
                clock.close()
    return 0


class _Reports:
    """world_report.json, rewritten every `_REPORT_PERIOD_S` of wall time (a file for people)."""

    def __init__(self, world: World, out_dir: Path | None) -> None:
        self.world, self.out_dir, self._next = world, out_dir, 0.0

    def write_if_due(self) -> None:
        if self.out_dir is not None and time.monotonic() >= self._next:
            self._next = time.monotonic() + _REPORT_PERIOD_S
            self.write()

    def write(self) -> None:
        if self.out_dir is not None:
            write_json_atomic(self.out_dir / "world_report.json", self.world.report())


def main(argv: Sequence[str] | None = None) -> int:
    parser = OneLineArgumentParser(prog="flocksight world", description=__doc__.split("\n")[0])
    add_common_args(parser)
    parser.add_argument("--scenario", required=True, help="scenario file")
    parser.add_argument("--pois", default=None, help="POI set of the scenario (default: its default set)")
    parser.add_argument("--speed", type=positive_float_arg, default=1.0, help="sim seconds per wall second")
    parser.add_argument(
        "--lockstep",
        action="store_true",
        help="join the router's lockstep clock (its --lockstep) instead of owning one",
    )
    parser.add_argument("--out", default=None, help="folder for the recording and world_report.json")
    # Test only: a world made slow (as on an overloaded host), to show safety misses nothing.
    parser.add_argument("--loop-period-s", type=positive_float_arg, default=_LOOP_PERIOD_S, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    mark_run(args.run)

    def body() -> int:
        setup_logging(args.log_level, "world")
        scenario = load_scenario(args.scenario)
        scenario.pois(args.pois)  # a missing POI set is a usage error before anything starts
        out = Path(args.out) if args.out else None
        stop = stop_on_signals()
        return run(args.run, args.router, scenario, args.pois, args.speed, out, stop, args.loop_period_s, args.lockstep)

    return run_main(body, "world")


if __name__ == "__main__":
    sys.exit(main())
