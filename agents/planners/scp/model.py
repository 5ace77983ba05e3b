"""The photographer's 6-DoF rigid-body model with time dilation, and its analytic Jacobians (numpy).

State x = [p(3), v(3), q(4), w(3), t] in R^14, input u = [f_B(3), M_B(3), s] in R^7, world ENU,
quaternion scalar-first body -> world. In physical time

    p' = v,  v' = C(q) f_B / m + g,  q' = 1/2 Omega(w) q,  w' = J^-1 (M_B - w x J w),

and in the normalised time tau in [0, 1] of a phase everything is scaled by the dilation s = dt/dtau,
with the clock t itself a state (t' = s). Every function here is batched over a leading axis so one
call evaluates all nodes or all integration points of a phase at once. C(q) is the same polynomial
as `protocol.geometry.quat_to_rot`, so it (and its Jacobian) stays defined off the unit sphere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from protocol.geometry import euler_zyx_of_quat

NX = 14  # [-] state size
NU = 7  # [-] input size
IP, IV, IQ, IW, IT = slice(0, 3), slice(3, 6), slice(6, 10), slice(10, 13), 13
IF, IM, IS = slice(0, 3), slice(3, 6), 6
IZ = 2  # [-] the height p_z within the state (and the upward thrust f_z within the input: IFZ)
IFZ = 2
IQ_TILT = slice(7, 9)  # [-] the quaternion's x and y: both zero when level (no roll, no pitch)
IRATE = slice(0, IT)  # [-] the states with their own dynamics (p, v, q, w); the clock's rate is s


@dataclass(frozen=True)
class VehicleParams:
    mass_kg: float = 2.08
    inertia_kg_m2: tuple[float, float, float] = (0.02, 0.02, 0.04)  # diagonal of J
    gravity_m_s2: float = 9.81

    @property
    def J(self) -> np.ndarray:
        return np.asarray(self.inertia_kg_m2, float)

    @property
    def g_W(self) -> np.ndarray:
        return np.array([0.0, 0.0, -self.gravity_m_s2])

    @property
    def hover_thrust_n(self) -> float:
        return self.mass_kg * self.gravity_m_s2


def rot(q: np.ndarray) -> np.ndarray:
    """C(q) for quaternions (..., 4) [w, x, y, z] -> (..., 3, 3), body -> world."""
    w, x, y, z = np.moveaxis(np.asarray(q, float), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def d_rot_times(q: np.ndarray, f: np.ndarray) -> np.ndarray:
    """d(C(q) f)/dq for q (..., 4) and f (..., 3) -> (..., 3, 4) (columns w, x, y, z)."""
    w, x, y, z = np.moveaxis(np.asarray(q, float), -1, 0)
    f0, f1, f2 = np.moveaxis(np.asarray(f, float), -1, 0)
    dw = np.stack([-2 * z * f1 + 2 * y * f2, 2 * z * f0 - 2 * x * f2, -2 * y * f0 + 2 * x * f1], -1)
    dx = np.stack(
        [2 * y * f1 + 2 * z * f2, 2 * y * f0 - 4 * x * f1 - 2 * w * f2, 2 * z * f0 + 2 * w * f1 - 4 * x * f2], -1
    )
    dy = np.stack(
        [-4 * y * f0 + 2 * x * f1 + 2 * w * f2, 2 * x * f0 + 2 * z * f2, -2 * w * f0 + 2 * z * f1 - 4 * y * f2], -1
    )
    dz = np.stack(
        [-4 * z * f0 - 2 * w * f1 + 2 * x * f2, 2 * w * f0 - 4 * z * f1 + 2 * y * f2, 2 * x * f0 + 2 * y * f1], -1
    )
    return np.stack([dw, dx, dy, dz], -1)


def rot_t_times(q: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """C(q)^T d and its Jacobian d(C(q)^T d)/dq (..., 3, 4): C(q)^T is C of the conjugate."""
    qc = np.asarray(q, float) * np.array([1.0, -1.0, -1.0, -1.0])
    val = np.einsum("...ji,...j->...i", rot(q), d)
    return val, d_rot_times(qc, d) * np.array([1.0, -1.0, -1.0, -1.0])


def omega_matrix(w: np.ndarray) -> np.ndarray:
    """Omega(w) (..., 4, 4) with q' = 1/2 Omega(w) q for body rates w (..., 3)."""
    wx, wy, wz = np.moveaxis(np.asarray(w, float), -1, 0)
    o = np.zeros_like(wx)
    return np.stack(
        [
            np.stack([o, -wx, -wy, -wz], -1),
            np.stack([wx, o, wz, -wy], -1),
            np.stack([wy, -wz, o, wx], -1),
            np.stack([wz, wy, -wx, o], -1),
        ],
        -2,
    )


