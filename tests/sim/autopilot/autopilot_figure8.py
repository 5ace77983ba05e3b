"""The tracking reference shared by the tracking tests: a 10 s figure-eight at <= 5 m/s.

p(t) = centre + (A sin(w tau), B sin(2 w tau), 0) with w = 2 pi / 10 s, A = 5.5 m, B = 2.75 m
(peak speed 4.89 m/s, peak acceleration 4.8 m/s^2). tau(t) is a time warp that eases in from rest
over RAMP_S (smoothstep speed profile) and is tau = t - RAMP_S / 2 afterwards, so the scored
window [RAMP_S, RAMP_S + PERIOD_S] is exactly one full loop at full speed.
"""

import math

PERIOD_S = 10.0
RAMP_S = 2.0
A_M = 5.5
B_M = 2.75
W = 2.0 * math.pi / PERIOD_S


def _tau(t):
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    if t < RAMP_S:
        u = t / RAMP_S
        return RAMP_S * (u**3 - 0.5 * u**4), 3 * u * u - 2 * u**3, (6 * u - 6 * u * u) / RAMP_S
    return t - 0.5 * RAMP_S, 1.0, 0.0


def reference(t, centre=(0.0, 0.0, 3.0)):
    """(p_W, v_W, a_W) at time t since the start of the manoeuvre."""
    tau, td, tdd = _tau(t)
    s1, c1 = math.sin(W * tau), math.cos(W * tau)
    s2, c2 = math.sin(2 * W * tau), math.cos(2 * W * tau)
    fp = (A_M * s1, B_M * s2)
    fv = (A_M * W * c1, 2 * B_M * W * c2)
    fa = (-A_M * W * W * s1, -4 * B_M * W * W * s2)
    p = (centre[0] + fp[0], centre[1] + fp[1], centre[2])
    v = (fv[0] * td, fv[1] * td, 0.0)
    a = (fa[0] * td * td + fv[0] * tdd, fa[1] * td * td + fv[1] * tdd, 0.0)
    return p, v, a


def scored(t):
    return RAMP_S <= t <= RAMP_S + PERIOD_S
