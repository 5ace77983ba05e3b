"""The relay's added loss and latency (`--loss`, `--latency`), on the real Relay over a fake bus.

Loss draws one number per message the gate lets through from the Generator seeded by `--seed`, so
which messages are lost is checked against that same seeded sequence, not against luck.
"""

from pathlib import Path

import numpy as np

from protocol import keys
from protocol.messages import VehicleState
from protocol.scenario import load_scenario
from sim.relay import LinkGate, RelayConfig
from sim.router import Relay
from tests.fake_bus import FakeBus

SMALL = load_scenario(Path(__file__).parents[2] / "deploy" / "scenarios" / "small.json")
IN_COMM = (0.0, -10.0, 5.0)
DRONE = "explorer-1"
N = 1000


def _relay(cfg: RelayConfig, seed: int) -> tuple[FakeBus, Relay]:
    bus = FakeBus()
    relay = Relay(bus, LinkGate(np.array(SMALL.antenna_W), SMALL.boxes(), cfg), cfg, np.random.default_rng(seed))
    return bus, relay


def _place(bus: FakeBus, drone: str, p_W) -> None:
    assert (
        bus.deliver(
            keys.truth(bus.ns, drone),
            VehicleState(t_s=0.0, drone_id=drone, p_W=p_W, v_W=(0, 0, 0), q_BW=(1, 0, 0, 0), w_B=(0, 0, 0)),
        )
        == 1
    )


def _send_up(bus: FakeBus, n: int, drone: str = DRONE) -> None:
    for i in range(n):
        bus.deliver(keys.up(bus.ns, drone, keys.STATUS), b"m%04d" % i)  # the relay never parses


def _forwarded_indices(bus: FakeBus, drone: str = DRONE) -> list[int]:
    out = bus.take()
    assert all(key == keys.gcs_in(bus.ns, drone, keys.STATUS) for key, _ in out)
    return [int(payload[1:]) for _key, payload in out]


def test_seeded_loss_drops_exactly_the_draws_below_the_loss_probability():
    bus, relay = _relay(RelayConfig(loss_prob=0.3), seed=12)
    _place(bus, DRONE, IN_COMM)
    _send_up(bus, N)
    relay.step(100.0)
    kept = _forwarded_indices(bus)
    draws = np.random.default_rng(12).random(N)
    assert kept == [i for i in range(N) if draws[i] >= 0.3], "loss must follow the seeded draws, in order"
    dropped = N - len(kept)
    assert dropped == int(np.sum(draws < 0.3)) == 326  # seed 12: 326 of 1000 draws fall below 0.3
    assert 0.27 <= dropped / N <= 0.35, "about 30 % (binomial sd for 1000 messages: 1.45 %)"
    assert relay.counts[DRONE] == [N - dropped, dropped, 0, 0]


def test_same_seed_same_losses_other_seed_other_losses():
    def kept(seed: int) -> list[int]:
        bus, relay = _relay(RelayConfig(loss_prob=0.3), seed)
        _place(bus, DRONE, IN_COMM)
        _send_up(bus, 200)
        relay.step(100.0)
        return _forwarded_indices(bus)

    assert kept(5) == kept(5)
    assert kept(5) != kept(6)


def test_loss_applies_downward_too_and_zero_loss_drops_nothing():
    bus, relay = _relay(RelayConfig(loss_prob=0.3), seed=3)
    _place(bus, DRONE, IN_COMM)
    for i in range(N):
        bus.deliver(keys.gcs_out(bus.ns, DRONE, keys.ACK), b"a%04d" % i)
    relay.step(100.0)
    out = bus.take()
    assert all(key == keys.down(bus.ns, DRONE, keys.ACK) for key, _ in out)
    assert len(out) == int(np.sum(np.random.default_rng(3).random(N) >= 0.3))

    bus, relay = _relay(RelayConfig(loss_prob=0.0), seed=3)
    _place(bus, DRONE, IN_COMM)
    _send_up(bus, N)
    relay.step(100.0)
    assert _forwarded_indices(bus) == list(range(N))


def test_withheld_messages_draw_no_loss_numbers():
    """A gated drone's traffic does not shift which of an in-comm drone's messages are lost."""
    bus, relay = _relay(RelayConfig(loss_prob=0.3), seed=12)
    _place(bus, DRONE, IN_COMM)  # explorer-9 has no pose: withheld
    for i in range(N):
        bus.deliver(keys.up(bus.ns, "explorer-9", keys.STATUS), b"x")
        bus.deliver(keys.up(bus.ns, DRONE, keys.STATUS), b"m%04d" % i)
    relay.step(100.0)
    draws = np.random.default_rng(12).random(N)
    assert _forwarded_indices(bus) == [i for i in range(N) if draws[i] >= 0.3]
    assert relay.counts["explorer-9"] == [0, N, 0, 0]


def test_latency_holds_each_message_for_its_delay_in_order():
    bus, relay = _relay(RelayConfig(latency_s=0.25), seed=0)
    _place(bus, DRONE, IN_COMM)
    _send_up(bus, 3)
    relay.step(100.0)
    assert bus.take() == [], "nothing leaves before its latency"
    bus.deliver(keys.gcs_out(bus.ns, DRONE, keys.ACK), b"late")  # arrives 0.1 s after the three
    relay.step(100.1)
    assert bus.take() == []
    relay.step(100.249)
    assert bus.take() == []
    relay.step(100.25)
    assert _forwarded_indices(bus) == [0, 1, 2], "all three are due at 100.25, in arrival order"
    relay.step(100.349)
    assert bus.take() == []
    relay.step(100.35)
    assert bus.take() == [(keys.down(bus.ns, DRONE, keys.ACK), b"late")]
    assert relay.counts[DRONE] == [3, 0, 1, 0]


def test_loss_and_latency_together_delay_only_what_survives():
    bus, relay = _relay(RelayConfig(loss_prob=0.3, latency_s=0.5), seed=12)
    _place(bus, DRONE, IN_COMM)
    _send_up(bus, N)
    relay.step(10.0)
    relay.step(10.49)
    assert bus.take() == []
    relay.step(10.5)
    draws = np.random.default_rng(12).random(N)
    assert _forwarded_indices(bus) == [i for i in range(N) if draws[i] >= 0.3]
