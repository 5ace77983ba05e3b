"""The agents' vehicle client over real MAVSDK 4.x: world frame ENU and typed results only.

Public surface:
    Vehicle.connect(port, timeout_s=10.0, host="127.0.0.1") -> Vehicle
    Vehicle: position_W, velocity_W, q_BW, w_B, yaw_rad, armed, in_air, flight_mode, battery,
             health, home_W; wait_healthy, arm, disarm, take_off, land, wait_landed, hold;
             offboard_start, offboard_stop, offboard_active, set_position, set_velocity,
             set_pva; close (or use as a context manager)
    Setpoint.position / .velocity / .pva
    FlightMode, Health, Battery, FlightResult, FlightError
"""

from agents.vehicle.errors import FlightError, FlightResult
from agents.vehicle.offboard import Setpoint, SetpointKind
from agents.vehicle.telemetry import Battery, FlightMode, Health
from agents.vehicle.vehicle import Vehicle

__all__ = ["Battery", "FlightError", "FlightMode", "FlightResult", "Health", "Setpoint", "SetpointKind", "Vehicle"]
