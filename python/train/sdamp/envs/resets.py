"""Initial states: standing, reference-state initialization from the clips, and a cache of fallen
states made by dropping the robot from random orientations, or laying it down flat, and letting
it settle.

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

from sdamp.envs.sim import BatchedPhysics, Layout
from sdamp.envs.startpose import place_on_floor
from sdamp.motions.quat import projected_gravity, quat_mul
from sdamp.robot.gate import GATE_THRESHOLD, gate_signal

FALLEN_CACHE_VERSION = 2
"""2: the cache records its ``flat_fraction`` (version 1 had only random-orientation drops)."""

LYING_POSES = ("prone", "supine", "left", "right")
"""Flat lying poses of ``lying_quat``: chest down, back down, on the left or the right flank."""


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


def lying_quat(pose: np.ndarray, yaw: np.ndarray, tilt_noise_rad: float, rng: np.random.Generator) -> np.ndarray:
    """Orientations of a robot lying flat: ``pose`` indexes ``LYING_POSES`` (prone: +90 deg about
    y, the evaluation's ``startpose`` convention; supine: -90 deg; left / right flank: -90 / +90 deg
    about x), tilted by U(+-tilt_noise_rad) about world x and y and turned by ``yaw`` about world z.
    Shapes: (n,), (n,) -> (n, 4) (w, x, y, z)."""
    n = len(pose)
    base = np.empty((n, 4))
    base[pose == 0] = (np.sqrt(0.5), 0.0, np.sqrt(0.5), 0.0)
    base[pose == 1] = (np.sqrt(0.5), 0.0, -np.sqrt(0.5), 0.0)
    base[pose == 2] = (np.sqrt(0.5), -np.sqrt(0.5), 0.0, 0.0)
    base[pose == 3] = (np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0)
    ax, ay = (rng.uniform(-tilt_noise_rad, tilt_noise_rad, n) for _ in range(2))
    tilt_x = np.stack([np.cos(ax / 2), np.sin(ax / 2), np.zeros(n), np.zeros(n)], axis=-1)
    tilt_y = np.stack([np.cos(ay / 2), np.zeros(n), np.sin(ay / 2), np.zeros(n)], axis=-1)
    return quat_mul(yaw_quat(yaw), quat_mul(tilt_x, quat_mul(tilt_y, base)))


def _drop(model: mujoco.MjModel, layout: Layout, qpos: np.ndarray, settle_s: float,
          nthread: int) -> tuple[np.ndarray, np.ndarray]:
    """Let robots fall from ``qpos`` (n, nq) at rest with the PD holding their initial joints for
    ``settle_s``; returns the final (qpos, qvel)."""
    count = qpos.shape[0]
    joints = qpos[:, layout.qpos_adr]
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


def _start_states(model: mujoco.MjModel, layout: Layout, count: int, rng: np.random.Generator, flat: np.ndarray,
                  drop_height_m: float, joint_noise_rad: float, flat_joint_noise_rad: float,
                  flat_tilt_noise_rad: float, flat_clearance_m: float) -> np.ndarray:
    """Initial qpos (count, nq) of the drops: a random drop (``~flat``) from ``drop_height_m`` in a
    uniformly random orientation with the default pose plus U(+-joint_noise_rad); a flat one
    (``flat``) lying in one of ``LYING_POSES`` (uniform) with U(+-flat_joint_noise_rad), its
    lowest point ``flat_clearance_m`` above the floor."""
    qpos = np.tile(layout.stand_qpos, (count, 1))
    qpos[:, 2] = drop_height_m
    qpos[:, 3:7] = random_quat(count, rng)
    nf = int(flat.sum())
    qpos[flat, 3:7] = lying_quat(rng.integers(0, len(LYING_POSES), nf), rng.uniform(-np.pi, np.pi, nf),
                                 flat_tilt_noise_rad, rng)
    lo, hi = layout.joint_range[:, 0], layout.joint_range[:, 1]
    noise = np.where(flat[:, None], flat_joint_noise_rad, joint_noise_rad)
    qpos[:, layout.qpos_adr] = np.clip(qpos[:, layout.qpos_adr] + rng.uniform(-1.0, 1.0, (count, len(lo))) * noise, lo, hi)
    if nf:
        data = mujoco.MjData(model)
        for i in np.flatnonzero(flat):
            data.qpos[:] = qpos[i]
            data.qpos[2] = 0.0
            place_on_floor(model, data, flat_clearance_m)
            qpos[i, 2] = data.qpos[2]
    return qpos


FLAT_JOINT_NOISE_RAD = 0.1
"""Half-width of the uniform joint noise of the fallen cache's robots laid flat, rad."""
FLAT_TILT_NOISE_RAD = 0.2
"""Half-width of the uniform tilt noise of the robots laid flat, rad."""
FLAT_CLEARANCE_M = 0.02
"""Height of a flat robot above the floor after placement, m."""


