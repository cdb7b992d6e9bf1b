"""Start poses of evaluation trials, identical to g1_sim's resets (cpp/sim/plant.cc) so both
backends start from the same state: ``stand`` (keyframe), ``prone`` / ``supine`` (default joints,
face down / up, lowest point 0.02 m above the floor), ``side`` (g1_sim's RESET_SIDE(seed): default
joints, rolled 90 deg about the pelvis x axis, on the right flank for an even seed and the left
for an odd one, 0.02 m above the floor), ``random`` (g1_sim's RESET_FALLEN(seed): the same
std::mt19937_64 draws, tilt 60..180 deg about a random horizontal axis, random yaw, joints
halfway to a uniform draw within their limits, 0.05 m above the floor). ``set_pose`` writes any
other pose (the evaluation's start-pose bank, ``sdamp.eval.posebank``).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from sdamp.robot import g1

_MASK64 = (1 << 64) - 1


class Mt19937_64:
    """std::mt19937_64 (C++11 [rand.predef]), so Python draws what g1_sim draws from a seed."""

    def __init__(self, seed: int = 5489):
        self.mt = [0] * 312
        self.mt[0] = seed & _MASK64
        for i in range(1, 312):
            self.mt[i] = (6364136223846793005 * (self.mt[i - 1] ^ (self.mt[i - 1] >> 62)) + i) & _MASK64
        self.idx = 312

    def _twist(self) -> None:
        mt = self.mt
        for i in range(312):
            x = (mt[i] & 0xFFFFFFFF80000000) | (mt[(i + 1) % 312] & 0x7FFFFFFF)
            xa = x >> 1
            if x & 1:
                xa ^= 0xB5026F5AA96619E9
            mt[i] = mt[(i + 156) % 312] ^ xa
        self.idx = 0

    def __call__(self) -> int:
        if self.idx >= 312:
            self._twist()
        y = self.mt[self.idx]
        self.idx += 1
        y ^= (y >> 29) & 0x5555555555555555
        y ^= (y << 17) & 0x71D67FFFEDA60000
        y ^= (y << 37) & 0xFFF7EEE000000000
        y ^= y >> 43
        return y & _MASK64

    def uniform01(self) -> float:
        """std::uniform_real_distribution<double>(0, 1) as libstdc++ computes it (one draw)."""
        r = float(self()) / 18446744073709551616.0
        return r if r < 1.0 else math.nextafter(1.0, 0.0)


def axis_angle(x: float, y: float, z: float, angle: float) -> np.ndarray:
    """Quaternion (w, x, y, z) of a rotation by ``angle`` (rad) about the unit axis (x, y, z)."""
    s = math.sin(0.5 * angle)
    return np.array([math.cos(0.5 * angle), x * s, y * s, z * s])


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b of (w, x, y, z) quaternions."""
    return np.array([a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
                     a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
                     a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
                     a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]])


def place_on_floor(model: mujoco.MjModel, data: mujoco.MjData, clearance_m: float) -> None:
    """Raises the free body until no robot-floor contact penetrates, then by clearance_m
    (g1_sim's PlaceOnFloor)."""
    for _ in range(50):
        mujoco.mj_forward(model, data)
        depth = 0.0
        for c in range(data.ncon):
            con = data.contact[c]
            if model.geom_bodyid[con.geom1] != 0 and model.geom_bodyid[con.geom2] != 0:
                continue
            depth = max(depth, -con.dist)
        if depth <= 1e-6:
            break
        data.qpos[2] += depth
    data.qpos[2] += clearance_m


