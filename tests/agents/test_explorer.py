"""The explorer agent (agents.explorer.fly_coverage: its driver over ExplorerCore) on the small
scenario, over the shared fakes: it takes off, flies its ring round the structure, reports what its
camera detects through the GCS link (each POI once, in reports kept until acknowledged), flies
home, lands at its waiting slot, and on its ring keeps clear of a drone the GCS's traffic shows
there. The driver's loop runs on the test's thread in sim time (fakes.SimStop: each of its pauses
moves the clock one step on); the test lets it run a while after it reports itself landed, then
stops it."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from agents import explorer as ex
from agents.core.explorer import CRUISE_M_S
from agents.planners.deconflict import DeconflictConfig
from protocol import keys
from protocol.home_slots import home_slots
from protocol.messages import Ack, AssignmentProgress, Command, DetectedPoi, PoiDetections, Traffic, TrafficEntry
from tests.agents.fakes import DT_S, agent_context

SCENARIOS = Path(__file__).parents[2] / "deploy" / "scenarios"
SMALL = str(SCENARIOS / "small.json")
ME = "explorer-1"
TICK_S = DT_S + 1e-9  # [s]
BLOCK_HALF_M = 6.0  # [m] the small scenario's block: 12 m cube centred on (0, 0, 6)


LANDED_PASSES = 20  # [-] loop passes it runs on the ground before the test stops it


def fly(monkeypatch, before=None):
    """Run the explorer until it has been landed LANDED_PASSES loop passes; returns its context."""
    ctx = agent_context(ME, SMALL, sim_stop=True)
    ctx = dataclasses.replace(ctx, prepared=ex.prepare(ctx.cfg, ctx.scenario))  # as agent_main does
    monkeypatch.setattr(ex, "Pilot", lambda vehicle, clock, stop: ctx.vehicle.pilot)
    if before is not None:
        before(ctx)
    landed = [0]

    def stop_a_while_after_landing() -> None:
        assert ctx.clock.t < 600.0, f"the explorer never landed (activity {ctx.board.get().activity})"
        if ctx.board.get().activity == "landed":
            landed[0] += 1
            if landed[0] >= LANDED_PASSES:
                ctx.stop.set()

    ctx.stop.on_wait.append(stop_a_while_after_landing)
    assert ex.fly_coverage(ctx) == 0
    # Landed, it stayed up (its loop going on, reporting) until told to stop.
    assert landed[0] == LANDED_PASSES
    return ctx


def track(ctx) -> np.ndarray:
    return np.array([p for _t, p in ctx.vehicle.pilot.track])


def phases(ctx) -> list[tuple[str, str]]:
    ctx.link._poll(ctx.clock.now_s())
    return [
        (m.assignment_id, m.phase)
        for m in ctx.bus.sent(keys.up(ctx.bus.ns, ME, keys.PROGRESS))
        if isinstance(m, AssignmentProgress)
    ]


def sectors_visited(points: np.ndarray, n: int = 36) -> set[int]:
    """Which of n equal sectors of bearing round the block's axis the points pass through."""
    bearings = np.arctan2(points[:, 1], points[:, 0])
    return {int((b + math.pi) / (2 * math.pi) * n) % n for b in bearings}


@pytest.fixture(scope="module")
def plain():
    mp = pytest.MonkeyPatch()
    try:
        yield fly(mp)
    finally:
        mp.undo()


def test_it_takes_off_flies_right_round_the_block_and_lands_at_its_slot(plain):
    ctx = plain
    calls = ctx.vehicle.calls
    assert calls[:4] == ["wait_healthy", "arm", "take_off", "offboard_start"]
    assert calls[-3:] == ["offboard_stop", "land", "wait_landed"] and not ctx.vehicle.in_air
    pts = track(ctx)
    # One explorer flies the whole ring: it passes every 10-degree bearing round the block, always
    # outside the block and its 2 m margin, at the ring's 12 m/s somewhere.
    assert sectors_visited(pts) == set(range(36))
    outside = np.max(np.abs(pts[:, :2]), axis=1) - BLOCK_HALF_M
    assert np.all((outside >= 2.0) | (pts[:, 2] >= 12.0 + 2.0))
    assert max(v for _t, v in ctx.vehicle.pilot.speeds) == pytest.approx(CRUISE_M_S, abs=1e-6)
    # Home: settled at its waiting slot, then landed straight below it.
    slot = np.asarray(home_slots(ctx.scenario, ctx.cfg.team)[ME])
    assert np.allclose(pts[-1], slot, atol=1e-6)
    assert np.allclose(ctx.vehicle.position_W, [slot[0], slot[1], 0.0])
    assert ctx.board.get().coverage_done and ctx.status().coverage_done


def test_it_reports_each_phase_of_its_coverage(plain):
    assert phases(plain) == [
        (f"{ME}-flight", "takeoff"),
        (f"{ME}-coverage", "exploring"),
        (f"{ME}-coverage", "returning"),
        (f"{ME}-coverage", "completed"),
    ]


def sighting(t_s: float, *pois: str) -> PoiDetections:
    return PoiDetections(
        t_s=t_s,
        drone_id=ME,
        report_id="",
        pois=tuple(DetectedPoi(pid, (0.0, -4.5, 5.0), (0.0, -1.0, 0.0), t_s) for pid in pois),
    )