def xi_matrix(q: np.ndarray) -> np.ndarray:
    """Xi(q) (..., 4, 3) with Omega(w) q = Xi(q) w."""
    w, x, y, z = np.moveaxis(np.asarray(q, float), -1, 0)
    return np.stack(
        [
            np.stack([-x, -y, -z], -1),
            np.stack([w, -z, y], -1),
            np.stack([z, w, -x], -1),
            np.stack([-y, x, w], -1),
        ],
        -2,
    )


def skew(a: np.ndarray) -> np.ndarray:
    ax, ay, az = np.moveaxis(np.asarray(a, float), -1, 0)
    o = np.zeros_like(ax)
    return np.stack([np.stack([o, -az, ay], -1), np.stack([az, o, -ax], -1), np.stack([-ay, ax, o], -1)], -2)


def physical_rates(x: np.ndarray, u: np.ndarray, vp: VehicleParams) -> np.ndarray:
    """d/dt of [p, v, q, w] (n, 13) in physical time (the dilation s is not applied)."""
    return _rates_T(np.asarray(x, float).T, np.asarray(u, float).T, vp).T


def _rates_T(xT: np.ndarray, uT: np.ndarray, vp: VehicleParams) -> np.ndarray:
    """Row-wise (transposed, (13, n)) rates: a few dozen numpy operations on contiguous rows."""
    w, qx, qy, qz = xT[IQ]
    wx, wy, wz = xT[IW]
    f0, f1, f2 = uT[IF]
    m0, m1, m2 = uT[IM]
    xx, yy, zz, xy, xz, yz = qx * qx, qy * qy, qz * qz, qx * qy, qx * qz, qy * qz
    wxq, wyq, wzq = w * qx, w * qy, w * qz
    im = 1.0 / vp.mass_kg
    J0, J1, J2 = vp.inertia_kg_m2
    out = np.empty((IRATE.stop,) + xT.shape[1:])
    out[IP] = xT[IV]
    v_dot, q_dot, w_dot = out[IV], out[IQ], out[IW]  # views: rows of `out`
    v_dot[0] = ((1 - 2 * (yy + zz)) * f0 + 2 * (xy - wzq) * f1 + 2 * (xz + wyq) * f2) * im
    v_dot[1] = (2 * (xy + wzq) * f0 + (1 - 2 * (xx + zz)) * f1 + 2 * (yz - wxq) * f2) * im
    v_dot[2] = (2 * (xz - wyq) * f0 + 2 * (yz + wxq) * f1 + (1 - 2 * (xx + yy)) * f2) * im - vp.gravity_m_s2
    q_dot[0] = 0.5 * (-wx * qx - wy * qy - wz * qz)
    q_dot[1] = 0.5 * (wx * w + wz * qy - wy * qz)
    q_dot[2] = 0.5 * (wy * w - wz * qx + wx * qz)
    q_dot[3] = 0.5 * (wz * w + wy * qx - wx * qy)
    w_dot[0] = (m0 - (J2 - J1) * wy * wz) / J0
    w_dot[1] = (m1 - (J0 - J2) * wz * wx) / J1
    w_dot[2] = (m2 - (J1 - J0) * wx * wy) / J2
    return out


def dynamics(x: np.ndarray, u: np.ndarray, vp: VehicleParams) -> np.ndarray:
    """dx/dtau (n, 14) of the time-dilated model for states (n, 14) and inputs (n, 7)."""
    xT, uT = np.asarray(x, float).T, np.asarray(u, float).T
    out = np.empty((NX,) + xT.shape[1:])
    out[IRATE] = _rates_T(xT, uT, vp) * uT[IS]
    out[IT] = uT[IS]
    return out.T