def set_start_pose(model: mujoco.MjModel, data: mujoco.MjData, start: str, seed: int, key_stand: int) -> None:
    """Writes the start pose into ``data`` (qvel zero) and runs mj_forward.

    Args:
        start: stand, prone, supine, side or random.
        seed: g1_sim's RESET_FALLEN seed for ``random``; its RESET_SIDE seed for ``side`` (even:
            right flank, odd: left flank).
        key_stand: id of the ``stand`` keyframe.
    """
    mujoco.mj_resetDataKeyframe(model, data, key_stand)
    if start == "stand":
        mujoco.mj_forward(model, data)
        return
    clearance = 0.02
    if start == "prone":
        quat = axis_angle(0, 1, 0, 0.5 * math.pi)
    elif start == "supine":
        quat = axis_angle(0, 1, 0, -0.5 * math.pi)
    elif start == "side":
        quat = axis_angle(1, 0, 0, 0.5 * math.pi if seed % 2 == 0 else -0.5 * math.pi)
    elif start == "random":
        gen = Mt19937_64(seed)
        yaw = (2.0 * gen.uniform01() - 1.0) * math.pi
        axis = 2.0 * math.pi * gen.uniform01()
        tilt = math.pi / 3.0 + gen.uniform01() * (math.pi - math.pi / 3.0)
        quat = quat_mul(axis_angle(math.cos(axis), math.sin(axis), 0.0, tilt), axis_angle(0, 0, 1, yaw))
        for name in g1.JOINT_NAMES:
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            a = model.jnt_qposadr[j]
            q0 = data.qpos[a]
            lo, hi = (model.jnt_range[j] if model.jnt_limited[j] else (q0 - 0.5, q0 + 0.5))
            target = lo + gen.uniform01() * (hi - lo)
            data.qpos[a] = min(max(q0 + 0.5 * (target - q0), lo), hi)
        clearance = 0.05
    else:
        raise ValueError(f"unknown start pose {start!r} (stand, prone, supine, side, random)")
    data.qpos[3:7] = quat
    data.qpos[2] = 0.0
    place_on_floor(model, data, clearance)
    mujoco.mj_forward(model, data)


def penetration_m(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[float, float]:
    """The deepest penetration among ``data``'s current contacts (call after mj_forward), m, >= 0:
    (robot-floor, robot-robot). A floor contact is one with a geom of the world body (body 0), as
    in ``place_on_floor``; a robot-robot contact is one between two of the robot's own geoms."""
    floor = self_ = 0.0
    for c in range(data.ncon):
        con = data.contact[c]
        depth = max(0.0, -float(con.dist))
        if model.geom_bodyid[con.geom1] == 0 or model.geom_bodyid[con.geom2] == 0:
            floor = max(floor, depth)
        else:
            self_ = max(self_, depth)
    return floor, self_


def set_pose(model: mujoco.MjModel, data: mujoco.MjData, base_pos_w, base_quat_wxyz, joint_pos_motor_order) -> None:
    """Writes a start pose into ``data`` after mj_resetData (qvel, ctrl and time zero) and runs
    mj_forward.

    Args:
        base_pos_w: pelvis position, world frame, m. Shape: (3,).
        base_quat_wxyz: pelvis orientation, (w, x, y, z), world frame; normalized here. Shape: (4,).
        joint_pos_motor_order: hinge angles in ``g1.JOINT_NAMES`` order, rad, written by name and
            clamped into the model's joint ranges. Shape: (29,).

    Raises:
        ValueError naming the argument for a wrong shape, a non-finite value or a zero quaternion,
        or naming a joint the model lacks.
    """
    args = {"base_pos_w": (base_pos_w, 3), "base_quat_wxyz": (base_quat_wxyz, 4),
            "joint_pos_motor_order": (joint_pos_motor_order, g1.NUM_JOINTS)}
    values = {}
    for name, (value, n) in args.items():
        a = np.asarray(value, dtype=np.float64)
        if a.shape != (n,):
            raise ValueError(f"set_pose: {name} has shape {a.shape}, expected ({n},)")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"set_pose: {name} is not finite: {a.tolist()}")
        values[name] = a
    norm = float(np.linalg.norm(values["base_quat_wxyz"]))
    if norm < 1e-9:
        raise ValueError("set_pose: base_quat_wxyz is zero")
    mujoco.mj_resetData(model, data)
    data.qpos[0:3] = values["base_pos_w"]
    data.qpos[3:7] = values["base_quat_wxyz"] / norm
    for name, q in zip(g1.JOINT_NAMES, values["joint_pos_motor_order"]):
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j < 0:
            raise ValueError(f"set_pose: the model has no joint {name!r}")
        if model.jnt_limited[j]:
            q = min(max(q, model.jnt_range[j][0]), model.jnt_range[j][1])
        data.qpos[model.jnt_qposadr[j]] = q
    mujoco.mj_forward(model, data)
