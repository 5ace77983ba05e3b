"""Store-and-forward delivers everything through a lossy, slow radio, and the GCS counts it once.

Real router (30 % loss each way, 0.1 s latency, seeded), real world (the clock) and real GCS
processes; the drones' side is the real `agents.link.GcsLink` (and its `protocol.transport.outbox.Outbox`)
in this process. An explorer queues detection reports and a photographer queues photos; each must
reach the GCS, be acknowledged and leave the outbox, and the copies that the lost acks cause must
not be counted twice (one detection event per POI, one entry per photo).
"""

from __future__ import annotations

import collections
import json
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from agents.link import GcsLink
from protocol import keys, topics
from protocol.keys import RunNamespace
from protocol.messages import Ack, DetectedPoi, PhotoPoi, PhotoRecord, PoiDetections, RelayStats, VehicleState
from protocol.transport.bus import BusConfig, open_bus
from protocol.transport.runtime import wait_for_clock
from tests.multiprocess.conftest import SCENARIOS

N_REPORTS = 30  # explorer-1's detection reports, one POI each
N_PHOTOS = 15  # photographer-1's photos, of the first N_PHOTOS of those POIs
POSES_W = {"explorer-1": (0.0, -10.0, 5.0), "photographer-1": (6.0, -12.0, 5.0)}  # both in comm
DEADLINE_S = 60.0  # [wall s] for all to be acknowledged; ~2 s unloaded
_POSE_PERIOD_S = 0.1  # [wall s] well within the relay's 1.5 s pose timeout


def _report(i: int) -> PoiDetections:
    return PoiDetections(
        t_s=1.0,
        drone_id="explorer-1",
        report_id=f"explorer-1/d{i:04d}",
        pois=(DetectedPoi(f"poi-{i:03d}", (float(i), -4.5, 5.0), (0.0, -1.0, 0.0), 1.0),),
    )


def _photo(i: int) -> PhotoRecord:
    return PhotoRecord(
        t_s=2.0,
        drone_id="photographer-1",
        photo_id=f"photographer-1/ph{i:04d}",
        p_W=(float(i), -10.0, 5.0),
        v_W=(0, 0, 0),
        q_BW=(1.0, 0.0, 0.0, 0.0),
        pois=(PhotoPoi(f"poi-{i:03d}", q=0.9, q_blur=1.0, q_res=0.9, q_area=1.0, depth_m=5.5),),
    )


def _read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):  # not written yet
        return None


