"""Discriminator (AMP) features: ONE definition for reference clips and the training env.

A state s_t is a vector of ``FEATURE_DIM`` numbers computed from MuJoCo's own state layout
(see ``sdamp.motions.model``) and the key bodies' positions from MuJoCo forward kinematics:

======================  ====  ==============================================================
name                    dim   meaning (frame, unit)
======================  ====  ==============================================================
base_height             1     pelvis z above the world origin (the floor), m
projected_gravity       3     R^T (0, 0, -1): unit gravity in the pelvis frame (upright: 0 0 -1)
base_lin_vel_b          3     pelvis linear velocity in the pelvis frame, m/s
base_ang_vel_b          3     pelvis angular velocity in the pelvis frame, rad/s
joint_pos               29    hinge angles in MODEL order, rad (absolute, not minus default)
joint_vel               29    hinge velocities in MODEL order, rad/s
key_body_pos_b          3K    ``KEY_BODIES`` origins minus pelvis origin, pelvis frame, m;
                              body-major (body 0 x y z, body 1 x y z, ...)
======================  ====  ==============================================================

Nothing depends on the heading or the horizontal position, so a clip and a robot that walk in
different directions give the same features. Lying and standing differ in base_height and
projected_gravity; the gate signal of the paper, |g_z + 1|, is ``gate_signal(features)``.
Clip features and env features agree exactly when the env passes its ``data.qpos``,
``data.qvel`` and ``key_body_pos_b_from_data(model, data)`` (tests/python/test_motions.py).
"""

from __future__ import annotations

import mujoco
import numpy as np

from sdamp.robot import gate as _gate
from sdamp.robot.gate import GATE_THRESHOLD
from sdamp.motions.model import body_ids
from sdamp.motions.quat import projected_gravity, quat_rotate_inverse
from sdamp.robot import g1

__all__ = [
    "KEY_BODIES", "FEATURE_LAYOUT", "FEATURE_DIM", "FEATURE_NAMES", "GRAVITY_Z_INDEX", "GATE_THRESHOLD",
    "amp_features", "feature_names", "gate_signal", "lift_features", "projected_gravity", "key_body_ids", "key_body_pos_b",
    "key_body_pos_b_from_data",
    "key_body_pos_b_from_xpos",
]

KEY_BODIES: tuple[str, ...] = (*g1.FEET_BODIES, *g1.HAND_BODIES)
"""Bodies whose pelvis-relative positions are features: the feet and the hands (wrist yaw links,
the last bodies of the arms). The head is not used: in the URDF it is fixed to the torso 4 cm
below the torso origin, so it adds nothing that the waist joints do not already say."""

_TERMS: tuple[tuple[str, int], ...] = (
    ("base_height", 1),
    ("projected_gravity", 3),
    ("base_lin_vel_b", 3),
    ("base_ang_vel_b", 3),
    ("joint_pos", g1.NUM_JOINTS),
    ("joint_vel", g1.NUM_JOINTS),
    ("key_body_pos_b", 3 * len(KEY_BODIES)),
)


def _layout() -> dict[str, slice]:
    out, start = {}, 0
    for name, dim in _TERMS:
        out[name] = slice(start, start + dim)
        start += dim
    return out


FEATURE_LAYOUT: dict[str, slice] = _layout()
"""Term name -> slice of the feature vector (in the order of the table above)."""
FEATURE_DIM: int = FEATURE_LAYOUT["key_body_pos_b"].stop
GRAVITY_Z_INDEX: int = FEATURE_LAYOUT["projected_gravity"].start + 2
"""Index of g_z in the feature vector: ``gate = |features[..., GRAVITY_Z_INDEX] + 1|``."""


def feature_names(joint_names) -> tuple[str, ...]:
    """Name of each feature column for a model whose hinges are ``joint_names`` (model order)."""
    names = ["base_height"]
    names += [f"projected_gravity_{a}" for a in "xyz"]
    names += [f"base_lin_vel_b_{a}" for a in "xyz"]
    names += [f"base_ang_vel_b_{a}" for a in "xyz"]
    names += [f"joint_pos:{j}" for j in joint_names]
    names += [f"joint_vel:{j}" for j in joint_names]
    names += [f"key_body_pos_b:{b}_{a}" for b in KEY_BODIES for a in "xyz"]
    return tuple(names)


FEATURE_NAMES = feature_names(g1.JOINT_NAMES)
"""Feature names for the project MJCF, whose hinges are in g1.JOINT_NAMES order (for another model
use ``feature_names(model_info(model).joint_names)``, as ``MotionLibrary.feature_names`` does)."""


def amp_features(qpos, qvel, key_body_pos_b):
    """Discriminator features of states (numpy arrays or torch tensors; float64 or float32).

    Args:
        qpos: (N, 36) MuJoCo qpos: pelvis position (world, m), quaternion w x y z, 29 hinges (model order).
        qvel: (N, 35) MuJoCo qvel: pelvis linear velocity (WORLD frame, m/s), angular velocity
            (BODY frame, rad/s), 29 hinge velocities (rad/s).
        key_body_pos_b: (N, K, 3) positions of ``KEY_BODIES`` relative to the pelvis, pelvis frame, m
            (``key_body_pos_b(...)`` or ``key_body_pos_b_from_data(...)``).

    Returns:
        (N, FEATURE_DIM) features laid out as ``FEATURE_LAYOUT``.
    """
    quat = qpos[..., 3:7]
    parts = [
        qpos[..., 2:3],
        projected_gravity(quat),
        quat_rotate_inverse(quat, qvel[..., 0:3]),
        qvel[..., 3:6],
        qpos[..., 7:],
        qvel[..., 6:],
        key_body_pos_b.reshape(*key_body_pos_b.shape[:-2], -1),
    ]
    if isinstance(qpos, np.ndarray):
        return np.concatenate(parts, axis=-1)
    import torch

    return torch.cat(parts, dim=-1)


