"""The relay forwards the link topics of the table (protocol/topics.py) to their receiving keys and
withholds, counted, what is on no link topic; on the real Relay over the fake bus."""

from pathlib import Path

import numpy as np

from protocol import keys, topics
from protocol.messages import VehicleState
from protocol.scenario import load_scenario
from sim.relay import LinkGate, RelayConfig
from sim.router import Relay
from tests.fake_bus import FakeBus

SMALL = load_scenario(Path(__file__).parents[2] / "deploy" / "scenarios" / "small.json")
DRONE = "explorer-1"


def test_each_link_topic_is_forwarded_to_its_receiving_key_and_a_key_of_none_is_withheld():
    cfg = RelayConfig()
    bus = FakeBus()
    relay = Relay(bus, LinkGate(np.array(SMALL.antenna_W), SMALL.boxes(), cfg), cfg, np.random.default_rng(0))
    state = VehicleState(
        t_s=0.0, drone_id=DRONE, p_W=(0.0, -10.0, 5.0), v_W=(0, 0, 0), q_BW=(1, 0, 0, 0), w_B=(0, 0, 0)
    )
    assert bus.deliver(keys.truth(bus.ns, DRONE), state) == 1  # in comm
    for t in topics.UPLINK + topics.DOWNLINK:
        assert bus.deliver(t.pub_key(bus.ns, DRONE), t.name.encode()) == 1  # bytes: the relay never parses
    unknown = [
        keys.up(bus.ns, DRONE, "bogus"),
        keys.up(bus.ns, DRONE, keys.TRAFFIC),  # a downlink topic's name, sent up
        keys.gcs_out(bus.ns, DRONE, keys.STATUS),  # an uplink topic's name, sent down
    ]
    for key in unknown:
        assert bus.deliver(key, b"x") == 1
    relay.step(100.0)
    forwarded = bus.take()
    assert forwarded == [(t.sub_key(bus.ns, DRONE), t.name.encode()) for t in topics.UPLINK + topics.DOWNLINK]
    assert bus.rejected == {(key, "unknown_topic"): 1 for key in unknown}
    assert relay.counts[DRONE] == [len(topics.UPLINK), 0, len(topics.DOWNLINK), 0]
