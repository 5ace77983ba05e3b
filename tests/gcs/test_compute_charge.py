"""Under the lockstep the GCS's computation costs sim time by the compute model: a step that costs
more than a tick of CPU keeps what it decided until that much sim time has passed."""

import time
from pathlib import Path

from gcs.core import GcsCore
from gcs.node import GcsNode, site_from_scenario
from gcs.records import GcsConfig
from protocol import keys
from protocol.messages import DetectedPoi, PoiDetections
from protocol.scenario import load_scenario
from tests.fake_bus import FakeBus

SMALL = load_scenario(Path(__file__).parents[2] / "deploy" / "scenarios" / "small.json")
TICK_S = 0.04


def _node(tick_s):
    team = [d.drone_id for d in SMALL.drones]
    return GcsNode(FakeBus(), GcsCore(GcsConfig(), site_from_scenario(SMALL, team)), None, tick_s)


def _report(node: GcsNode) -> None:
    pois = (DetectedPoi("poi-000", (0.0, -4.5, 5.0), (0.0, -1.0, 0.0), 3.0),)
    msg = PoiDetections(t_s=4.0, drone_id="explorer-1", report_id="explorer-1/d0001", pois=pois)
    node.bus.deliver(keys.gcs_in(node.bus.ns, "explorer-1", keys.DETECTIONS), msg)


def _slow(node: GcsNode, cpu_s: float) -> None:
    """Make the core's next decision burn `cpu_s` of this thread's CPU."""
    decide = node.core.on_detections

    def burning(*args):
        t0 = time.thread_time()
        while time.thread_time() - t0 < cpu_s:
            pass
        return decide(*args)

    node.core.on_detections = burning  # type: ignore[method-assign]


def test_a_step_costing_more_than_a_tick_holds_its_answer_for_what_it_cost():
    node = _node(TICK_S)
    _report(node)
    _slow(node, 0.3)
    node.step(5.0)
    assert node.bus.take() == [], "the ack goes out only once the computation is paid for"
    assert 0.3 <= node.charged_s < 0.6
    node.step(5.0 + 0.2)  # still computing: no new input taken, nothing sent
    assert node.bus.take() == []
    node.step(5.0 + node.charged_s + 1e-6)
    sent = node.bus.take()
    assert any(k.endswith("/ack") for k, _ in sent), sent


def test_a_cheap_step_answers_at_once_and_in_real_time_nothing_is_held():
    for tick_s in (TICK_S, None):
        node = _node(tick_s)
        _report(node)
        if tick_s is None:
            _slow(node, 0.2)  # real time: the wall time it took is what it cost already
        node.step(5.0)
        assert any(k.endswith("/ack") for k, _ in node.bus.take())
        assert node.charged_s == 0.0