def lift_features(features: np.ndarray, lift_m: np.ndarray, rate_hz: float) -> np.ndarray:
    """Features of a clip whose pelvis is raised by ``lift_m[t]`` at frame t, as ``amp_features``
    of the raised poses would give them: base_height + lift, and base_lin_vel_b + R^T (0, 0, l')
    = base_lin_vel_b - l' g_b, where l' is the lift's rate by central differences (one-sided at
    the ends, as ``sdamp.motions.resample`` differences the poses) and g_b the projected gravity.
    Everything else is pelvis-relative and does not move.

    Why: reference-state starts raise the clips out of the floor (``G1Env.clip_floor_lift``, up
    to 116 mm on the recovery clip), so the robots the discriminators judge are raised too; the
    expert features must be raised the same way, or D_rec separates the two on base_height alone.

    Shapes: features (M, FEATURE_DIM), lift_m (M,) -> (M, FEATURE_DIM), a new array.
    """
    features = np.asarray(features, dtype=np.float64)
    lift_m = np.asarray(lift_m, dtype=np.float64)
    if features.ndim != 2 or features.shape[1] != FEATURE_DIM:
        raise ValueError(f"features: expected (M, {FEATURE_DIM}), got {features.shape}")
    if lift_m.shape != (features.shape[0],):
        raise ValueError(f"lift_m: expected ({features.shape[0]},) for {features.shape[0]} frames, got {lift_m.shape}")
    if not rate_hz > 0:
        raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
    out = features.copy()
    out[:, FEATURE_LAYOUT["base_height"]] += lift_m[:, None]
    if lift_m.size > 1:
        rate = np.gradient(lift_m, 1.0 / rate_hz)
        out[:, FEATURE_LAYOUT["base_lin_vel_b"]] -= rate[:, None] * features[:, FEATURE_LAYOUT["projected_gravity"]]
    return out


def gate_signal(features):
    """The paper's gate signal |g_z + 1| of feature rows. Shape: (..., FEATURE_DIM) -> (...)."""
    return _gate.gate_signal(features[..., GRAVITY_Z_INDEX])


def key_body_pos_b_from_xpos(body_pos_w, base_pos_w, base_quat_wxyz):
    """Positions relative to the pelvis in the pelvis frame: R^T (p_body - p_pelvis).

    Shapes: body_pos_w (N, K, 3) world positions (m), base_pos_w (N, 3), base_quat_wxyz (N, 4)
    -> (N, K, 3). numpy or torch.
    """
    rel = body_pos_w - base_pos_w[..., None, :]
    q = base_quat_wxyz[..., None, :]
    shape = (*rel.shape[:-1], 4)
    q = np.broadcast_to(q, shape) if isinstance(rel, np.ndarray) else q.expand(*shape)
    return quat_rotate_inverse(q, rel)


def key_body_ids(model: mujoco.MjModel, bodies=KEY_BODIES) -> np.ndarray:
    """Body ids to pass to ``key_body_pos_b_from_data``: the pelvis first, then ``bodies``.

    Shape: (1 + K,). Look them up once at start-up, not every step.
    """
    return body_ids(model, (g1.BASE_BODY, *bodies))


def key_body_pos_b_from_data(model: mujoco.MjModel, data: mujoco.MjData, ids: np.ndarray | None = None):
    """Key body positions of one MjData whose kinematics are current (after mj_kinematics,
    mj_forward or mj_step), from ``data.xpos`` and the pelvis ``data.xquat``.

    Args:
        model, data: the simulator's model and data.
        ids: ``key_body_ids(model)`` (looked up when None).

    Returns: (K, 3) relative to the pelvis, pelvis frame, m. Add a leading axis for amp_features.
    """
    ids = key_body_ids(model) if ids is None else ids
    base, bodies = ids[0], ids[1:]
    return key_body_pos_b_from_xpos(data.xpos[bodies][None], data.xpos[base][None], data.xquat[base][None])[0]


def key_body_pos_b(model: mujoco.MjModel, qpos: np.ndarray, bodies=KEY_BODIES,
                   data: mujoco.MjData | None = None) -> np.ndarray:
    """Key body positions for a batch of poses by MuJoCo forward kinematics (mj_kinematics).

    Args:
        model: the compiled G1 model (``sdamp.motions.model.load_model()``).
        qpos: (N, 36) MuJoCo qpos rows (model order).
        bodies: body names, default ``KEY_BODIES``.
        data: scratch MjData (created if None); its state is overwritten.

    Returns:
        (N, K, 3) positions relative to the pelvis in the pelvis frame, m.
    """
    qpos = np.asarray(qpos, dtype=np.float64)
    data = mujoco.MjData(model) if data is None else data
    all_ids = key_body_ids(model, bodies)
    base, ids = all_ids[0], all_ids[1:]
    pos_w = np.empty((qpos.shape[0], len(ids), 3))
    base_pos = np.empty((qpos.shape[0], 3))
    base_quat = np.empty((qpos.shape[0], 4))
    for i in range(qpos.shape[0]):
        data.qpos[:] = qpos[i]
        mujoco.mj_kinematics(model, data)
        pos_w[i] = data.xpos[ids]
        base_pos[i] = data.xpos[base]
        base_quat[i] = data.xquat[base]
    return key_body_pos_b_from_xpos(pos_w, base_pos, base_quat)
