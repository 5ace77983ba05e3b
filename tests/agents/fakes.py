"""Fakes shared by the agents' flight tests: a sim clock the tests move by hand, and a pilot that
puts the vehicle exactly on each setpoint as that clock advances."""
import numpy as np

from agents.trajectory import Setpoint

DT_S = 0.05  # [s] sim time per setpoint


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def now_s(self) -> float:
        return self.t


class FakePilot:
    """Puts the vehicle exactly on each setpoint as sim time advances; records where it went."""

    def __init__(self, clock: FakeClock) -> None:
        self.clock = clock
        self.last = Setpoint(np.array([0.0, 0.0, 10.0]), np.zeros(3), np.zeros(3), 0.0, 0.0)
        self.track: list[tuple[float, np.ndarray]] = []
        self._hold: np.ndarray | None = None

    def _step(self, sp: Setpoint, on_tick) -> None:
        self.clock.t += DT_S
        self.last = sp
        self.track.append((self.clock.t, sp.p_W.copy()))
        if on_tick is not None:
            on_tick()

    def fly(self, leg, on_tick=None) -> None:
        t0 = self.clock.t
        while self.clock.t - t0 < leg.duration_s:
            if self._hold is not None:  # a stop was ordered from on_tick
                return
            self._step(leg.sample(self.clock.t - t0 + DT_S), on_tick)

    def hover(self, p_W, yaw_rad) -> None:
        self._hold = np.asarray(p_W, float)
        self.last = Setpoint(self._hold.copy(), np.zeros(3), np.zeros(3), yaw_rad, 0.0)

    def hold_until(self, p_W, yaw_rad, done, timeout_s, on_tick=None) -> bool:
        self.hover(p_W, yaw_rad)
        t_end = self.clock.t + timeout_s
        while self.clock.t < t_end:
            if done():
                break
            self._step(self.last, on_tick)
        self._hold = None
        return done()

    def settled_at(self, p_W, pos_tol_m, speed_tol_m_s) -> bool:
        return True
