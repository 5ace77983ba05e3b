"""Configuration of the SCP planner: the vehicle, its limits, the perception task, the solver."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from agents.planners.scp.model import VehicleParams
from protocol.camera import PHOTOGRAPHER_CAMERA as _CAM
from protocol.errors import ConfigError


@dataclass(frozen=True)
class ScpConfig:
    # ---- vehicle and its limits (paper / FACTS.md: x500 class) ----
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    thrust_min_n: float = 2.0  # [N] along body z; a little above zero keeps the rotors spinning
    thrust_max_n: float = 51.0  # [N]
    torque_max_n_m: tuple[float, float, float] = (2.0, 2.0, 0.5)  # [N m] body x, y, z
    v_max_m_s: float = 10.0  # [m/s] on every world axis (the paper's box limit)
    omega_max_rad_s: tuple[float, float, float] = (6.0, 6.0, 3.0)  # [rad/s] body rates
    # [rad] tilt per body axis at the nodes, as |q_x|, |q_y| <= sin(tilt / 2) (q_x^2 + q_y^2 is
    # sin^2 of half the tilt): the worst case, on a diagonal, is 2 asin(sqrt(2) sin(tilt / 2)),
    # 43 deg for 30 deg. Default pi: no bound (the paper's problem); the photographers fly with
    # 30 deg so their plans stay inside the autopilot's 45 deg limit.
    tilt_max_rad: float = math.pi
    lateral_force: bool = False  # [-] False: f_B = [0, 0, T] (a quadrotor); True: free 3-D body force
    z_min_m: float = 1.0  # [m] never lower than this at a node
    # ---- perception task ----
    eps_pos_m: float = 0.5  # [m] capture within this of the viewpoint
    eps_vel_m_s: float = 0.1  # [m/s] and this slow
    half_fov_x_rad: float = math.atan(_CAM.tan_half_x)  # [rad] 40 deg
    half_fov_y_rad: float = math.atan(_CAM.tan_half_y)  # [rad] atan(360 / 762.7) = 25.3 deg
    fov_margin_rad: float = math.radians(1.0)  # [rad] the linearised FOV is this much tighter
    # ---- obstacles ----
    margin_m: float = 1.5  # [m] planned clearance from every box
    clearance_m: float = 1.0  # [m] verified clearance: sphere of this radius never touches a box
    boxes_per_segment: int = 2  # [-] nearest boxes constrained on each sub-segment
    segments_per_interval: int = 2  # [-] sub-segments per node interval carrying obstacle rows
    verify_step_m: float = 0.05  # [m] dense sampling of the continuous trajectory for the fcl check
    max_refinements: int = 2  # [-] re-solves with more nodes after a collision
    keepout_tolerance_m: float = 0.2  # [m] the verified trajectory may enter another drone's keep-out this far
    # ---- discretisation ----
    nodes_transfer: int = 12  # [-] nodes of phases 1 and 3
    nodes_transfer_long: int = 20  # [-] the same when the guiding path is longer than long_transfer_m
    long_transfer_m: float = 60.0  # [m] or turns more than long_transfer_turn_rad in all
    long_transfer_turn_rad: float = 2.0  # [rad]
    # [-] the same when the guiding path is longer than very_long_transfer_m: 20 nodes, 5 m apart
    # round the corners of a 105 m way behind the MBS towers, diverged; 28 converge
    nodes_transfer_very_long: int = 28
    very_long_transfer_m: float = 90.0  # [m]
    nodes_per_visit: int = 7  # [-] node intervals per POI-to-POI leg of phase 2
    nodes_per_long_visit: int = 11  # [-] the same when a leg is longer than long_visit_m
    long_visit_m: float = 20.0  # [m] (path length of the longest leg of the phase)
    rk4_steps: int = 6  # [-] RK4 steps per node interval (even)
    max_phase_time_s: float = 120.0  # [s] upper bound on a phase's duration
    min_phase_time_s: float = 0.2  # [s]
    # ---- SCP ----
    max_iter: int = 30  # [-]
    w_time: float = 60.0  # [-] weight of the final time (scaled) against the unit trust region
    w_virtual: float = 1.0e3  # [-] L1 weight of virtual control
    w_slack: float = 1.0e3  # [-] L1 weight of obstacle / FOV slack
    tr_growth: float = 1.25  # [-] the trust-region weight grows by this each iteration
    tr_max_growth: float = 200.0  # [-] up to this factor
    tol_step: float = 2.0e-3  # [-] converged when the scaled step (inf-norm) is below this
    tol_defect_m: float = 2.0e-3  # [m] and the position defect below this
    tol_defect: float = 5.0e-3  # [-] and the scaled full-state defect below this
    tol_slack: float = 1.0e-4  # [-] and all slack below this
    # [-] or, instead of the small step, the final time changed less than this: 6e-3 against 3e-3
    # took 12 % fewer iterations over the benchmark's 42 clusters for 0.2-0.4 % more flight time
    tol_time_rel: float = 6.0e-3
    # [-] PIQP tolerances (residuals and duality gap, absolute and relative). Each QP is one step
    # of an outer loop that re-linearises anyway: 1e-4 saves PIQP iterations (about 5 % of the
    # compute) with the same flight times, defects and capture accuracy as 1e-5. (A lower w_time,
    # 45, saved 10 % more but stopped 6 % above the analytic minimum time of tests/agents/scp.)
    solver_eps: float = 1.0e-4
    # ---- budget and output ----
    time_budget_s: float = 3.0  # [s] compute for one assignment (all phases)
    sample_rate_hz: float = 50.0  # [Hz] output samples

    def __post_init__(self) -> None:
        positive = [
            "thrust_max_n",
            "v_max_m_s",
            "tilt_max_rad",
            "eps_pos_m",
            "eps_vel_m_s",
            "half_fov_x_rad",
            "half_fov_y_rad",
            "margin_m",
            "clearance_m",
            "long_visit_m",
            "long_transfer_m",
            "long_transfer_turn_rad",
            "very_long_transfer_m",
            "verify_step_m",
            "keepout_tolerance_m",
            "max_phase_time_s",
            "min_phase_time_s",
            "w_time",
            "w_virtual",
            "w_slack",
            "tol_step",
            "tol_defect_m",
            "tol_defect",
            "tol_slack",
            "tol_time_rel",
            "solver_eps",
            "time_budget_s",
            "sample_rate_hz",
        ]
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"scp.{name}: must be a finite number > 0, got {v!r}")
        if not 0.0 <= self.thrust_min_n < self.vehicle.hover_thrust_n < self.thrust_max_n:
            raise ConfigError("scp.thrust_min_n/thrust_max_n: need 0 <= min < hover thrust < max")
        for name in ("torque_max_n_m", "omega_max_rad_s"):
            v = getattr(self, name)
            if len(v) != 3 or not all(x > 0 for x in v):
                raise ConfigError(f"scp.{name}: must be three numbers > 0, got {v!r}")
        if not (self.half_fov_x_rad < math.pi / 2 and self.half_fov_y_rad < math.pi / 2):
            raise ConfigError("scp.half_fov_*_rad: must be below pi/2")
        if self.fov_margin_rad < 0 or self.fov_margin_rad >= min(self.half_fov_x_rad, self.half_fov_y_rad):
            raise ConfigError("scp.fov_margin_rad: must be in [0, the smaller half-angle)")
        if self.clearance_m > self.margin_m:
            raise ConfigError("scp.clearance_m: must not exceed margin_m (the planned clearance)")
        for name, lo in (
            ("boxes_per_segment", 1),
            ("segments_per_interval", 1),
            ("nodes_transfer", 4),
            ("nodes_transfer_long", 4),
            ("nodes_transfer_very_long", 4),
            ("nodes_per_visit", 3),
            ("nodes_per_long_visit", 3),
            ("rk4_steps", 2),
            ("max_iter", 1),
            ("max_refinements", 0),
        ):
            v = getattr(self, name)
            if not isinstance(v, int) or v < lo:
                raise ConfigError(f"scp.{name}: must be an integer >= {lo}, got {v!r}")
        if self.rk4_steps % self.segments_per_interval:
            raise ConfigError("scp.rk4_steps: must be a multiple of segments_per_interval")
        if self.min_phase_time_s >= self.max_phase_time_s:
            raise ConfigError("scp.min_phase_time_s: must be below max_phase_time_s")
        if self.tr_growth < 1.0 or self.tr_max_growth < 1.0:
            raise ConfigError("scp.tr_growth/tr_max_growth: must be >= 1")

    def precise(self) -> ScpConfig:
        """The same configuration iterated closer to the minimum time: a slower-growing trust-region
        weight and a tighter stopping rule (about twice the iterations; 1-2 % closer to t*)."""
        return replace(self, tr_growth=1.1, tol_time_rel=1.0e-3, max_iter=max(self.max_iter, 40))

    @staticmethod
    def field_names() -> list[str]:
        return [f.name for f in fields(ScpConfig)]

    @staticmethod
    def from_dict(raw: dict) -> ScpConfig:
        """From a mapping of field names (the vehicle as a nested mapping); unknown keys are refused."""
        if not isinstance(raw, dict):
            raise ConfigError("scp: expected a mapping of settings")
        unknown = sorted(set(raw) - set(ScpConfig.field_names()))
        if unknown:
            raise ConfigError(f"scp.{unknown[0]}: unknown setting")
        kw = dict(raw)
        if "vehicle" in kw:
            v = kw["vehicle"]
            names = {f.name for f in fields(VehicleParams)}
            if not isinstance(v, dict) or set(v) - names:
                raise ConfigError(f"scp.vehicle: expected a mapping of {sorted(names)}")
            if "inertia_kg_m2" in v:
                v = {**v, "inertia_kg_m2": tuple(v["inertia_kg_m2"])}
            kw["vehicle"] = VehicleParams(**v)
        for name in ("torque_max_n_m", "omega_max_rad_s"):
            if name in kw:
                kw[name] = tuple(kw[name])
        try:
            return ScpConfig(**kw)
        except TypeError as exc:
            raise ConfigError(f"scp: {exc}") from None

    @staticmethod
    def from_file(path: str | Path) -> ScpConfig:
        """From a JSON file holding the mapping `from_dict` takes."""
        p = Path(path)
        try:
            raw = json.loads(p.read_text(encoding="utf-8"))
        except OSError as exc:
            raise ConfigError(f"scp: cannot read {p}: {exc.strerror or exc}") from None
        except json.JSONDecodeError as exc:
            raise ConfigError(f"scp {p.name}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
        return ScpConfig.from_dict(raw)


# What the photographers fly: within what the autopilot can track, 1.37 g of thrust and at most
# 30 deg of tilt per axis (43 deg on a diagonal) against its 45 deg limit (MPC_TILTMAX_AIR). The
# paper's limits (51 N, no tilt bound) gave plans the vehicle followed 2 m off.
TRACKABLE = ScpConfig(thrust_max_n=28.0, tilt_max_rad=math.radians(30.0))