def jacobians(x: np.ndarray, u: np.ndarray, vp: VehicleParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(dx/dtau (n, 14), A = d(dx/dtau)/dx (n, 14, 14), B = d(dx/dtau)/du (n, 14, 7)).

    Written entry by entry on transposed rows (the sparsity is fixed), which is several times
    faster than assembling the blocks from batched matrices for the small batches SCP uses.
    """
    xT, uT = np.asarray(x, float).T, np.asarray(u, float).T
    n = xT.shape[1]
    w, qx, qy, qz = xT[IQ]
    wx, wy, wz = xT[IW]
    f0, f1, f2 = uT[IF]
    s = uT[IS]
    J0, J1, J2 = vp.inertia_kg_m2
    sm = s / vp.mass_kg
    hs = 0.5 * s
    rates = _rates_T(xT, uT, vp)
    A = np.zeros((NX, NX, n))
    B = np.zeros((NX, NU, n))
    # the non-zero blocks, as views named by the slices they cover (entries local to the block)
    A_pv, A_vq, A_qq, A_qw, A_ww = A[IP, IV], A[IV, IQ], A[IQ, IQ], A[IQ, IW], A[IW, IW]
    B_vf, B_wm = B[IV, IF], B[IW, IM]
    A_pv[0, 0] = A_pv[1, 1] = A_pv[2, 2] = s
    # d(C(q) f)/dq, scaled by s/m (columns w, x, y, z)
    a2, b2, c2 = 2 * sm * f0, 2 * sm * f1, 2 * sm * f2
    A_vq[0, 0] = -qz * b2 + qy * c2
    A_vq[0, 1] = qy * b2 + qz * c2
    A_vq[0, 2] = -2 * qy * a2 + qx * b2 + w * c2
    A_vq[0, 3] = -2 * qz * a2 - w * b2 + qx * c2
    A_vq[1, 0] = qz * a2 - qx * c2
    A_vq[1, 1] = qy * a2 - 2 * qx * b2 - w * c2
    A_vq[1, 2] = qx * a2 + qz * c2
    A_vq[1, 3] = w * a2 - 2 * qz * b2 + qy * c2
    A_vq[2, 0] = -qy * a2 + qx * b2
    A_vq[2, 1] = qz * a2 + w * b2 - 2 * qx * c2
    A_vq[2, 2] = -w * a2 + qz * b2 - 2 * qy * c2
    A_vq[2, 3] = qx * a2 + qy * b2
    # 1/2 Omega(w) and 1/2 Xi(q), scaled by s
    hwx, hwy, hwz = hs * wx, hs * wy, hs * wz
    A_qq[0, 1], A_qq[0, 2], A_qq[0, 3] = -hwx, -hwy, -hwz
    A_qq[1, 0], A_qq[1, 2], A_qq[1, 3] = hwx, hwz, -hwy
    A_qq[2, 0], A_qq[2, 1], A_qq[2, 3] = hwy, -hwz, hwx
    A_qq[3, 0], A_qq[3, 1], A_qq[3, 2] = hwz, hwy, -hwx
    hw, hx, hy, hz = hs * w, hs * qx, hs * qy, hs * qz
    A_qw[0, 0], A_qw[0, 1], A_qw[0, 2] = -hx, -hy, -hz
    A_qw[1, 0], A_qw[1, 1], A_qw[1, 2] = hw, -hz, hy
    A_qw[2, 0], A_qw[2, 1], A_qw[2, 2] = hz, hw, -hx
    A_qw[3, 0], A_qw[3, 1], A_qw[3, 2] = -hy, hx, hw
    # gyroscopic term -J^-1 (w x J w) for diagonal J
    k0, k1, k2 = -(J2 - J1) / J0 * s, -(J0 - J2) / J1 * s, -(J1 - J0) / J2 * s
    A_ww[0, 1], A_ww[0, 2] = k0 * wz, k0 * wy
    A_ww[1, 0], A_ww[1, 2] = k1 * wz, k1 * wx
    A_ww[2, 0], A_ww[2, 1] = k2 * wy, k2 * wx
    # inputs: C(q)/m, J^-1, and the dilation column (the physical rates)
    xx, yy, zz, xy, xz, yz = qx * qx, qy * qy, qz * qz, qx * qy, qx * qz, qy * qz
    wxq, wyq, wzq = w * qx, w * qy, w * qz
    B_vf[0, 0] = (1 - 2 * (yy + zz)) * sm
    B_vf[0, 1] = 2 * (xy - wzq) * sm
    B_vf[0, 2] = 2 * (xz + wyq) * sm
    B_vf[1, 0] = 2 * (xy + wzq) * sm
    B_vf[1, 1] = (1 - 2 * (xx + zz)) * sm
    B_vf[1, 2] = 2 * (yz - wxq) * sm
    B_vf[2, 0] = 2 * (xz - wyq) * sm
    B_vf[2, 1] = 2 * (yz + wxq) * sm
    B_vf[2, 2] = (1 - 2 * (xx + yy)) * sm
    B_wm[0, 0], B_wm[1, 1], B_wm[2, 2] = s / J0, s / J1, s / J2
    B[IRATE, IS] = rates
    B[IT, IS] = 1.0
    xdot = np.empty((NX, n))
    xdot[IRATE] = rates * s
    xdot[IT] = s
    return xdot.T, A.transpose(2, 0, 1), B.transpose(2, 0, 1)


def yaw_rate(q: np.ndarray, w: np.ndarray) -> np.ndarray:
    """World yaw rate [rad/s] (ZYX Euler) from attitude (..., 4) and body rates (..., 3)."""
    roll, pitch, _yaw = euler_zyx_of_quat(q)
    cp = np.maximum(np.cos(pitch), 1e-6)
    return (np.sin(roll) * w[..., 1] + np.cos(roll) * w[..., 2]) / cp


def continuous_quaternions(q: np.ndarray) -> np.ndarray:
    """The same attitudes (N, 4), each quaternion in the hemisphere of the one before it.

    q and -q are one rotation but two states to the linearised dynamics: a sign change between
    two nodes reads as a defect of norm 2, which the first SCP steps try to close."""
    q = np.asarray(q, float)
    d = np.einsum("ij,ij->i", q[1:], q[:-1])
    sign = np.concatenate([[1.0], np.cumprod(np.where(d < 0.0, -1.0, 1.0))])
    return q * sign[:, None]
