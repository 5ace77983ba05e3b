"""`Vehicle`: the synchronous facade agents fly with (world frame ENU, typed failures only).

    with Vehicle.connect(autopilot_port=P, timeout_s=10.0) as v:  # or .connect(14540), PX4 style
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

import numpy as np

from agents.vehicle.flight import FlightControl, Link, connect
from agents.vehicle.offboard import OffboardControl, Setpoint
from agents.vehicle.telemetry import Battery, FlightMode, Health, VehicleTelemetry

log = logging.getLogger(__name__)


class Vehicle:
    """One connected vehicle. Build it with `Vehicle.connect`; `close` (or `with`) releases it."""

    def __init__(self, link: Link) -> None:
        self._link = link
        system = link.system
        self.port = link.port
        self.sysid = int(system.get_system_id())
        self.telemetry = VehicleTelemetry(system)
        self.flight = FlightControl(system, self.telemetry)
        self.offboard = OffboardControl(system, self.sysid)
        self._closed = False

    @classmethod
    def connect(
        cls,
        port: int | None = None,
        timeout_s: float = 10.0,
        host: str = "127.0.0.1",
        *,
        autopilot_port: int | None = None,
    ) -> Vehicle:
        """Reach an autopilot within `timeout_s` wall seconds: listen on udp `host:port` (MAVSDK
        ``udpin://``, the PX4 convention), or send to the autopilot listening on udp
        `host:autopilot_port` (``udpout://``, how the launcher connects its agents).

        Raises FlightError: INVALID_ARGUMENT (a bad port or timeout, both ports or neither),
        PORT_IN_USE (udpin: another process is bound to the port), NO_LINK (no autopilot heard in
        time).
        """
        link = connect(port, timeout_s, host, autopilot_port=autopilot_port)
        try:
            return cls(link)
        except BaseException:
            link.close()
            raise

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

    def set_position(self, p_W, yaw_rad: float | None = None, yaw_rate_rad_s: float | None = None) -> None:
        """Position setpoint [m] world ENU, with a heading or a heading rate (or neither)."""
        self.offboard.set(Setpoint.position(p_W, yaw_rad, yaw_rate_rad_s))

    def set_velocity(self, v_W, yaw_rad: float | None = None, yaw_rate_rad_s: float | None = None) -> None:
        """Velocity setpoint [m/s] world ENU."""
        self.offboard.set(Setpoint.velocity(v_W, yaw_rad, yaw_rate_rad_s))

    def set_pva(self, p_W, v_W, a_W, yaw_rad: float | None = None, yaw_rate_rad_s: float | None = None) -> None:
        """Position [m] + velocity [m/s] + acceleration [m/s^2] setpoint, world ENU."""
        self.offboard.set(Setpoint.pva(p_W, v_W, a_W, yaw_rad, yaw_rate_rad_s))

    def mark_tick(self, tick_ms: int) -> None:
        """Under the lockstep: this tick's setpoints are all sent (-1: no more will come)."""
        self.offboard.mark_tick(tick_ms)

    # ---- lifetime ------------------------------------------------------------------------
    def close(self) -> None:
        """Release MAVSDK (its socket, threads, the setpoint stream). Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self.telemetry.close()
        finally:
            self._link.close()

    def __enter__(self) -> Vehicle:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
