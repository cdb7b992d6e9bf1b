"""The standing start of an evaluation trial, for any bundle: the pose the plant is reset to
before STAND holds the bundle's ``joints.default_pos``.

For this project's bundles ``default_pos`` is the model's ``stand`` keyframe, and both backends
reset to the keyframe (g1_sim's RESET_STAND). A foreign bundle (e.g. unitree_rl_lab's velocity
policy) stands in another pose: starting it from our keyframe made STAND snap the joints to its
pose after the reset (a lurch of the base). For such a bundle the start is the keyframe's base
orientation and horizontal position with the bundle's default joint angles, lowered or raised
until the robot's lowest geom touches the floor, plus FLOOR_CLEARANCE_M (so that g1_sim's
RESET_POSE, which lifts only a pose that penetrates the floor, keeps it exactly).
"""

from __future__ import annotations

import mujoco
import numpy as np

from sdamp.envs.startpose import place_on_floor
from sdamp.robot import g1

FLOOR_CLEARANCE_M = 1e-3
"""Gap between the lowest geom and the floor at a foreign bundle's standing start, m."""
SAME_POSE_RAD = 1e-9
"""A bundle whose default_pos is within this of the keyframe's joints starts from the keyframe."""


def default_pos_motor_order(bundle: dict) -> np.ndarray:
    """The bundle's ``joints.default_pos`` in motor order (``g1.JOINT_NAMES``), rad. Shape: (29,)."""
    q = np.zeros(g1.NUM_JOINTS)
    q[np.asarray(bundle["motor_index"])] = np.asarray(bundle["joints"]["default_pos"], dtype=np.float64)
    return q


def keyframe_joint_pos(model: mujoco.MjModel) -> np.ndarray:
    """The ``stand`` keyframe's joint angles in motor order, rad. Shape: (29,)."""
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "stand")
    qpos = model.key_qpos[key]
    return np.array([qpos[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)]]
                     for n in g1.JOINT_NAMES])


def standing_start_pose(model: mujoco.MjModel, bundle: dict):
    """None when the bundle stands in the keyframe's pose (reset to the keyframe), else
    (base_pos_w (3,), base_quat_wxyz (4,), joint_pos in motor order (29,)) as the module
    docstring says. Joint angles outside the model's ranges are clamped (as set_pose does)."""
    q = default_pos_motor_order(bundle)
    if np.max(np.abs(q - keyframe_joint_pos(model))) <= SAME_POSE_RAD:
        return None
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "stand"))
    for name, v in zip(g1.JOINT_NAMES, q):
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if model.jnt_limited[j]:
            v = min(max(v, model.jnt_range[j][0]), model.jnt_range[j][1])
        data.qpos[model.jnt_qposadr[j]] = v
    data.qpos[2] -= 0.3  # into the floor; place_on_floor lifts it to the surface
    place_on_floor(model, data, FLOOR_CLEARANCE_M)
    joints = np.array([data.qpos[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)]]
                       for n in g1.JOINT_NAMES])
    return data.qpos[0:3].copy(), data.qpos[3:7].copy(), joints
