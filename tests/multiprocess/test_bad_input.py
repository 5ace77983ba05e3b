"""Malformed, oversized and wrong-version messages are rejected with a reason; nothing crashes."""

from __future__ import annotations

import dataclasses
import json
import signal
import time

import msgpack
import pytest

from protocol import keys
from protocol.codec import MAX_MESSAGE_BYTES, encode
from protocol.keys import RunNamespace
from protocol.messages import Ack, DetectedPoi, PoiDetections
from protocol.transport.bus import BusConfig, open_bus
from tests.multiprocess.conftest import SCENARIOS


@pytest.mark.timeout(90)
def test_gcs_survives_bad_messages_and_still_acks_good_ones(procs, run_id, tmp_path):
    _router, endpoint = procs.start_router(run_id)
    scenario = str(SCENARIOS / "small.json")
    common = ["--run", run_id, "--router", endpoint]
    procs.start("world", "sim.world", *common, "--scenario", scenario)
    gcs = procs.start("gcs", "gcs", *common, "--scenario", scenario, "--out", str(tmp_path))
    good = PoiDetections(
        t_s=1.0,
        drone_id="explorer-1",
        report_id="explorer-1/d0001",
        pois=(DetectedPoi("poi-000", (0.0, -4.5, 5.0), (0.0, -1.0, 0.0), 1.0),),
    )
    wrong_version = msgpack.unpackb(encode(good))
    wrong_version["v"] = 7
    bad_field = msgpack.unpackb(encode(good))
    bad_field["body"]["pois"][0]["p_W"] = [0.0, "north", 5.0]
    junk = [
        b"\xc1garbage",
        b"\x00" * (MAX_MESSAGE_BYTES + 10),
        msgpack.packb(wrong_version),
        msgpack.packb(bad_field),
        msgpack.packb({"type": "Unheard", "v": 1, "body": {}}),
    ]
    with open_bus(BusConfig(router_endpoint=endpoint), RunNamespace(run_id)) as bus:
        acks = bus.subscribe(keys.gcs_out(bus.ns, "explorer-1", keys.ACK), Ack)
        key = keys.gcs_in(bus.ns, "explorer-1", keys.DETECTIONS)

        def offer_until_acked(report: PoiDetections) -> None:
            """Publish the junk, then the good report, until the good report is acked."""
            deadline = time.monotonic() + 30.0
            while True:
                assert time.monotonic() < deadline, f"the GCS never acked {report.report_id}"
                for payload in junk:
                    bus.publish_raw(key, payload)
                bus.publish(key, report)
                retry = time.monotonic() + 0.3
                while time.monotonic() < retry:
                    if any(a.kind == "detections" and a.ids == (report.report_id,) for _k, a in acks.drain()):
                        return
                    time.sleep(0.02)

        offer_until_acked(good)  # the GCS subscribes only once the world's clock runs: now it listens
        # ... so this round's junk reached it before this report did (one publisher, in order).
        offer_until_acked(dataclasses.replace(good, report_id="explorer-1/d0002"))
        assert gcs.poll() is None, "the GCS is still running"
    gcs.send_signal(signal.SIGTERM)
    assert gcs.wait(timeout=15) == 0
    ledger = json.loads((tmp_path / "gcs_ledger.json").read_text())
    reasons = " ".join(ledger["rejected_messages"])
    for reason in ("not_msgpack", "oversized", "wrong_version", "bad_field", "unknown_type"):
        assert reason in reasons, (reason, ledger["rejected_messages"])
    assert [p["poi_id"] for p in ledger["pois"]] == ["poi-000"]
