"""Frame conversions at the MAVLink boundary: the only place where NED and FRD appear.

FlockSight works in the world frame ENU (x east, y north, z up) with bodies in FLU (x forward,
y left, z up). MAVLink (PX4) uses the local frame NED (x north, y east, z down) with bodies in FRD
(x forward, y right, z down). Quaternions are scalar-first ``[w, x, y, z]`` and take body vectors
into the world frame (``q_BW``), in both conventions.

Everything here is pure and works on plain sequences or numpy arrays of floats; vectors come back
as ``np.ndarray`` of shape (3,), quaternions of shape (4,) with ``w >= 0``.

Hand-checkable anchors (tested in tests/protocol/test_frames.py):
- ENU (1, 2, 3) is NED (2, 1, -3); the map is its own inverse.
- A FLU body at identity attitude in ENU faces east: in NED that is yaw +90 deg,
  ``q = [cos 45, 0, 0, sin 45]``.
- Yaw: ENU yaw is measured from east counter-clockwise, NED yaw from north clockwise:
  ``yaw_NED = pi/2 - yaw_ENU`` (wrapped to (-pi, pi]).
"""

from __future__ import annotations

import math

import numpy as np

from protocol.geometry import FloatVector, wrap_angle

_H = math.sqrt(0.5)
# q_NE = [0, h, h, 0]: rotation taking ENU vectors into NED (180 deg about (1, 1, 0)/sqrt 2).
# q_LR = [0, 1, 0, 0]: rotation taking FRD vectors into FLU (180 deg about body x).

EARTH_RADIUS_M = 6378137.0  # [m] WGS-84 equatorial radius, used for the local tangent plane


def enu_to_ned(v_enu: FloatVector) -> np.ndarray:
    """Vector in ENU -> the same vector in NED: (e, n, u) -> (n, e, -u)."""
    return np.array([float(v_enu[1]), float(v_enu[0]), -float(v_enu[2])])


def ned_to_enu(v_ned: FloatVector) -> np.ndarray:
    """Vector in NED -> the same vector in ENU: (n, e, d) -> (e, n, -d)."""
    return np.array([float(v_ned[1]), float(v_ned[0]), -float(v_ned[2])])


def flu_to_frd(v_flu: FloatVector) -> np.ndarray:
    """Body vector in FLU -> FRD (also angular velocity): (x, y, z) -> (x, -y, -z)."""
    return np.array([float(v_flu[0]), -float(v_flu[1]), -float(v_flu[2])])


def frd_to_flu(v_frd: FloatVector) -> np.ndarray:
    """Body vector in FRD -> FLU: (x, y, z) -> (x, -y, -z)."""
    return np.array([float(v_frd[0]), -float(v_frd[1]), -float(v_frd[2])])


def _qmul(a, b) -> tuple[float, float, float, float]:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def quat_multiply(a: FloatVector, b: FloatVector) -> np.ndarray:
    """Hamilton product a * b of scalar-first quaternions."""
    return np.array(_qmul([float(c) for c in a], [float(c) for c in b]))


def _canonical(q) -> np.ndarray:
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if not n > 0.0:
        raise ValueError("quaternion has zero norm")
    if q[0] < 0.0:
        n = -n
    return np.array((q[0] / n, q[1] / n, q[2] / n, q[3] / n))


def _fixed_rotations(q) -> np.ndarray:
    # q_NE * q * q_LR. Both fixed rotations are 180 deg turns, hence their own inverses, so
    # this one function converts in both directions.
    t = _qmul((0.0, _H, _H, 0.0), [float(c) for c in q])
    return _canonical(_qmul(t, (0.0, 1.0, 0.0, 0.0)))


def quat_enu_flu_to_ned_frd(q_BW_enu: FloatVector) -> np.ndarray:
    """Attitude body(FLU)->world(ENU) -> attitude body(FRD)->world(NED), normalised, w >= 0."""
    return _fixed_rotations(q_BW_enu)


def quat_ned_frd_to_enu_flu(q_BW_ned: FloatVector) -> np.ndarray:
    """Attitude body(FRD)->world(NED) -> attitude body(FLU)->world(ENU), normalised, w >= 0."""
    return _fixed_rotations(q_BW_ned)


def yaw_enu_to_ned(yaw_enu_rad: float) -> float:
    """Heading from east counter-clockwise -> heading from north clockwise, in (-pi, pi]."""
    return wrap_angle(math.pi / 2.0 - float(yaw_enu_rad))


def yaw_ned_to_enu(yaw_ned_rad: float) -> float:
    """Heading from north clockwise -> heading from east counter-clockwise, in (-pi, pi]."""
    return wrap_angle(math.pi / 2.0 - float(yaw_ned_rad))


def yaw_rate_enu_to_ned(yaw_rate_enu_rad_s: float) -> float:
    """Yaw rate about world up -> yaw rate about world down (sign flip)."""
    return -float(yaw_rate_enu_rad_s)


def yaw_rate_ned_to_enu(yaw_rate_ned_rad_s: float) -> float:
    """Yaw rate about world down -> yaw rate about world up (sign flip)."""
    return -float(yaw_rate_ned_rad_s)


def enu_to_geodetic(
    p_W: FloatVector, home_lat_deg: float, home_lon_deg: float, home_alt_m: float
) -> tuple[float, float, float]:
    """Local ENU offset from home -> (lat_deg, lon_deg, alt_m AMSL) on the local tangent plane.

    Flat-earth (equirectangular) approximation, good to millimetres over the few kilometres a
    mission spans; the exact inverse of `geodetic_to_enu`.
    """
    lat0 = math.radians(home_lat_deg)
    lat = home_lat_deg + math.degrees(float(p_W[1]) / EARTH_RADIUS_M)
    lon = home_lon_deg + math.degrees(float(p_W[0]) / (EARTH_RADIUS_M * math.cos(lat0)))
    return lat, lon, home_alt_m + float(p_W[2])


def geodetic_to_enu(
    lat_deg: float, lon_deg: float, alt_m: float, home_lat_deg: float, home_lon_deg: float, home_alt_m: float
) -> np.ndarray:
    """(lat_deg, lon_deg, alt_m AMSL) -> local ENU offset from home; inverse of `enu_to_geodetic`."""
    lat0 = math.radians(home_lat_deg)
    north = math.radians(lat_deg - home_lat_deg) * EARTH_RADIUS_M
    east = math.radians(lon_deg - home_lon_deg) * EARTH_RADIUS_M * math.cos(lat0)
    return np.array([east, north, alt_m - home_alt_m])
