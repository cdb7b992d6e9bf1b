"""Velocities and resampling of a clip to the policy rate.

Velocities are central differences at the SOURCE rate (one-sided at the two ends), then
interpolated to the target rate together with the poses; this keeps the full 2/30 s difference
window of the recorded frames instead of differencing the piecewise-linear resampled signal.
- linear: v_w[i] = (p[i+1] - p[i-1]) / (2h), world frame (MuJoCo's free-joint qvel[0:3]);
- angular: w_w[i] = log(q[i+1] q[i-1]^-1) / (2h) (world-frame rotation vector), then
  w_b[i] = R(q[i])^T w_w[i], body frame (MuJoCo's free-joint qvel[3:6]); exact for rotation at a
  constant rate about a fixed world axis or a fixed body axis;
- joints: (q[i+1] - q[i-1]) / (2h).
Resampling: linear interpolation for positions, joint angles and all velocities, slerp for the
orientation, at t_k = k / rate_hz for every t_k within the clip's duration (N - 1) / fps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sdamp.motions.loader import SourceClip
from sdamp.motions.quat import quat_conjugate, quat_log, quat_mul, quat_rotate_inverse, slerp

POLICY_RATE_HZ = 50.0


@dataclass(frozen=True)
class Motion:
    """A clip in MuJoCo's state layout at a fixed rate.

    Attributes:
        name: clip name.
        rate_hz: frame rate of qpos/qvel.
        qpos: (M, 36) pelvis position (world, m), quaternion w x y z, 29 hinges (model order, rad).
        qvel: (M, 35) pelvis linear velocity (WORLD, m/s), angular velocity (BODY, rad/s), hinges (rad/s).
    """

    name: str
    rate_hz: float
    qpos: np.ndarray
    qvel: np.ndarray

    @property
    def num_frames(self) -> int:
        return self.qpos.shape[0]

    @property
    def duration_s(self) -> float:
        """(M - 1) / rate_hz."""
        return (self.num_frames - 1) / self.rate_hz


def finite_difference_qvel(qpos: np.ndarray, fps: float) -> np.ndarray:
    """qvel (N, 35) of a pose sequence qpos (N, 36) sampled at ``fps`` (see the module docstring).

    Needs N >= 2. The quaternions need not be sign-continuous (the log takes the short arc).
    """
    n = qpos.shape[0]
    if n < 2:
        raise ValueError(f"need at least 2 frames to difference, got {n}")
    h = 1.0 / fps
    lin_w = np.gradient(qpos[:, 0:3], h, axis=0)
    joint = np.gradient(qpos[:, 7:], h, axis=0)
    q = qpos[:, 3:7]
    nxt = np.concatenate([q[1:], q[-1:]])
    prv = np.concatenate([q[:1], q[:-1]])
    span = np.full(n, 2.0 * h)
    span[0] = span[-1] = h
    ang_w = quat_log(quat_mul(nxt, quat_conjugate(prv))) / span[:, None]
    ang_b = quat_rotate_inverse(q, ang_w)
    return np.concatenate([lin_w, ang_b, joint], axis=1)


def resample(qpos: np.ndarray, qvel: np.ndarray, fps: float, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Resample poses and velocities from ``fps`` to ``rate_hz``.

    Shapes: qpos (N, 36), qvel (N, 35) -> (M, 36), (M, 35) with M = floor((N - 1) / fps * rate_hz) + 1.
    Frame k is at t_k = k / rate_hz; frame k of the output equals source frame i where t_k = i / fps.
    """
    n = qpos.shape[0]
    m = int(np.floor((n - 1) / fps * rate_hz + 1e-9)) + 1
    u = np.arange(m) * (fps / rate_hz)
    i0 = np.minimum(np.floor(u + 1e-9).astype(np.int64), n - 2)
    a = u - i0
    i1 = i0 + 1
    lerp = lambda x: x[i0] + (x[i1] - x[i0]) * a[:, None]
    quat = slerp(qpos[i0, 3:7], qpos[i1, 3:7], a)
    out_qpos = np.concatenate([lerp(qpos[:, 0:3]), quat, lerp(qpos[:, 7:])], axis=1)
    return out_qpos, lerp(qvel)


def to_motion(clip: SourceClip, rate_hz: float = POLICY_RATE_HZ) -> Motion:
    """Velocities at the source rate, then resampling to ``rate_hz`` (default the 50 Hz policy rate)."""
    qvel = finite_difference_qvel(clip.qpos, clip.fps)
    qpos, qvel = resample(clip.qpos, qvel, clip.fps, rate_hz)
    return Motion(clip.name, rate_hz, qpos, qvel)