@pytest.mark.timeout(180)
def test_store_and_forward_delivers_everything_at_30_percent_loss(procs, run_id, tmp_path):
    _router, endpoint = procs.start_router(run_id, "small.json", "--loss", "0.3", "--latency", "0.1", "--seed", "7")
    scenario = str(SCENARIOS / "small.json")
    common = ["--run", run_id, "--router", endpoint]
    procs.start("world", "sim.world", *common, "--scenario", scenario, "--speed", "4")
    out = tmp_path / "gcs"
    gcs = procs.start("gcs", "gcs", *common, "--scenario", scenario, "--out", str(out))

    with open_bus(BusConfig(router_endpoint=endpoint), RunNamespace(run_id)) as bus:
        ns = bus.ns
        # The GCS acks every copy it hears (an ack can be lost too): its acks count its receipts.
        gcs_acks = bus.subscribe(keys.gcs_out(ns, "*", keys.ACK), Ack, capacity=8192)
        stats_inbox = bus.subscribe(keys.relay_stats(ns), RelayStats, capacity=16)
        clock = wait_for_clock(bus, threading.Event(), timeout_s=30.0)
        explorer = GcsLink(bus, "explorer-1", clock, status_fn=lambda: None)
        photographer = GcsLink(bus, "photographer-1", clock, status_fn=lambda: None)
        heard: collections.Counter[str] = collections.Counter()  # message id -> copies the GCS heard
        stats: list[RelayStats] = []
        next_pose = 0.0

        def wait(done, what: Callable[[], str], deadline_s: float = DEADLINE_S) -> None:
            """Keep the drones' poses fresh and record what the GCS hears until `done()`."""
            nonlocal next_pose
            end = time.monotonic() + deadline_s
            while not done():
                assert time.monotonic() < end, f"not within {deadline_s:.0f} s: {what()}"
                if time.monotonic() >= next_pose:
                    next_pose = time.monotonic() + _POSE_PERIOD_S
                    for drone, p_W in POSES_W.items():
                        bus.publish(
                            keys.truth(ns, drone),
                            VehicleState(
                                t_s=clock.now_s(),
                                drone_id=drone,
                                p_W=p_W,
                                v_W=(0, 0, 0),
                                q_BW=(1, 0, 0, 0),
                                w_B=(0, 0, 0),
                            ),
                        )
                for _key, ack in gcs_acks.drain():
                    heard.update(ack.ids)
                stats.extend(s for _key, s in stats_inbox.drain())
                time.sleep(0.02)

        try:
            explorer.start()
            photographer.start()
            for i in range(N_REPORTS):
                explorer.queue(topics.DETECTIONS, f"explorer-1/d{i:04d}", _report(i))
            wait(lambda: explorer.pending() == 0, lambda: f"reports acknowledged ({explorer.pending()} left)")
            # Photos after the reports, as in a mission (the GCS assigns only POIs it has heard of).
            for i in range(N_PHOTOS):
                photographer.queue(topics.PHOTO, f"photographer-1/ph{i:04d}", _photo(i))
            wait(lambda: photographer.pending() == 0, lambda: f"photos acknowledged ({photographer.pending()} left)")
            assert (explorer.acked, photographer.acked) == (N_REPORTS, N_PHOTOS), "each acknowledged once"
            n_stats = len(stats)
            wait(lambda: len(stats) > n_stats, lambda: "RelayStats after the last ack")
        finally:
            explorer.close()
            photographer.close()

    expected_ids = {f"explorer-1/d{i:04d}" for i in range(N_REPORTS)} | {
        f"photographer-1/ph{i:04d}" for i in range(N_PHOTOS)
    }
    assert set(heard) == expected_ids, "the GCS heard (and acked) every message"
    assert sum(heard.values()) > len(expected_ids), (
        f"lost acks should have made the GCS hear some messages twice: {sum(heard.values())} copies"
    )
    links = {c.drone_id: c for c in stats[-1].links}
    for drone in POSES_W:
        assert links[drone].up_dropped > 0 and links[drone].down_dropped > 0, f"no loss: {links[drone]}"

    assert_the_gcs_counted_each_once(gcs, out)


def assert_the_gcs_counted_each_once(gcs, out: Path) -> None:
    """Its ledger and events (written as it stops): one detection per POI, one credit per photo."""
    gcs.send_signal(signal.SIGTERM)  # its last ledger and events are written on the way out
    assert gcs.wait(timeout=30.0) == 0
    ledger = _read_json(out / "gcs_ledger.json")
    assert ledger is not None
    pois = {p["poi_id"]: p for p in ledger["pois"]}
    assert sorted(pois) == [f"poi-{i:03d}" for i in range(N_REPORTS)]
    for i in range(N_REPORTS):
        poi = pois[f"poi-{i:03d}"]
        assert poi["reported_by"] == "explorer-1"
        assert poi["photos"] == ([f"photographer-1/ph{i:04d}"] if i < N_PHOTOS else []), poi
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    detected = collections.Counter(e["poi_id"] for e in events if e["event"] == "poi_detected")
    credited = collections.Counter(e["poi_id"] for e in events if e["event"] == "credited")
    assert detected == {f"poi-{i:03d}": 1 for i in range(N_REPORTS)}, "one detection event per POI"
    assert credited == {f"poi-{i:03d}": 1 for i in range(N_PHOTOS)}, "one credit per photo"
    assert ledger["quality_sum"] == pytest.approx(0.9 * N_PHOTOS)
