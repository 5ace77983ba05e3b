"""The relay withholds drone <-> GCS traffic beyond range, behind a box and from a drone it cannot
place, passes it again once the link is back, and never forwards drone to drone.

Every "nothing arrived" is backed by a control: a drone in comm whose traffic, sent after the
withheld messages on the same session, must pass. Each side reaches the relay over one ordered
link and the relay judges its inputs in arrival order (poses first within a step), and what it
forwards comes back over one ordered link; so once the control has arrived, every message sent
before it has been judged, and a withheld one would have arrived already. The relay's own
counters (RelayStats) then confirm it dropped exactly the withheld messages. Waits are on those
observable conditions, each with a deadline.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import pytest

from protocol import keys
from protocol.keys import RunNamespace
from protocol.messages import Ack, LinkCount, RelayStats, VehicleState
from protocol.transport.bus import Bus, BusConfig, open_bus

IN_COMM = (0.0, -10.0, 5.0)
IN_COMM_2 = (6.0, -12.0, 5.0)
BEYOND_RANGE = (-60.0, -22.0, 5.0)  # 60 m from the antenna (0, -22, 3), clear line
BEHIND_WALL = (40.0, -22.0, 5.0)  # 40 m away, the wall at x = 30 in between

WITHHELD_N = 20  # messages sent each way per withheld check
DEADLINE_S = 20.0  # [wall s] for any one awaited condition (a loaded 2-core machine)
_POSE_PERIOD_S = 0.1  # [wall s] poses are re-sent well within the relay's 1.5 s pose timeout
_RESEND_S = 0.1  # [wall s] a control message is sent again this often until one passes
_POLL_S = 0.02  # [wall s]


class LinkProbe:
    """Plays the drones and the GCS on one session: keeps each drone's ground-truth pose fresh,
    sends numbered Acks up (drone -> GCS) and down (GCS -> drone), records which arrive where."""

    def __init__(self, bus: Bus) -> None:
        ns = bus.ns
        self.bus = bus
        self._at_gcs = bus.subscribe(keys.gcs_in(ns, "*", "*"), Ack, capacity=4096)
        self._at_drones = bus.subscribe(keys.down(ns, "*", "*"), Ack, capacity=4096)
        self._stats = bus.subscribe(keys.relay_stats(ns), RelayStats, capacity=16)
        self.poses: dict[str, tuple[float, float, float]] = {}
        self.arrived_gcs: set[tuple[str, str]] = set()  # (drone of the key, message id)
        self.arrived_drones: set[tuple[str, str]] = set()
        self.stats: RelayStats | None = None
        self._n = 0
        self._next_pose_s = 0.0

    def place(self, drone: str, p_W: tuple[float, float, float]) -> None:
        """Move `drone`; counters heard before now no longer count (they predate the new pose)."""
        self.poses[drone] = p_W
        self._next_pose_s = 0.0
        self._stats.drain()
        self.stats = None

    def send(self, drone: str, up: bool = True, down: bool = True) -> str:
        """One numbered message each way on `drone`'s link; returns its id."""
        self._n += 1
        msg_id = f"{drone}/m{self._n}"
        ack = Ack(t_s=1.0, drone_id=drone, kind="detections", ids=(msg_id,))
        if up:
            self.bus.publish(keys.up(self.bus.ns, drone, keys.ACK), ack)
        if down:
            self.bus.publish(keys.gcs_out(self.bus.ns, drone, keys.ACK), ack)
        return msg_id

    def poll(self) -> None:
        now = time.monotonic()
        if now >= self._next_pose_s:
            self._next_pose_s = now + _POSE_PERIOD_S
            for drone, p_W in self.poses.items():
                self.bus.publish(
                    keys.truth(self.bus.ns, drone),
                    VehicleState(
                        t_s=1.0,
                        drone_id=drone,
                        p_W=p_W,
                        v_W=(0, 0, 0),
                        q_BW=(1, 0, 0, 0),
                        w_B=(0, 0, 0),
                        armed=True,
                        in_air=True,
                    ),
                )
        for arrived, inbox in ((self.arrived_gcs, self._at_gcs), (self.arrived_drones, self._at_drones)):
            for key, ack in inbox.drain():
                arrived.update((keys.split_link_key(self.bus.ns, key)[1], i) for i in ack.ids)
        for _key, stats in self._stats.drain():
            self.stats = stats

    def wait(self, done: Callable[[], bool], what: str, deadline_s: float = DEADLINE_S) -> None:
        end = time.monotonic() + deadline_s
        while True:
            self.poll()
            if done():
                return
            assert time.monotonic() < end, f"not within {deadline_s:.0f} s: {what}"
            time.sleep(_POLL_S)

    def link(self, drone: str) -> LinkCount:
        """The relay's latest counters for `drone` (all zero before it has routed any of its traffic)."""
        found = [c for c in (self.stats.links if self.stats else ()) if c.drone_id == drone]
        return found[0] if found else LinkCount(drone, 0, 0, 0, 0, in_comm=False)

    def passes(self, drone: str) -> None:
        """Positive control: send on `drone`'s link until a message has passed up and one down."""
        sent: list[str] = []
        next_send = 0.0

        def both_ways() -> bool:
            nonlocal next_send
            if time.monotonic() >= next_send:
                next_send = time.monotonic() + _RESEND_S
                sent.append(self.send(drone))
            return any((drone, i) in self.arrived_gcs for i in sent) and any(
                (drone, i) in self.arrived_drones for i in sent
            )

        self.wait(both_ways, f"{drone} in comm at {self.poses.get(drone)}: traffic passes both ways")

    def judged_closed(self, drone: str) -> None:
        """Wait until the relay reports `drone`'s link closed (it has judged the latest pose)."""
        self.wait(
            lambda: self.stats is not None and any(c.drone_id == drone and not c.in_comm for c in self.stats.links),
            f"RelayStats reports {drone}'s link closed at {self.poses.get(drone)}",
        )

    def withheld(self, drone: str, control: str, why: str) -> None:
        """Send on `drone`'s link, then prove with `control` that nothing of it passed, and that
        the relay counted exactly those messages as dropped."""
        before = self.link(drone)
        ids = [self.send(drone) for _ in range(WITHHELD_N)]
        self.passes(control)  # sent after `ids`: it arriving means the relay has judged them all
        assert not [i for i in ids if (drone, i) in self.arrived_gcs], f"{why}: drone -> GCS traffic passed"
        assert not [i for i in ids if (drone, i) in self.arrived_drones], f"{why}: GCS -> drone traffic passed"
        self.wait(
            lambda: (
                self.link(drone).up_dropped >= before.up_dropped + WITHHELD_N
                and self.link(drone).down_dropped >= before.down_dropped + WITHHELD_N
            ),
            f"RelayStats counts {drone}'s {WITHHELD_N} messages each way as dropped ({why})",
        )
        after = self.link(drone)
        assert (after.up_forwarded, after.up_dropped, after.down_forwarded, after.down_dropped) == (
            before.up_forwarded,
            before.up_dropped + WITHHELD_N,
            before.down_forwarded,
            before.down_dropped + WITHHELD_N,
        ), f"{why}: {before} -> {after}"
        assert not after.in_comm


