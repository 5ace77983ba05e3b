"""`Vehicle`: the synchronous facade agents fly with (world frame ENU, typed failures only).

    with Vehicle.connect(port=14541, timeout_s=10.0) as v:
        v.wait_healthy()
        v.arm()
        v.take_off(altitude_m=5.0)
        v.offboard_start(Setpoint.position(v.position_W, yaw_rad=v.yaw_rad))
        v.set_pva(p_W, v_W, a_W, yaw_rad=0.0)   # stream at the trajectory's rate
        v.offboard_stop()                       # -> hold
        v.land(); v.wait_landed(disarmed=True)

Everything is blocking and thread-safe enough for one agent thread plus MAVSDK's callback
thread. Agent code never sees NED, MAVSDK types or MAVLink numbers.
"""
from __future__ import annotations

import logging
import socket

import numpy as np
from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk

from agents.vehicle import _mavsdk
from agents.vehicle.errors import FlightError, FlightResult
from agents.vehicle.flight import FlightControl
from agents.vehicle.offboard import OffboardControl, Setpoint
from agents.vehicle.telemetry import Battery, FlightMode, Health, VehicleTelemetry

log = logging.getLogger(__name__)


def _port_is_free(host: str, port: int) -> bool:
    # Bound without SO_REUSEADDR: fails if any socket, even a SO_REUSEADDR one a leftover MAVSDK
    # holds, is bound to the port. MAVSDK itself would bind silently next to it.
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


class Vehicle:
    """One connected vehicle. Build it with `Vehicle.connect`; `close` (or `with`) releases it."""

    def __init__(self, mavsdk_instance: Mavsdk, config: Configuration, system, port: int) -> None:
        self._mavsdk = mavsdk_instance
        self._config = config
        self._system = system
        self.port = port
        self.sysid = int(system.get_system_id())
        self.telemetry = VehicleTelemetry(system)
        self.flight = FlightControl(system, self.telemetry)
        self.offboard = OffboardControl(system, self.sysid)
        self._closed = False

    @classmethod
    def connect(cls, port: int, timeout_s: float = 10.0, host: str = "127.0.0.1") -> "Vehicle":
        """Listen on udp `host:port` (MAVSDK ``udpin://``) for an autopilot, up to `timeout_s`.

        Raises FlightError: INVALID_ARGUMENT (bad port), PORT_IN_USE (another process is bound
        to the port), NO_LINK (no autopilot heard in time).
        """
        if not isinstance(port, int) or not 1 <= port <= 65535:
            raise FlightError(FlightResult.INVALID_ARGUMENT, "connect()", f"port {port!r}")
        if not _port_is_free(host, port):
            raise FlightError(FlightResult.PORT_IN_USE, "connect()", f"udp {host}:{port} is taken")
        _mavsdk.silence_mavsdk_log()
        config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        instance = Mavsdk(config)
        ok = False
        try:
            result = instance.add_any_connection(f"udpin://{host}:{port}")
            if result != ConnectionResult.SUCCESS:
                kind = (FlightResult.PORT_IN_USE if result == ConnectionResult.BIND_ERROR
                        else FlightResult.NO_LINK)
                raise FlightError(kind, "connect()", f"udpin://{host}:{port}: {result.name}")
            system = instance.first_autopilot(float(timeout_s))
            if system is None:
                raise FlightError(FlightResult.NO_LINK, "connect()",
                                  f"no autopilot heard on udp {host}:{port} within {timeout_s} s")
            vehicle = cls(instance, config, system, port)
            ok = True
            return vehicle
        finally:
            if not ok:
                instance.destroy()
                config.destroy()

    # ---- telemetry (world ENU) -----------------------------------------------------------
    @property
    def position_W(self) -> np.ndarray:
        """[m] latest position, world ENU."""
        return self.telemetry.position_W

    @property
    def velocity_W(self) -> np.ndarray:
        """[m/s] latest velocity, world ENU."""
        return self.telemetry.velocity_W

    @property
    def q_BW(self) -> np.ndarray:
        """[-] latest attitude body (FLU) -> world (ENU), [w, x, y, z]."""
        return self.telemetry.q_BW

    @property
    def w_B(self) -> np.ndarray:
        """[rad/s] latest body rates (FLU)."""
        return self.telemetry.w_B

    @property
    def yaw_rad(self) -> float:
        """[rad] latest ENU heading (0 = east, counter-clockwise)."""
        return self.telemetry.yaw_rad

    @property
    def armed(self) -> bool:
        return self.telemetry.armed

    @property
    def in_air(self) -> bool:
        return self.telemetry.in_air

    @property
    def flight_mode(self) -> FlightMode:
        return self.telemetry.flight_mode

    @property
    def battery(self) -> Battery:
        return self.telemetry.battery

    @property
    def health(self) -> Health:
        return self.telemetry.health

    @property
    def home_W(self) -> np.ndarray:
        """[m] home (start) position, world ENU."""
        return self.telemetry.home_W

    # ---- flight --------------------------------------------------------------------------
    def wait_healthy(self, timeout_s: float = 10.0) -> None:
        self.flight.wait_healthy(timeout_s)

    def arm(self) -> None:
        self.flight.arm()

    def disarm(self) -> None:
        self.flight.disarm()

    def take_off(self, altitude_m: float, timeout_s: float = 30.0, wait: bool = True) -> None:
        self.flight.take_off(altitude_m, timeout_s, wait)

    def land(self) -> None:
        self.flight.land()

    def wait_landed(self, timeout_s: float = 60.0, disarmed: bool = False) -> None:
        self.flight.wait_landed(timeout_s, disarmed)

    def hold(self) -> None:
        self.flight.hold()

    def return_to_launch(self) -> None:
        self.flight.return_to_launch()

    # ---- offboard ------------------------------------------------------------------------
    def offboard_start(self, initial: Setpoint | None = None) -> None:
        """Enter offboard, sending `initial` first (needed unless a setpoint was already set)."""
        self.offboard.start(initial)

    def offboard_stop(self) -> None:
        """Leave offboard; the vehicle holds where it is."""
        self.offboard.stop()

    @property
    def offboard_active(self) -> bool:
        return self.offboard.is_active

    def set_position(self, p_W, yaw_rad: float | None = None,
                     yaw_rate_rad_s: float | None = None) -> None:
        """Position setpoint [m] world ENU, with a heading or a heading rate (or neither)."""
        self.offboard.set(Setpoint.position(p_W, yaw_rad, yaw_rate_rad_s))

    def set_velocity(self, v_W, yaw_rad: float | None = None,
                     yaw_rate_rad_s: float | None = None) -> None:
        """Velocity setpoint [m/s] world ENU."""
        self.offboard.set(Setpoint.velocity(v_W, yaw_rad, yaw_rate_rad_s))

    def set_pva(self, p_W, v_W, a_W, yaw_rad: float | None = None,
                yaw_rate_rad_s: float | None = None) -> None:
        """Position [m] + velocity [m/s] + acceleration [m/s^2] setpoint, world ENU."""
        self.offboard.set(Setpoint.pva(p_W, v_W, a_W, yaw_rad, yaw_rate_rad_s))

    # ---- lifetime ------------------------------------------------------------------------
    def close(self) -> None:
        """Release MAVSDK (its socket, threads, the setpoint stream). Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self.telemetry.close()
        finally:
            self._mavsdk.destroy()
            self._config.destroy()

    def __enter__(self) -> "Vehicle":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