def test_it_reports_each_detected_poi_once_in_numbered_reports_kept_until_acked(monkeypatch):
    def camera(ctx):  # the world's detection camera, at these sim times of the flight
        sensor = keys.sensor_detections(ctx.bus.ns, ME)
        ctx.bus.at(3.0, sensor, sighting(3.0, "poi-000"))
        ctx.bus.at(3.2, sensor, sighting(3.2, "poi-000", "poi-001"))  # poi-000 again
        ctx.bus.at(10.0, sensor, sighting(10.0, "poi-002"))

    ctx = fly(monkeypatch, camera)
    assert ctx.link.pending("detections") == 3
    ctx.link._poll(ctx.clock.now_s())
    reports = ctx.bus.sent(keys.up(ctx.bus.ns, ME, keys.DETECTIONS))
    # The first at once; the next batch one report period (1 s) after it; each POI in one report.
    assert [(r.report_id, [p.poi_id for p in r.pois]) for r in reports] == [
        (f"{ME}/d0001", ["poi-000"]),
        (f"{ME}/d0002", ["poi-001"]),
        (f"{ME}/d0003", ["poi-002"]),
    ]
    t1, t2, t3 = (r.t_s for r in reports)  # sim time advances 0.05 s a setpoint: one tick late at most
    assert 3.0 <= t1 <= 3.0 + TICK_S and t1 + 1.0 <= t2 <= t1 + 1.0 + TICK_S and 10.0 <= t3 <= 10.0 + TICK_S
    ctx.bus.publish(
        keys.down(ctx.bus.ns, ME, keys.ACK),
        Ack(t_s=ctx.clock.now_s(), drone_id=ME, kind="detections", ids=tuple(r.report_id for r in reports)),
    )
    ctx.link._poll(ctx.clock.now_s())
    assert ctx.link.pending("detections") == 0


def test_on_its_ring_it_keeps_clear_of_a_drone_the_traffic_shows_there(monkeypatch, plain):
    # A photographer hovering on the ring half-way round, for good: the GCS's traffic says so
    # every 0.5 s (the link steps as often, as its thread would).
    ring = track(plain)
    spot = ring[np.argmax(np.linalg.norm(ring[:, :2] - ring[0, :2], axis=1))]

    def traffic(ctx):
        last = [-1.0]

        def gcs_and_link() -> None:
            now = ctx.clock.now_s()
            if now - last[0] >= 0.5:
                last[0] = now
                ctx.bus.publish(
                    keys.down(ctx.bus.ns, ME, keys.TRAFFIC),
                    Traffic(
                        t_s=now,
                        drone_id=ME,
                        others=(
                            TrafficEntry(
                                drone_id="photographer-2",
                                p_W=tuple(float(x) for x in spot),
                                v_W=(0.0, 0.0, 0.0),
                                t_s=now,
                            ),
                        ),
                    ),
                )
                ctx.link._poll(now)

        ctx.stop.on_wait.append(gcs_and_link)

    ctx = fly(monkeypatch, traffic)
    pts = track(ctx)
    assert np.linalg.norm(ring - spot, axis=1).min() < 1.0  # the plain flight went right through it
    nearest_m = float(np.linalg.norm(pts - spot, axis=1).min())
    assert nearest_m >= DeconflictConfig().radius_m, f"came within {nearest_m:.1f} m of it"
    assert sectors_visited(pts) == set(range(36))  # and still flew the whole ring


def test_a_land_order_mid_ring_ends_the_coverage_and_it_lands_at_its_slot(monkeypatch, plain):
    # The GCS winds the mission up (e.g. its timeout) while the explorer is a quarter round its ring.
    ring = track(plain)
    t_order = 0.25 * len(ring) * DT_S  # [s] sim time: the plain flight is one setpoint per DT_S
    command_key = keys.down(keys.RunNamespace("t0"), ME, keys.COMMAND)

    def gcs(ctx):
        ctx.bus.at(t_order, command_key, Command(t_s=t_order, drone_id=ME, command_id=f"c-{ME}/land", command="land"))

        def link() -> None:  # the link's own thread, stepped with the flight
            ctx.link._poll(ctx.clock.now_s())

        ctx.stop.on_wait.append(link)

    ctx = fly(monkeypatch, gcs)
    pts = track(ctx)
    # It did not finish the ring: far fewer bearings than the whole way round, and no coverage_done.
    assert len(sectors_visited(pts)) < 30 and not ctx.status().coverage_done
    assert len(pts) < 0.75 * len(ring)
    # It stopped, flew home and landed there, reporting as a finished coverage does.
    slot = np.asarray(home_slots(ctx.scenario, ctx.cfg.team)[ME])
    assert np.allclose(pts[-1], slot, atol=1e-6)
    assert ctx.vehicle.calls[-3:] == ["offboard_stop", "land", "wait_landed"] and not ctx.vehicle.in_air
    # (each report resent until acknowledged, and no GCS acknowledges here: once each, in order)
    assert list(dict.fromkeys(phases(ctx))) == [
        (f"{ME}-flight", "takeoff"),
        (f"{ME}-coverage", "exploring"),
        (f"{ME}-coverage", "returning"),
        (f"{ME}-coverage", "completed"),
    ]
    # The order was acknowledged, so the GCS knows it was heard.
    acks = [m for m in ctx.bus.sent(keys.up(ctx.bus.ns, ME, keys.ACK)) if isinstance(m, Ack)]
    assert any(a.kind == "command" and a.ids == (f"c-{ME}/land",) for a in acks)
    # Outside the block's margin all the way (stopping and going home are planned flights too).
    outside = np.max(np.abs(pts[:, :2]), axis=1) - BLOCK_HALF_M
    assert np.all((outside >= 2.0) | (pts[:, 2] >= 12.0 + 2.0))
