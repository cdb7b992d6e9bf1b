"""What the motion library reads from the compiled G1 MJCF: joint order, limits, key bodies.

The representation shared by clips and simulator is MuJoCo's own: ``qpos`` (36,) = free-joint
position (3, world, m) + orientation (4, w x y z) + the 29 hinge angles in MODEL order (rad);
``qvel`` (35,) = free-joint linear velocity (3, WORLD frame, m/s) + angular velocity (3, BODY
frame, rad/s) + the 29 hinge velocities (rad/s). Model order is read from the compiled model
(``jnt_qposadr``), never assumed equal to the dataset order.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

import sdamp
from sdamp.robot import g1

FREE_JOINT = "floating_base_joint"
MODEL_PATH = sdamp.ASSETS_DIR / "g1_29dof.xml"
NQ = 7 + g1.NUM_JOINTS
NV = 6 + g1.NUM_JOINTS


class ModelError(ValueError):
    """The MJCF does not have the layout the motion library needs (names the missing part)."""


@dataclass(frozen=True)
class ModelInfo:
    """Joint layout of the compiled robot model, in model (qpos) order.

    Attributes:
        path: the MJCF file it was compiled from.
        sha256: SHA-256 of that file (part of the feature-cache key).
        joint_names: the 29 hinge names in model order (the order of qpos[7:36] and qvel[6:35]).
        joint_range: (29, 2) lower/upper limits in rad, model order.
        base_body_id: id of the pelvis body (the free joint's body).
    """

    path: Path
    sha256: str
    joint_names: tuple[str, ...]
    joint_range: np.ndarray
    base_body_id: int

    def index_of(self, names) -> np.ndarray:
        """Model-order index of each joint name. Shape: (len(names),). Raises ModelError if absent."""
        pos = {n: i for i, n in enumerate(self.joint_names)}
        missing = [n for n in names if n not in pos]
        if missing:
            raise ModelError(f"{self.path}: joints {missing} are not in the model")
        return np.array([pos[n] for n in names], dtype=np.int64)


def load_model(path: str | Path | None = None) -> mujoco.MjModel:
    """Compile the G1 MJCF (default: the project's ``assets/g1/g1_29dof.xml``)."""
    path = Path(path) if path is not None else MODEL_PATH
    if not path.is_file():
        raise ModelError(f"{path}: robot MJCF not found (generate it with tools/make_g1_mjcf.py)")
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as e:
        raise ModelError(f"{path}: MuJoCo cannot compile it: {e}") from None


def model_info(model: mujoco.MjModel, path: str | Path | None = None) -> ModelInfo:
    """Read and check the layout: one free joint ``floating_base_joint`` at qpos[0:7]/qvel[0:6] on
    the body ``g1.BASE_BODY``, and 29 hinges, all of ``g1.JOINT_NAMES`` (any order)."""
    path = Path(path) if path is not None else MODEL_PATH
    where = str(path)
    if model.nq != NQ or model.nv != NV:
        raise ModelError(f"{where}: nq={model.nq}, nv={model.nv}; expected {NQ} and {NV} (free base + 29 hinges)")
    fid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, FREE_JOINT)
    if (fid < 0 or model.jnt_type[fid] != mujoco.mjtJoint.mjJNT_FREE
            or model.jnt_qposadr[fid] != 0 or model.jnt_dofadr[fid] != 0):
        raise ModelError(f"{where}: expected free joint {FREE_JOINT!r} at qpos[0:7], qvel[0:6]")
    base = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, g1.BASE_BODY)
    if base < 0 or model.jnt_bodyid[fid] != base:
        raise ModelError(f"{where}: free joint {FREE_JOINT!r} is not on body {g1.BASE_BODY!r}")
    hinges = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    hinges.sort(key=lambda j: model.jnt_qposadr[j])
    names = tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in hinges)
    if sorted(names) != sorted(g1.JOINT_NAMES):
        raise ModelError(f"{where}: hinge joints {sorted(set(names) ^ set(g1.JOINT_NAMES))} differ from g1.JOINT_NAMES")
    adr = np.array([model.jnt_qposadr[j] for j in hinges])
    dof = np.array([model.jnt_dofadr[j] for j in hinges])
    if not np.array_equal(adr, np.arange(7, NQ)) or not np.array_equal(dof, np.arange(6, NV)):
        raise ModelError(f"{where}: hinges do not fill qpos[7:36] / qvel[6:35] one dof each")
    rng = np.array([model.jnt_range[j] if model.jnt_limited[j] else (-np.inf, np.inf) for j in hinges],
                   dtype=np.float64)
    digest = hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else ""
    return ModelInfo(path=path, sha256=digest, joint_names=names, joint_range=rng, base_body_id=base)


def body_ids(model: mujoco.MjModel, names) -> np.ndarray:
    """Ids of bodies by name. Shape: (len(names),). Raises ModelError naming a missing body."""
    ids = []
    for n in names:
        i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n)
        if i < 0:
            raise ModelError(f"body {n!r} is not in the model")
        ids.append(i)
    return np.array(ids, dtype=np.int64)
