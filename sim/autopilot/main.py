"""The autopilot process loop: advance the physics to the sim clock, serve MAVLink, report state.

`run` is importable so that a world process can host an autopilot and wire `on_state` to its bus.
One thread, no fork. Each loop iteration:

1. advance the core in fixed sim-time steps up to ``clock.now_s()`` (so at speed factor 5 the
   physics take 5x more steps per wall second);
2. read every waiting MAVLink packet and act on it at that sim time;
3. send the telemetry that is due (wall-time schedule) and, if due, call ``on_state``;
4. sleep in ``select`` until the next deadline or the next packet (at most 20 ms).
"""

from __future__ import annotations

import contextlib
import logging
import math
import select
import threading
import time
from collections.abc import Callable

from protocol.clock import SimClock
from protocol.errors import FlockSightError
from protocol.transport.lockstep import LockstepClock
from sim.autopilot.config import AutopilotConfig
from sim.autopilot.core import AutopilotCore, AutopilotState
from sim.autopilot.mavlink_link import MavlinkLink, mavlink
from sim.autopilot.mavlink_server import MavlinkServer

log = logging.getLogger(__name__)

_MAX_SLEEP_S = 0.02  # [s] wall: longest select timeout (bounds stop latency)
_MARK_TIMEOUT_S = 2.0  # [wall s] under the lockstep: the longest wait for the agent's setpoint mark
_MAX_CATCH_UP_SIM_S = 0.25  # [s] sim: most physics done per iteration before serving I/O again
# Under the lockstep every message costs the whole run time (each process waits for the slowest):
# the truth at 25 Hz (the world's safety check sweeps between states, so none is missed), and
# the telemetry the agent does not read each tick (rates, the geodetic position) at 10 Hz.
_LOCKSTEP_STATE_PERIOD_S = 0.04  # [sim s]
_LOCKSTEP_SLOW_PERIOD_S = 0.1  # [sim s]
_LOCKSTEP_SLOW_STREAMS = (mavlink.MAVLINK_MSG_ID_ATTITUDE, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT)

OnState = Callable[[float, AutopilotState], None]


class LinkError(FlockSightError):
    """The MAVLink socket could not be bound; the message names the address."""


def open_link(cfg: AutopilotConfig) -> MavlinkLink:
    """The vehicle's MAVLink socket, bound now, so that a caller can report its port
    (``link.local_port``) before `run` starts: with ``cfg.mavlink_listen_port`` the autopilot
    listens there (0: any free port), else it sends to the client's ``cfg.mavlink_port``.

    Raises LinkError (one line naming the address) if the socket cannot be bound."""
    listen = cfg.mavlink_listen_port is not None
    port = cfg.mavlink_port if cfg.mavlink_listen_port is None else cfg.mavlink_listen_port
    try:
        return MavlinkLink(port, cfg.sysid, cfg.host, log_prefix=f"[{cfg.drone_id}] ", listen=listen)
    except OSError as exc:
        what = f"bind udp {cfg.host}:{port}" if listen else "open a UDP socket"
        raise LinkError(f"cannot {what}: {exc.strerror or exc}") from None


class _SimTimeLog(logging.LoggerAdapter):
    """Prefixes every line with the drone id and the core's sim time."""

    def __init__(self, logger: logging.Logger, drone_id: str, core: AutopilotCore) -> None:
        super().__init__(logger, {})
        self._id = drone_id
        self._core = core

    def process(self, msg, kwargs):
        return f"[{self._id} t={self._core.t_s:.2f}] {msg}", kwargs


