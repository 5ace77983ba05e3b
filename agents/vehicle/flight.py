"""Connecting, arming, take-off, landing and holding through MAVSDK, with typed failures.

Blocking calls. `timeout_s` arguments are WALL seconds (the client runs on the wall clock; with a
sim speed factor > 1 the vehicle gets there sooner).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk, System
from mavsdk.plugins.action.action import Action

from agents.vehicle import _mavsdk
from agents.vehicle.errors import FlightError, FlightResult
from agents.vehicle.telemetry import FlightMode, VehicleTelemetry
from protocol.transport.ports import udp_port_is_free


@dataclass(slots=True)
class Link:
    """An open MAVSDK instance and the autopilot system it heard. `close` releases both."""

    mavsdk: Mavsdk
    config: Configuration
    system: System
    port: int

    def close(self) -> None:
        self.mavsdk.destroy()
        self.config.destroy()


def connect(
    port: int | None = None, timeout_s: float = 10.0, host: str = "127.0.0.1", *, autopilot_port: int | None = None
) -> Link:
    """Reach an autopilot within `timeout_s` wall seconds, in one of two ways (give one port):

    - `port` (the PX4 convention): listen on ``udpin://host:port``, where the autopilot sends to;
    - `autopilot_port`: the autopilot listens there (it bound the port itself and reported it);
      send to it with ``udpout://host:autopilot_port`` from an ephemeral socket MAVSDK binds
      itself, so there is no port of ours that anything could take first.

    Raises FlightError: INVALID_ARGUMENT (a bad port or timeout, both ports or neither),
    PORT_IN_USE (udpin: another socket is bound to the port), NO_LINK (no autopilot heard in time).
    """
    if (port is None) == (autopilot_port is None):
        raise FlightError(
            FlightResult.INVALID_ARGUMENT,
            "connect()",
            f"give port or autopilot_port, not {'both' if port is not None else 'neither'}",
        )
    given = port if port is not None else autopilot_port
    if isinstance(given, bool) or not isinstance(given, int) or not 1 <= given <= 65535:
        raise FlightError(FlightResult.INVALID_ARGUMENT, "connect()", f"port {given!r}")
    if isinstance(timeout_s, bool) or not isinstance(timeout_s, (int, float)) or not 0.0 < timeout_s < math.inf:
        raise FlightError(FlightResult.INVALID_ARGUMENT, "connect()", f"timeout_s {timeout_s!r}")
    if port is not None and not udp_port_is_free(port, host):
        raise FlightError(FlightResult.PORT_IN_USE, "connect()", f"udp {host}:{port} is taken")
    url = f"udpin://{host}:{port}" if port is not None else f"udpout://{host}:{autopilot_port}"
    _mavsdk.silence_mavsdk_log()
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    instance = Mavsdk(config)
    try:
        result = instance.add_any_connection(url)
        if result != ConnectionResult.SUCCESS:
            kind = FlightResult.PORT_IN_USE if result == ConnectionResult.BIND_ERROR else FlightResult.NO_LINK
            raise FlightError(kind, "connect()", f"{url}: {result.name}")
        system = instance.first_autopilot(float(timeout_s))
        if system is None:
            heard = f"heard on udp {host}:{port}" if port is not None else f"answered on udp {host}:{autopilot_port}"
            raise FlightError(FlightResult.NO_LINK, "connect()", f"no autopilot {heard} within {timeout_s} s")
    except BaseException:
        instance.destroy()
        config.destroy()
        raise
    return Link(instance, config, system, given)


TAKEOFF_ALT_RANGE_M = (0.5, 100.0)  # [m] what the autopilot's MIS_TAKEOFF_ALT accepts
TAKEOFF_TOLERANCE_M = 0.3  # [m] take_off(wait=True) returns within this of the target height


class FlightControl:
    """Action-style requests for one system; reads progress from `telemetry`."""

    def __init__(self, system, telemetry: VehicleTelemetry) -> None:
        self._action = Action(system)
        self._tel = telemetry

    def wait_healthy(self, timeout_s: float = 10.0) -> None:
        """Block until every health flag is ok and position, attitude, battery and home have arrived
        (the finite values, not just a first message); FlightError(TIMEOUT)."""

        def ready(t: VehicleTelemetry) -> bool:
            return (
                t.health.all_ok
                and t.position_age_s < 1.0
                and not math.isnan(t.yaw_rad)
                and not math.isnan(t.battery.remaining)
                and bool(np.all(np.isfinite(t.position_W)))
                and bool(np.all(np.isfinite(t.home_W)))
            )

        ok = self._tel.wait_for(ready, timeout_s)
        if not ok:
            raise FlightError(FlightResult.TIMEOUT, "wait_healthy()", f"health {self._tel.health}")

    def arm(self) -> None:
        """Arm; returns once the autopilot reports armed. Raises FlightError (DENIED in air)."""
        _mavsdk.call("arm()", self._action.arm)
        if not self._tel.wait_for(lambda t: t.armed, 3.0):
            raise FlightError(FlightResult.TIMEOUT, "arm()", "acked but not reported armed")

    def disarm(self) -> None:
        """Disarm (the autopilot refuses in the air: FlightError(DENIED))."""
        _mavsdk.call("disarm()", self._action.disarm)
        if not self._tel.wait_for(lambda t: not t.armed, 3.0):
            raise FlightError(FlightResult.TIMEOUT, "disarm()", "acked but still armed")

    def take_off(self, altitude_m: float, timeout_s: float = 30.0, wait: bool = True) -> None:
        """Climb to `altitude_m` above the take-off point, then hold.

        Must be armed and landed (else DENIED). With `wait`, returns once the autopilot reports
        the take-off complete (HOLD) within TAKEOFF_TOLERANCE_M of the target height, or raises
        FlightError(TIMEOUT).
        """
        lo, hi = TAKEOFF_ALT_RANGE_M
        if not (math.isfinite(altitude_m) and lo <= altitude_m <= hi):
            raise FlightError(
                FlightResult.INVALID_ARGUMENT, "take_off()", f"altitude_m must be in [{lo}, {hi}], got {altitude_m}"
            )
        z0 = float(self._tel.position_W[2])
        _mavsdk.call("take_off()", self._action.set_takeoff_altitude, float(altitude_m))
        _mavsdk.call("take_off()", self._action.takeoff)
        if not wait:
            return
        target = (0.0 if math.isnan(z0) else max(z0, 0.0)) + altitude_m

        def done(t: VehicleTelemetry) -> bool:
            return (
                t.flight_mode is FlightMode.HOLD
                and t.in_air
                and abs(float(t.position_W[2]) - target) <= TAKEOFF_TOLERANCE_M
            )

        if not self._tel.wait_for(done, timeout_s):
            raise FlightError(
                FlightResult.TIMEOUT,
                "take_off()",
                f"not at {target:.2f} m in {timeout_s} s (z={self._tel.position_W[2]:.2f},"
                f" mode {self._tel.flight_mode.value})",
            )

    def land(self) -> None:
        """Switch to landing (returns at once; see `wait_landed`)."""
        _mavsdk.call("land()", self._action.land)

    def wait_landed(self, timeout_s: float = 60.0, disarmed: bool = False) -> None:
        """Block until the vehicle is on the ground (and, with `disarmed`, auto-disarmed)."""
        ok = self._tel.wait_for(lambda t: not t.in_air and (t.armed is False or not disarmed), timeout_s)
        if not ok:
            raise FlightError(
                FlightResult.TIMEOUT, "wait_landed()", f"in_air={self._tel.in_air} armed={self._tel.armed}"
            )

    def hold(self) -> None:
        """Hold the current position (PX4 AUTO_LOITER)."""
        _mavsdk.call("hold()", self._action.hold)

    def return_to_launch(self) -> None:
        """Climb to RTL_RETURN_ALT, fly home, land (returns at once; DENIED when landed)."""
        _mavsdk.call("return_to_launch()", self._action.return_to_launch)
