"""PX4-like software autopilot: one process per drone, MAVLink 2 over UDP, embedded physics.

Public surface (see docs/autopilot.md):
    sim.autopilot.main.run(cfg, clock, on_state=None, stop=None) -> int
    sim.autopilot.config.AutopilotConfig (from_file, from_dict)
    sim.autopilot.core.AutopilotState (what on_state receives), AutopilotCore (pure, fixed-step)
    sim.autopilot.dynamics.VehicleModel
    sim.autopilot.main.open_link(cfg) -> MavlinkLink (bound now; run(..., link=) takes it)
    sim.autopilot.launch.StandaloneAutopilot
    python -m sim.autopilot --standalone --mavlink-port P | --mavlink-listen 0 ...

`run` and `AutopilotConfig` are also importable from here; `run` is loaded lazily so that the
pure cores (dynamics, controller, modes, core) import without pymavlink.
"""

from __future__ import annotations

__all__ = ["AutopilotConfig", "AutopilotState", "VehicleModel", "run"]


def __getattr__(name: str):
    if name == "run":
        from sim.autopilot.main import run

        return run
    if name == "AutopilotConfig":
        from sim.autopilot.config import AutopilotConfig

        return AutopilotConfig
    if name == "AutopilotState":
        from sim.autopilot.core import AutopilotState

        return AutopilotState
    if name == "VehicleModel":
        from sim.autopilot.dynamics import VehicleModel

        return VehicleModel
    raise AttributeError(f"module 'sim.autopilot' has no attribute {name!r}")
