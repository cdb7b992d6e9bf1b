"""Quaternion math in MuJoCo's convention: scalar first (w, x, y, z), Hamilton product, a unit
quaternion q maps body-frame vectors to the world frame (v_w = q * v_b * q^-1).

Every function takes batches (leading dimensions ``...``) and works on numpy arrays and on torch
tensors alike (the same code path: only indexing, elementwise ops and ``stack``).
"""

from __future__ import annotations

import numpy as np


def _stack(xs, like):
    if isinstance(like, np.ndarray):
        return np.stack(xs, axis=-1)
    import torch

    return torch.stack(xs, dim=-1)


def xyzw_to_wxyz(q_xyzw):
    """Reorder quaternions from scalar-last (x, y, z, w) to MuJoCo's scalar-first (w, x, y, z).

    Shape: (..., 4) -> (..., 4).
    """
    return q_xyzw[..., [3, 0, 1, 2]]


def wxyz_to_xyzw(q_wxyz):
    """Reorder quaternions from (w, x, y, z) to (x, y, z, w). Shape: (..., 4) -> (..., 4)."""
    return q_wxyz[..., [1, 2, 3, 0]]


def quat_conjugate(q_wxyz):
    """Conjugate (the inverse of a unit quaternion). Shape: (..., 4)."""
    return _stack([q_wxyz[..., 0], -q_wxyz[..., 1], -q_wxyz[..., 2], -q_wxyz[..., 3]], q_wxyz)


def quat_mul(a_wxyz, b_wxyz):
    """Hamilton product a * b (apply b, then a). Shapes: (..., 4), (..., 4) -> (..., 4)."""
    aw, ax, ay, az = a_wxyz[..., 0], a_wxyz[..., 1], a_wxyz[..., 2], a_wxyz[..., 3]
    bw, bx, by, bz = b_wxyz[..., 0], b_wxyz[..., 1], b_wxyz[..., 2], b_wxyz[..., 3]
    return _stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], a_wxyz)


def _cross(a, b):
    return _stack([
        a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
        a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
        a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
    ], a)


def quat_rotate(q_wxyz, v):
    """Rotate vectors by unit quaternions: body frame -> world frame (R(q) v).

    Shapes: q (..., 4), v (..., 3) -> (..., 3). Uses v' = v + 2w (u x v) + 2 u x (u x v), u = q.xyz.
    """
    u = q_wxyz[..., 1:4]
    w = q_wxyz[..., 0:1]
    t = 2.0 * _cross(u, v)
    return v + w * t + _cross(u, t)


def quat_rotate_inverse(q_wxyz, v):
    """Rotate vectors by the inverse of unit quaternions: world frame -> body frame (R(q)^T v).

    Shapes: q (..., 4), v (..., 3) -> (..., 3).
    """
    u = q_wxyz[..., 1:4]
    w = q_wxyz[..., 0:1]
    t = 2.0 * _cross(u, v)
    return v - w * t + _cross(u, t)


def projected_gravity(quat_wxyz):
    """Unit gravity direction expressed in the body frame: R(q)^T (0, 0, -1).

    Shape: (..., 4) -> (..., 3). Upright: (0, 0, -1); lying on the back: g_x ~ +-1, g_z ~ 0.
    Written out (no temporaries): g = (-2 (x z - w y), -2 (y z + w x), -(1 - 2 (x^2 + y^2))).
    """
    w, x, y, z = quat_wxyz[..., 0], quat_wxyz[..., 1], quat_wxyz[..., 2], quat_wxyz[..., 3]
    return _stack([
        -2.0 * (x * z - w * y),
        -2.0 * (y * z + w * x),
        -(1.0 - 2.0 * (x * x + y * y)),
    ], quat_wxyz)


def quat_log(q_wxyz):
    """Rotation vector (axis * angle, rad) of unit quaternions, angle in [0, pi]. numpy only.

    Shape: (..., 4) -> (..., 3). The sign of q is fixed to w >= 0 first (q and -q are the same
    rotation), so the result is the shortest rotation.
    """
    q = np.where(q_wxyz[..., :1] < 0.0, -q_wxyz, q_wxyz)
    v = q[..., 1:4]
    s = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(s, q[..., 0])
    # angle / s -> 2 / w as s -> 0 (first-order series of 2 atan2(s, w) / s).
    small = s < 1e-12
    scale = np.where(small, 2.0 / np.where(small, q[..., 0], 1.0), angle / np.where(small, 1.0, s))
    return v * scale[..., None]


def quat_exp(rotvec):
    """Unit quaternion (w, x, y, z) of rotation vectors (axis * angle, rad). numpy only.

    Shape: (..., 3) -> (..., 4).
    """
    angle = np.linalg.norm(rotvec, axis=-1)
    half = 0.5 * angle
    small = angle < 1e-12
    k = np.where(small, 0.5, np.sin(half) / np.where(small, 1.0, angle))
    return np.concatenate([np.cos(half)[..., None], rotvec * k[..., None]], axis=-1)


def make_continuous(q_wxyz: np.ndarray) -> np.ndarray:
    """Flip signs along axis 0 so consecutive quaternions lie in the same hemisphere (q . q' >= 0).

    Shape: (N, 4) -> (N, 4); the rotations are unchanged.
    """
    q = np.array(q_wxyz, dtype=np.float64, copy=True)
    dots = np.sum(q[1:] * q[:-1], axis=-1)
    flips = np.concatenate([[1.0], np.cumprod(np.where(dots < 0.0, -1.0, 1.0))])
    return q * flips[:, None]


def slerp(q0_wxyz: np.ndarray, q1_wxyz: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation on the shortest arc. numpy only.

    Shapes: q0, q1 (N, 4) unit quaternions, t (N,) in [0, 1] -> (N, 4) unit quaternions.
    q(t) = q0 * exp(t * log(q0^-1 q1)).
    """
    rel = quat_mul(quat_conjugate(q0_wxyz), q1_wxyz)
    out = quat_mul(q0_wxyz, quat_exp(quat_log(rel) * t[:, None]))
    return out / np.linalg.norm(out, axis=-1, keepdims=True)
