"""Batched forward kinematics in numpy, for the few bodies the env needs (key bodies, head).

Why not ``mj_kinematics``: it works on one MjData, which would need a per-robot Python loop in
the step path; this computes all N robots at once, level by level of the kinematic tree, with
MuJoCo's own conventions (free joint: xpos = qpos[0:3], xquat = qpos[3:7]; hinge: rotation about
the joint axis through the joint anchor by q - qpos0). Checked against ``data.xpos``/``xmat``
in tests/python/test_env_physics.py.
"""

from __future__ import annotations

import mujoco
import numpy as np

from sdamp.motions.model import body_ids


def quat_to_mat(q_wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrices of unit quaternions (w, x, y, z); normalizes first. Shape: (..., 4) -> (..., 3, 3)."""
    q = q_wxyz / np.linalg.norm(q_wxyz, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


class BatchedFK:
    """World positions and orientations of chosen bodies for a batch of qpos.

    Args:
        model: compiled model whose tree has a free joint at the root and hinges elsewhere
            (at most one joint per body).
        bodies: names of the bodies to report (at least one).

    Raises:
        sdamp.motions.model.ModelError (a ValueError) naming a body the model lacks.
    """

    def __init__(self, model: mujoco.MjModel, bodies: tuple[str, ...]):
        if not bodies:
            raise ValueError("BatchedFK: no bodies to report")
        ids = [int(b) for b in body_ids(model, bodies)]
        needed = set()
        for b in ids:
            while b > 0:
                needed.add(b)
                b = model.body_parentid[b]
        order = sorted(needed)  # parents have smaller ids in MuJoCo
        slot = {b: i for i, b in enumerate(order)}
        depth = {}
        for b in order:
            p = model.body_parentid[b]
            depth[b] = 0 if p == 0 else depth[p] + 1
        self._root = None
        self._levels = []
        for d in range(max(depth.values()) + 1):
            lv = [b for b in order if depth[b] == d]
            if d == 0:
                if len(lv) != 1 or model.body_jntnum[lv[0]] != 1 or model.jnt_type[model.body_jntadr[lv[0]]] != mujoco.mjtJoint.mjJNT_FREE:
                    raise ValueError("BatchedFK needs one free-joint root body")
                self._root = (slot[lv[0]], model.jnt_qposadr[model.body_jntadr[lv[0]]])
                continue
            parent = np.array([slot[model.body_parentid[b]] for b in lv])
            pos = model.body_pos[lv].copy()
            rot = quat_to_mat(model.body_quat[lv])
            axis = np.zeros((len(lv), 3))
            anchor = np.zeros((len(lv), 3))
            qadr = np.zeros(len(lv), dtype=np.int64)
            q0 = np.zeros(len(lv))
            hinge = np.zeros(len(lv), dtype=bool)
            for k, b in enumerate(lv):
                if model.body_jntnum[b] == 0:
                    continue
                if model.body_jntnum[b] > 1 or model.jnt_type[model.body_jntadr[b]] != mujoco.mjtJoint.mjJNT_HINGE:
                    raise ValueError(f"body {b}: BatchedFK supports one hinge per body")
                j = model.body_jntadr[b]
                axis[k] = model.jnt_axis[j]
                anchor[k] = model.jnt_pos[j]
                qadr[k] = model.jnt_qposadr[j]
                q0[k] = model.qpos0[qadr[k]]
                hinge[k] = True
            kx = np.zeros((len(lv), 3, 3))
            kx[:, 0, 1], kx[:, 0, 2], kx[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
            kx[:, 1, 0], kx[:, 2, 0], kx[:, 2, 1] = axis[:, 2], -axis[:, 1], axis[:, 0]
            # local rotation R0 Rq(angle) = R0 + sin(angle) R0 K + (1 - cos(angle)) R0 K^2 (Rodrigues)
            self._levels.append(dict(
                slots=np.array([slot[b] for b in lv]), parent=parent, pos=pos,
                rot=rot, r0k=rot @ kx, r0k2=rot @ kx @ kx, anchor=anchor, r0a=np.einsum("lij,lj->li", rot, anchor),
                qadr=qadr, q0=q0, hinge=hinge,
            ))
        self._nslot = len(order)
        self._out = np.array([slot[b] for b in ids])

    def __call__(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Args: qpos (N, nq). Returns (pos_w (N, B, 3) m, rot_w (N, B, 3, 3)) of the bodies asked for."""
        n = qpos.shape[0]
        pos = np.empty((n, self._nslot, 3))
        rot = np.empty((n, self._nslot, 3, 3))
        r, adr = self._root
        pos[:, r] = qpos[:, adr:adr + 3]
        rot[:, r] = quat_to_mat(qpos[:, adr + 3:adr + 7])
        for lv in self._levels:
            rp = rot[:, lv["parent"]]
            ang = np.where(lv["hinge"], qpos[:, lv["qadr"]] - lv["q0"], 0.0)
            local = lv["rot"] + np.sin(ang)[..., None, None] * lv["r0k"] + (1.0 - np.cos(ang))[..., None, None] * lv["r0k2"]
            # the hinge turns the body about its anchor a: p = p_parent + R_parent (pos + R0 a - R0 Rq a)
            t = lv["pos"] + lv["r0a"] - np.einsum("nlij,lj->nli", local, lv["anchor"])
            pos[:, lv["slots"]] = pos[:, lv["parent"]] + np.einsum("nlij,nlj->nli", rp, t)
            rot[:, lv["slots"]] = rp @ local
        return pos[:, self._out], rot[:, self._out]
