"""Initial states: standing, reference-state initialization from the clips, and a cache of fallen
states made by dropping the robot from random orientations and letting it settle.

The fallen-state cache is an npz (default ``motions/data/fallen_states.npz``, an ignored path)
written by ``tools/make_fallen_states.py`` and generated on demand by the env when missing or
made from a different scene file.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import mujoco
import numpy as np

from sdamp.amp.gate import GATE_THRESHOLD, gate_signal
from sdamp.envs.sim import BatchedPhysics, Layout
from sdamp.motions.quat import projected_gravity, quat_mul

FALLEN_CACHE_VERSION = 1


def yaw_quat(yaw: np.ndarray) -> np.ndarray:
    """Rotation about world z by ``yaw`` rad, (w, x, y, z). Shape: (n,) -> (n, 4)."""
    return np.stack([np.cos(yaw / 2), np.zeros_like(yaw), np.zeros_like(yaw), np.sin(yaw / 2)], axis=-1)


def random_quat(n: int, rng: np.random.Generator) -> np.ndarray:
    """Uniformly distributed unit quaternions (w, x, y, z). Shape: (n, 4)."""
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def rotate_heading(qpos: np.ndarray, qvel: np.ndarray, yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotate states about the world z axis through the origin by ``yaw``; qvel's linear part is in
    the world frame and rotates, the angular part is in the body frame and does not.
    Shapes: (n, nq), (n, nv), (n,) -> copies."""
    qpos, qvel = qpos.copy(), qvel.copy()
    q = yaw_quat(yaw)
    c, s = np.cos(yaw), np.sin(yaw)
    x, y = qpos[:, 0].copy(), qpos[:, 1].copy()
    qpos[:, 0], qpos[:, 1] = c * x - s * y, s * x + c * y
    qpos[:, 3:7] = quat_mul(q, qpos[:, 3:7])
    vx, vy = qvel[:, 0].copy(), qvel[:, 1].copy()
    qvel[:, 0], qvel[:, 1] = c * vx - s * vy, s * vx + c * vy
    return qpos, qvel


def scene_sha256(path: str | Path) -> str:
    """Digest of the scene file and the robot file next to it (the cache key)."""
    p = Path(path)
    h = hashlib.sha256(p.read_bytes())
    robot = p.with_name("g1_29dof.xml")
    if robot.is_file():
        h.update(robot.read_bytes())
    return h.hexdigest()


def _drop(model: mujoco.MjModel, layout: Layout, count: int, rng: np.random.Generator, settle_s: float,
          drop_height_m: float, joint_noise_rad: float, nthread: int) -> tuple[np.ndarray, np.ndarray]:
    qpos = np.tile(layout.stand_qpos, (count, 1))
    qpos[:, 2] = drop_height_m
    qpos[:, 3:7] = random_quat(count, rng)
    lo, hi = layout.joint_range[:, 0], layout.joint_range[:, 1]
    joints = np.clip(qpos[:, layout.qpos_adr] + rng.uniform(-joint_noise_rad, joint_noise_rad, (count, len(lo))), lo, hi)
    qpos[:, layout.qpos_adr] = joints
    state = np.zeros((count, layout.nstate))
    state[:, layout.state_qpos] = qpos
    chunk = 50
    ctrl = np.zeros((count, chunk, model.nu))
    ctrl[:, :, layout.actuator_ids] = joints[:, None, :]
    phys = BatchedPhysics(model, count, nthread)
    out_s = np.empty((count, chunk, layout.nstate))
    out_sd = np.empty((count, chunk, model.nsensordata))
    for _ in range(max(1, int(round(settle_s / model.opt.timestep / chunk)))):
        phys.step(state, ctrl, out_s, out_sd)
        state = np.ascontiguousarray(out_s[:, -1])
    phys.close()
    qpos = state[:, layout.state_qpos].copy()
    qpos[:, 3:7] /= np.linalg.norm(qpos[:, 3:7], axis=1, keepdims=True)
    return qpos, state[:, layout.state_qvel].copy()


def generate_fallen_states(model: mujoco.MjModel, layout: Layout, count: int, rng: np.random.Generator,
                           settle_s: float = 3.0, drop_height_m: float = 0.9, joint_noise_rad: float = 0.4,
                           nthread: int = 2, min_gate: float = GATE_THRESHOLD, max_speed: float = 0.5) -> dict[str, np.ndarray]:
    """Drop robots from uniformly random orientations with a random pose (default pose plus
    U(+-joint_noise_rad)) held by the PD, let them settle for ``settle_s``, and keep the states that
    are fallen (|g_z + 1| > min_gate) and at rest (every |qvel| < max_speed), until ``count``.

    Returns a dict with qpos (count, nq), qvel (count, nv), gravity_b (count, 3), and the number
    of prone (g_x > 0.5: chest down), supine (g_x < -0.5) and side (|g_y| > 0.5) states.
    """
    got_q, got_v, have = [], [], 0
    for _ in range(20):
        batch = max(8, 2 * (count - have))
        qpos, qvel = _drop(model, layout, batch, rng, settle_s, drop_height_m, joint_noise_rad, nthread)
        g = projected_gravity(qpos[:, 3:7])
        keep = (gate_signal(g[:, 2]) > min_gate) & (np.abs(qvel).max(axis=1) < max_speed) & np.isfinite(qpos).all(axis=1)
        got_q.append(qpos[keep])
        got_v.append(qvel[keep])
        have += int(keep.sum())
        if have >= count:
            break
    if have < count:
        raise RuntimeError(f"generate_fallen_states: only {have} of {count} drops ended fallen and at rest")
    qpos = np.concatenate(got_q)[:count]
    qvel = np.concatenate(got_v)[:count]
    g = projected_gravity(qpos[:, 3:7])
    return {
        "qpos": qpos, "qvel": qvel, "gravity_b": g,
        "prone": int(np.sum(g[:, 0] > 0.5)), "supine": int(np.sum(g[:, 0] < -0.5)),
        "side": int(np.sum(np.abs(g[:, 1]) > 0.5)),
    }


def save_fallen_states(path: str | Path, states: dict[str, np.ndarray], scene_digest: str) -> None:
    """Write the cache atomically (temp file, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(tmp, version=np.array(FALLEN_CACHE_VERSION), scene_sha256=np.array(scene_digest),
             qpos=states["qpos"], qvel=states["qvel"], gravity_b=states["gravity_b"])
    os.replace(tmp, path)


def load_fallen_states(path: str | Path, scene_digest: str, nq: int, nv: int) -> dict[str, np.ndarray] | None:
    """The cache, or None when it is missing, of another version, or made from another scene."""
    path = Path(path)
    if not path.is_file():
        return None
    with np.load(path, allow_pickle=False) as z:
        if int(z["version"]) != FALLEN_CACHE_VERSION or str(z["scene_sha256"]) != scene_digest:
            return None
        if z["qpos"].shape[1:] != (nq,) or z["qvel"].shape[1:] != (nv,) or z["qpos"].shape[0] == 0:
            raise ValueError(f"{path}: qpos/qvel shapes {z['qpos'].shape}/{z['qvel'].shape} do not fit nq={nq}, nv={nv}")
        return {"qpos": z["qpos"].copy(), "qvel": z["qvel"].copy()}
