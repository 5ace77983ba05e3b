"""Malformed, oversized and wrong-version messages are rejected with a reason; nothing crashes."""
from __future__ import annotations

import json
import signal
import time

import msgpack
import pytest

from protocol import keys
from protocol.bus import BusConfig, open_bus
from protocol.codec import MAX_MESSAGE_BYTES, encode
from protocol.keys import RunNamespace
from protocol.messages import Ack, DetectedPoi, PoiDetections
from tests.multiprocess.conftest import SCENARIOS


@pytest.mark.timeout(90)
def test_gcs_survives_bad_messages_and_still_acks_good_ones(procs, run_id, tmp_path):
    _router, endpoint = procs.start_router(run_id)
    scenario = str(SCENARIOS / "small.json")
    common = ["--run", run_id, "--router", endpoint]
    procs.start("world", "sim.world", *common, "--scenario", scenario)
    gcs = procs.start("gcs", "gcs", *common, "--scenario", scenario, "--out", str(tmp_path))
    good = PoiDetections(t_s=1.0, drone_id="explorer-1", report_id="explorer-1/d0001",
                         pois=(DetectedPoi("poi-000", (0.0, -4.5, 5.0), (0.0, -1.0, 0.0), 1.0),))
    wrong_version = msgpack.unpackb(encode(good))
    wrong_version["v"] = 7
    bad_field = msgpack.unpackb(encode(good))
    bad_field["body"]["pois"][0]["p_W"] = [0.0, "north", 5.0]
    junk = [b"\xc1garbage", b"\x00" * (MAX_MESSAGE_BYTES + 10), msgpack.packb(wrong_version),
            msgpack.packb(bad_field), msgpack.packb({"type": "Unheard", "v": 1, "body": {}})]
    with open_bus(BusConfig(router_endpoint=endpoint), RunNamespace(run_id)) as bus:
        acks = bus.subscribe(keys.gcs_out(bus.ns, "explorer-1", keys.ACK), Ack)
        time.sleep(1.0)  # the GCS waits for the world's clock, then subscribes
        key = keys.gcs_in(bus.ns, "explorer-1", keys.DETECTIONS)
        got = []
        deadline = time.time() + 20.0
        while not got and time.time() < deadline:
            for payload in junk:
                bus.publish_raw(key, payload)
            bus.publish(key, good)
            time.sleep(0.3)
            got = [a for _k, a in acks.drain() if a.kind == "detections"]
        assert got and got[0].ids == ("explorer-1/d0001",)
        assert gcs.poll() is None, "the GCS is still running"
    gcs.send_signal(signal.SIGTERM)
    assert gcs.wait(timeout=15) == 0
    ledger = json.loads((tmp_path / "gcs_ledger.json").read_text())
    reasons = " ".join(ledger["rejected_messages"])
    for reason in ("not_msgpack", "oversized", "wrong_version", "bad_field", "unknown_type"):
        assert reason in reasons, (reason, ledger["rejected_messages"])
    assert [p["poi_id"] for p in ledger["pois"]] == ["poi-000"]