def run(
    cfg: AutopilotConfig,
    clock: SimClock | LockstepClock,
    on_state: OnState | None = None,
    stop: threading.Event | None = None,
    link: MavlinkLink | None = None,
) -> int:
    """Fly one vehicle until `stop` is set; returns the exit code (0 = clean stop).

    Args:
        cfg: the vehicle, its MAVLink identity and port, rates.
        clock: the shared simulation clock; physics follow ``clock.now_s()``.
        on_state: called as ``on_state(t_s, state)`` with the ground truth at
            ``cfg.state_rate_hz`` (wall); an exception in it is logged once and the loop goes on.
        stop: set it (from any thread or a signal handler) to end the loop.
        link: the socket from `open_link`, if the caller opened it already; `run` closes it.

    Returns:
        0 after a clean stop, 1 if the MAVLink socket could not be opened.
    """
    stop = stop or threading.Event()
    core = AutopilotCore(cfg, t0_s=clock.now_s())
    alog = _SimTimeLog(log, cfg.drone_id, core)
    if link is None:
        try:
            link = open_link(cfg)
        except LinkError as exc:
            alog.error("%s", exc)
            return 1
    link.set_log_prefix(lambda: f"[{cfg.drone_id} t={core.t_s:.2f}] ")
    lockstep = isinstance(clock, LockstepClock)
    server = MavlinkServer(core, link, cfg, alog, schedule_clock=(lambda: core.t_s) if lockstep else time.monotonic)
    where = (
        f"listening on udp {cfg.host}:{link.local_port}"
        if link.target is None
        else f"sending to udp {cfg.host}:{link.target[1]} from port {link.local_port}"
    )
    alog.info("autopilot up: sysid %d, model %s, %s, speed %g", cfg.sysid, cfg.model.value, where, clock.speed)
    try:
        if isinstance(clock, LockstepClock):
            _serve_lockstep(core, server, link, clock, on_state, stop, alog)
        else:
            _serve(core, server, link, clock, _StateReports(on_state, cfg.state_rate_hz, alog), stop, alog)
    finally:
        link.close()
        c = link.counters
        alog.info(
            "autopilot stopped: rx %d tx %d bad %d send errors %d; counters %s",
            c["rx"],
            c["tx"],
            c["bad"],
            c["send_errors"],
            {k: v for k, v in c.items() if k not in ("rx", "tx", "bad", "send_errors")},
        )
    return 0


class _StateReports:
    """Hands the ground truth to `on_state` every 1/rate_hz of wall time; an exception in it is
    logged once and the loop goes on (the integrator's callback must not kill the vehicle)."""

    def __init__(self, on_state: OnState | None, rate_hz: float, alog: logging.LoggerAdapter) -> None:
        self._on_state = on_state
        self._interval_s = 1.0 / rate_hz
        self.next_s = time.monotonic() if on_state is not None else math.inf  # [s] wall, time.monotonic
        self._errors = 0
        self._calls = 0
        self._log = alog

    def report_if_due(self, now_wall: float, core: AutopilotCore) -> None:
        if self._on_state is None or now_wall < self.next_s:
            return
        state = core.snapshot()
        # The schedule runs on the wall time of the calls themselves (not of the loop's pass, which
        # sending and flushing delay by a varying amount): whole periods on from the first call
        # (never faster), skipping the ones a stall missed.
        called = time.monotonic()
        self.next_s = max((called if self._calls == 0 else self.next_s) + self._interval_s, called)
        self._calls += 1
        try:
            self._on_state(core.t_s, state)
        except Exception as exc:
            self._errors += 1
            if self._errors == 1:
                self._log.exception("on_state raised (logged once): %r", exc)


def _serve(
    core: AutopilotCore,
    server: MavlinkServer,
    link: MavlinkLink,
    clock: SimClock,
    reports: _StateReports,
    stop: threading.Event,
    alog: logging.LoggerAdapter,
) -> None:
    """The loop of the module docstring, until `stop` is set."""
    max_steps = max(1, int(_MAX_CATCH_UP_SIM_S / core.dt_s))
    behind_logged = False
    server.send_heartbeat()
    link.flush()
    while not stop.is_set():
        target = clock.now_s()
        core.advance_to(target, max_steps)
        behind = target - core.t_s > 2.0 * core.dt_s
        if behind and not behind_logged and target - core.t_s > 1.0:
            alog.warning("physics %.2f s behind the clock (CPU starved?)", target - core.t_s)
            behind_logged = True
        _drain_events(core, core.cfg.drone_id)
        server.handle(link.receive())
        _drain_events(core, core.cfg.drone_id)
        now = time.monotonic()
        server.send_due(now)
        link.flush()
        reports.report_if_due(now, core)
        if behind:
            continue  # catch up before sleeping
        deadline = min(server.next_due(), reports.next_s)
        timeout = min(max(deadline - time.monotonic(), 0.0), _MAX_SLEEP_S)
        if timeout > 0.0:
            try:
                select.select([link.sock], [], [], timeout)
            except InterruptedError:
                pass


