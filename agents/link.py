"""A drone's side of the GCS link: heartbeat, store-and-forward outbox, and the downlink inbox.

In real time it runs on its own thread so a blocking flight command never stalls the link; under
the lockstep it has no thread: `step(now)` runs once per tick, from the driver's loop (or, while a
flight command blocks, from the thread that answers the ticks). The GCS's traffic
reports (where the other drones are) are kept as the latest value. Everything queued
stays in the outbox, re-sent every `resend_interval_s` of sim time, until the GCS acknowledges it;
out of comm the relay drops the copies and nothing is lost. Downlink orders (assignments,
commands) are acknowledged on receipt, every time they arrive (an ack can be lost too), and handed
to the agent once each.
"""

from __future__ import annotations

import logging
import queue
import threading
from collections import deque
from collections.abc import Callable
from typing import Any

from agents.planners.deconflict import heard
from protocol import keys, topics
from protocol.messages import Ack, Assignment, Command, DroneStatus, PlanVerdict, Traffic, TrafficEntry
from protocol.topics import Route, Topic
from protocol.transport.bus import Bus
from protocol.transport.lockstep import LockstepClock
from protocol.transport.outbox import Outbox
from protocol.transport.runtime import Clock

log = logging.getLogger(__name__)


class GcsLink:
    def __init__(
        self,
        bus: Bus,
        drone_id: str,
        clock: Clock,
        status_fn: Callable[[], DroneStatus | None],
        status_period_s: float = 0.5,
        resend_interval_s: float = 1.0,
    ) -> None:
        self.bus = bus
        self.drone_id = drone_id
        self.clock = clock
        self._status_fn = status_fn
        self._status_period_s = status_period_s
        self._outbox = Outbox(resend_interval_s)
        self._lock = threading.Lock()
        self._orders: queue.Queue[Assignment | Command] = queue.Queue()
        self._verdicts: deque[PlanVerdict] = deque(maxlen=64)  # the GCS's answers to our flight plans
        self._seen_orders: set[tuple[str, str]] = set()  # (topic, id) of every order taken
        self._inbox = bus.subscribe(keys.down(bus.ns, drone_id, "*"), topics.carried(topics.DOWNLINK), capacity=256)
        self._traffic: Traffic | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name=f"link-{drone_id}", daemon=True)
        self.acked = 0
        self._next_status = -1e18

    def start(self) -> GcsLink:
        """In real time, start the link's thread (under the lockstep the driver steps it)."""
        if not isinstance(self.clock, LockstepClock):
            self._thread.start()
        return self

    def queue(self, topic: Topic, msg_id: str, msg: Any) -> None:
        """Send `msg` on an ACKED uplink topic until the GCS acknowledges (topic name, msg_id);
        ValueError for any other topic or a message the topic does not carry."""
        if topic.route is not Route.UP:
            raise ValueError(f"topic {topic.name} is not an uplink topic: a drone queues only what it sends up")
        with self._lock:
            self._outbox.put(topic, msg_id, topic.pub_key(self.bus.ns, self.drone_id), msg)

    def pending(self, kind: str | None = None) -> int:
        with self._lock:
            return self._outbox.pending(kind)

    def traffic(self, now_s: float, max_age_s: float) -> list[TrafficEntry]:
        """The other drones as the GCS last reported them: those heard recently enough, and (even
        from a report heard before we left comm) those on a plan, which predicts them for longer."""
        return heard(self.latest_traffic(), now_s, max_age_s)

    def latest_traffic(self) -> tuple[TrafficEntry, ...]:
        """The other drones of the GCS's last traffic report (none before the first)."""
        t = self._traffic
        return () if t is None else tuple(t.others)

    def next_verdict(self) -> PlanVerdict | None:
        """The oldest verdict on our flight plans not yet taken (each once), or None."""
        return self._verdicts.popleft() if self._verdicts else None

    def next_order(self) -> Assignment | Command | None:
        try:
            return self._orders.get_nowait()
        except queue.Empty:
            return None

    def _loop(self) -> None:
        while not self._stop.wait(0.02):
            self.step(self.clock.now_s())

    def step(self, now: float) -> None:
        """Inbox in, acks and due resends out, the heartbeat if due."""
        try:
            self._poll(now)
            if now >= self._next_status - 1e-9:
                self._next_status = now + self._status_period_s
                status = self._status_fn()
                if status is not None:  # no heartbeat before the vehicle knows where it is
                    self.bus.publish(topics.STATUS, status, drone_id=self.drone_id)
        except Exception:  # the link must outlive any single bad step; say what happened
            log.exception("link step failed")

    def _poll(self, now_s: float) -> None:
        for key, msg in self._inbox.drain():
            if isinstance(msg, Ack):
                with self._lock:
                    self.acked += self._outbox.ack(msg.kind, msg.ids)
                continue
            if isinstance(msg, Traffic):
                if msg.drone_id == self.drone_id:
                    self._traffic = msg
                continue
            if msg.drone_id != self.drone_id:
                continue
            if isinstance(msg, Assignment):
                msg_id, kind = msg.assignment_id, topics.ASSIGNMENT.name
            elif isinstance(msg, Command):
                msg_id, kind = msg.command_id, topics.COMMAND.name
            else:
                msg_id, kind = msg.plan_id, topics.PLAN_VERDICT.name
            self.bus.publish(
                topics.ACK_UP, Ack(t_s=now_s, drone_id=self.drone_id, kind=kind, ids=(msg_id,)), drone_id=self.drone_id
            )
            if (kind, msg_id) not in self._seen_orders:
                self._seen_orders.add((kind, msg_id))
                if isinstance(msg, PlanVerdict):
                    self._verdicts.append(msg)
                else:
                    self._orders.put(msg)
        with self._lock:
            due = self._outbox.due(now_s)
        for key, msg in due:
            self.bus.publish(key, msg)

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