def generate_fallen_states(model: mujoco.MjModel, layout: Layout, count: int, rng: np.random.Generator,
                           flat_fraction: float = 0.0, settle_s: float = 3.0, drop_height_m: float = 0.9,
                           joint_noise_rad: float = 0.4, flat_joint_noise_rad: float = FLAT_JOINT_NOISE_RAD,
                           flat_tilt_noise_rad: float = FLAT_TILT_NOISE_RAD, flat_clearance_m: float = FLAT_CLEARANCE_M,
                           nthread: int = 2,
                           min_gate: float = GATE_THRESHOLD, max_speed: float = 0.5) -> dict[str, np.ndarray]:
    """Fallen states at rest: ``round(flat_fraction x count)`` of them laid down flat (prone,
    supine or on a flank, uniformly; ``_start_states``), the others dropped from uniformly random
    orientations with a random pose. The PD holds each robot's initial joints for ``settle_s``;
    states that are fallen (|g_z + 1| > min_gate) and at rest (every |qvel| < max_speed) are kept,
    each kind until its count.

    Decision (``flat_fraction``, cache version 2): random drops settle mostly with limbs splayed
    and the trunk propped; a robot lying flat with its limbs near the default pose (laid down, or
    after a slow fall, and the evaluation's prone and supine starts) is rare among them, and a
    policy trained on random drops only got up from none of the evaluation's 100 flat prone
    starts: it pushed its trunk up until the pelvis stood upright on the floor, legs stretched back
    behind it, and stayed (docs/env.md).

    Returns a dict with qpos (count, nq), qvel (count, nv), gravity_b (count, 3), flat (count,)
    bool, and the number of prone (g_x > 0.5: chest down), supine (g_x < -0.5) and side
    (|g_y| > 0.5) states.
    """
    if not 0.0 <= flat_fraction <= 1.0:
        raise ValueError(f"generate_fallen_states: flat_fraction {flat_fraction} must be in [0, 1]")
    want = {True: int(round(flat_fraction * count))}
    want[False] = count - want[True]
    got = {True: ([], []), False: ([], [])}
    have = {True: 0, False: 0}
    for _ in range(20):
        need = {k: max(0, want[k] - have[k]) for k in (True, False)}
        if not any(need.values()):
            break
        flat = np.concatenate([np.ones(2 * need[True] + (8 if need[True] else 0), bool),
                               np.zeros(2 * need[False] + (8 if need[False] else 0), bool)])
        start = _start_states(model, layout, len(flat), rng, flat, drop_height_m, joint_noise_rad,
                              flat_joint_noise_rad, flat_tilt_noise_rad, flat_clearance_m)
        qpos, qvel = _drop(model, layout, start, settle_s, nthread)
        g = projected_gravity(qpos[:, 3:7])
        keep = (gate_signal(g[:, 2]) > min_gate) & (np.abs(qvel).max(axis=1) < max_speed) & np.isfinite(qpos).all(axis=1)
        for k in (True, False):
            m = keep & (flat == k)
            got[k][0].append(qpos[m])
            got[k][1].append(qvel[m])
            have[k] += int(m.sum())
    for k, name in ((True, "flat"), (False, "random")):
        if have[k] < want[k]:
            raise RuntimeError(f"generate_fallen_states: only {have[k]} of {want[k]} {name} drops ended fallen and at rest")
    qpos = np.concatenate([np.concatenate(got[k][0])[:want[k]] for k in (True, False)])
    qvel = np.concatenate([np.concatenate(got[k][1])[:want[k]] for k in (True, False)])
    flat = np.arange(count) < want[True]
    g = projected_gravity(qpos[:, 3:7])
    return {
        "qpos": qpos, "qvel": qvel, "gravity_b": g, "flat": flat,
        "prone": int(np.sum(g[:, 0] > 0.5)), "supine": int(np.sum(g[:, 0] < -0.5)),
        "side": int(np.sum(np.abs(g[:, 1]) > 0.5)),
    }


def save_fallen_states(path: str | Path, states: dict[str, np.ndarray], scene_digest: str) -> None:
    """Write the cache atomically (temp file, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    flat = np.asarray(states["flat"], bool)
    np.savez(tmp, version=np.array(FALLEN_CACHE_VERSION), scene_sha256=np.array(scene_digest),
             flat_fraction=np.array(flat.mean()), qpos=states["qpos"], qvel=states["qvel"],
             gravity_b=states["gravity_b"], flat=flat)
    os.replace(tmp, path)


def load_fallen_states(path: str | Path, scene_digest: str, nq: int, nv: int,
                       flat_fraction: float | None = None) -> dict[str, np.ndarray] | None:
    """The cache (qpos, qvel, flat), or None when it is missing, of another version, made from
    another scene, or, when ``flat_fraction`` is given, with another share of flat states (off by
    more than one state's share)."""
    path = Path(path)
    if not path.is_file():
        return None
    with np.load(path, allow_pickle=False) as z:
        if int(z["version"]) != FALLEN_CACHE_VERSION or str(z["scene_sha256"]) != scene_digest:
            return None
        n = max(1, z["qpos"].shape[0])
        if flat_fraction is not None and abs(float(z["flat_fraction"]) - flat_fraction) > 1.0 / n:
            return None
        if z["qpos"].shape[1:] != (nq,) or z["qvel"].shape[1:] != (nv,) or z["qpos"].shape[0] == 0:
            raise ValueError(f"{path}: qpos/qvel shapes {z['qpos'].shape}/{z['qvel'].shape} do not fit nq={nq}, nv={nv}")
        return {"qpos": z["qpos"].copy(), "qvel": z["qvel"].copy(), "flat": z["flat"].copy()}