def _serve_lockstep(
    core: AutopilotCore,
    server: MavlinkServer,
    link: MavlinkLink,
    clock: LockstepClock,
    on_state: OnState | None,
    stop: threading.Event,
    alog: logging.LoggerAdapter,
) -> None:
    """Under the lockstep: at each grant, act on what the agent sent in the last tick, integrate
    the physics up to the tick, send its telemetry and truth, done. Between grants, serve MAVLink
    on wall time (heartbeats, command ACKs: MAVSDK's own timeouts run on wall time) at the sim
    time the vehicle stands at, so a sim that waits on a busy process never looks like a dead
    link to the client. PX4's own timeouts (setpoint loss) are judged on the core's sim time."""
    state_period_s = max(1.0 / core.cfg.state_rate_hz, _LOCKSTEP_STATE_PERIOD_S)
    next_state_s = -math.inf
    for msg_id in _LOCKSTEP_SLOW_STREAMS:  # what the agent does not read each tick
        server.telemetry.set_interval(msg_id, _LOCKSTEP_SLOW_PERIOD_S * 1e6)
    server.send_heartbeat()
    link.flush()
    errors = 0
    first = True  # the tick granted before the loop (wait_for_clock took it) is done here
    waits = _SetpointWaits(alog)
    while not stop.is_set():
        if first or clock.granted():
            server.handle(link.receive())
            waits.until_marked(server, link, clock.now_s())  # the agent's setpoints of the last tick are in
            t_s = clock.now_s() if first else clock.take()
            first = False
            core.advance_to(t_s)
            _drain_events(core, core.cfg.drone_id)
            server.send_due(time.monotonic())
            link.flush()
            if on_state is not None and t_s >= next_state_s - 1e-9:
                next_state_s = max(next_state_s + state_period_s, t_s + state_period_s - 1e-9)
                try:
                    on_state(core.t_s, core.snapshot())
                except Exception as exc:  # the integrator's callback must not kill the vehicle
                    errors += 1
                    if errors == 1:
                        alog.exception("on_state raised (logged once): %r", exc)
            clock.done()
            continue
        # Between grants, wake for the next one; serve MAVLink only when it is _MAX_SLEEP_S in
        # coming. Each grant reads the socket anyway: waking for every packet the agent sends
        # cost a fifth of the autopilot's CPU at a tick per 10 wall ms, for nothing.
        try:
            woken, _, _ = select.select([clock.wake_fd], [], [], _MAX_SLEEP_S)
        except InterruptedError:
            woken = []
        if not woken:
            server.handle(link.receive())
            _drain_events(core, core.cfg.drone_id)
            server.send_due(time.monotonic())  # (only the heartbeat is due between ticks)
            link.flush()


class _SetpointWaits:
    """Under the lockstep, before the physics move on from tick t: while the agent streams, wait
    (on wall time, serving MAVLink) for its mark that tick t's setpoints are sent. MAVSDK sends
    on a thread of its own, so they can still be on their way when the next tick is granted."""

    def __init__(self, alog: logging.LoggerAdapter) -> None:
        self.alog = alog
        self.waited = 0  # [-] ticks that had to wait
        self.timeouts = 0  # [-] marks that never came (the agent stopped without saying so)

    def until_marked(self, server: MavlinkServer, link: MavlinkLink, t_s: float) -> None:
        tick_ms = int(round(t_s * 1000.0))
        if server.marked_tick_ms is None or server.marked_tick_ms >= tick_ms:
            return
        self.waited += 1
        deadline = time.monotonic() + _MARK_TIMEOUT_S
        while server.marked_tick_ms is not None and server.marked_tick_ms < tick_ms:
            left = deadline - time.monotonic()
            if left <= 0.0:
                self.timeouts += 1
                self.alog.warning("no setpoint mark for t=%.2f s within %.1f s: not waiting", t_s, _MARK_TIMEOUT_S)
                server.marked_tick_ms = None
                return
            with contextlib.suppress(InterruptedError):
                select.select([link.sock.fileno()], [], [], min(left, _MAX_SLEEP_S))
            server.handle(link.receive())


def _drain_events(core: AutopilotCore, drone_id: str) -> None:
    events = core.modes.events
    if events:
        for t_s, text, failsafe in events:
            # A failsafe is worth seeing in a default (warning-level) log; routine transitions are not.
            log.log(logging.WARNING if failsafe else logging.INFO, "[%s t=%.2f] %s", drone_id, t_s, text)
        events.clear()