def _probe_session(procs, run_id: str):
    _router, endpoint = procs.start_router(run_id)
    return open_bus(BusConfig(router_endpoint=endpoint), RunNamespace(run_id))


@pytest.mark.timeout(120)
def test_relay_gates_on_range_and_line_of_sight(procs, run_id):
    with _probe_session(procs, run_id) as bus:
        probe = LinkProbe(bus)
        probe.place("explorer-2", IN_COMM_2)  # the control: in comm throughout
        probe.place("explorer-1", IN_COMM)
        probe.passes("explorer-2")
        probe.passes("explorer-1")
        for where, why in ((BEYOND_RANGE, "beyond d_max"), (BEHIND_WALL, "line blocked by the wall")):
            probe.place("explorer-1", where)
            probe.judged_closed("explorer-1")
            probe.withheld("explorer-1", control="explorer-2", why=why)
            probe.place("explorer-1", IN_COMM)
            probe.passes("explorer-1")  # back in range with a clear line: passes again


@pytest.mark.timeout(90)
def test_relay_never_forwards_drone_to_drone(procs, run_id):
    with _probe_session(procs, run_id) as bus:
        probe = LinkProbe(bus)
        probe.place("explorer-1", IN_COMM)
        probe.place("photographer-1", IN_COMM_2)
        probe.passes("explorer-1")
        probe.passes("photographer-1")  # photographer-1 hears the GCS, so it could hear explorer-1 too
        ids = [probe.send("explorer-1", down=False) for _ in range(WITHHELD_N)]
        probe.passes("photographer-1")  # sent after `ids`: the relay has routed them all
        probe.wait(
            lambda: all(("explorer-1", i) in probe.arrived_gcs for i in ids), "explorer-1's messages reach the GCS"
        )
        heard_by_drones = [(d, i) for d, i in probe.arrived_drones if i in ids]
        assert heard_by_drones == [], "a drone's message reached a drone"


@pytest.mark.timeout(90)
def test_unknown_drone_position_means_no_link(procs, run_id):
    with _probe_session(procs, run_id) as bus:
        probe = LinkProbe(bus)
        probe.place("explorer-1", IN_COMM)  # the control; explorer-9 never has a pose
        probe.passes("explorer-1")
        probe.withheld("explorer-9", control="explorer-1", why="no pose of explorer-9")
