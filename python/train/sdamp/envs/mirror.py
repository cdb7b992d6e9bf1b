"""Left-right mirror of the G1 about its sagittal plane (the pelvis x-z plane): joint map, policy
observation, actions, and the function rsl-rl-lib's ``Symmetry`` extension calls for a mirror loss.

Mirroring reflects y -> -y. A polar vector (gravity, linear velocity) keeps x and z and negates
y; an axial one (angular velocity, a joint's rotation axis) keeps y and negates x and z. Each
joint maps to its partner (``left_`` <-> ``right_``, a waist joint to itself) with sign +1 when
the mirror of its axis is its partner's axis and -1 when it is the opposite one; the signs are
read from the compiled model at qpos0 (``joint_mirror``), never typed in. The gait clock's left
leg runs half a cycle ahead of the right, so a mirror shifts its phase by 1/2: (sin, cos) ->
(-sin, -cos).

Decision: without a symmetry term a policy can learn to turn one way only (one turned left at
+0.37 rad/s under a +1 rad/s command but +0.02 under -1, the evaluations in
policies/g1_unified/training_log.md); the paper has no symmetry term. The
mirror loss of Mittal et al. 2024 ("Symmetry Considerations for Learning Task Symmetric Robot
Policies"), which rsl-rl-lib ships, asks the actor's mean action on a mirrored observation to be
the mirror of its mean action, without changing the task or the data. Only the policy group is
mirrored: the critic never sees the mirrored copies under a mirror loss alone, so data
augmentation (which would feed them to the critic) is refused.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import torch

from sdamp.robot import g1

POLAR = np.array([1.0, -1.0, 1.0])
"""Mirror of a polar vector (x, y, z)."""
AXIAL = np.array([-1.0, 1.0, -1.0])
"""Mirror of an axial vector (x, y, z)."""


def partner_name(name: str) -> str:
    """The joint's mirror partner by name: ``left_`` <-> ``right_``, a middle joint is its own."""
    for a, b in (("left_", "right_"), ("right_", "left_")):
        if name.startswith(a):
            return b + name[len(a):]
    return name


def joint_mirror(model: mujoco.MjModel, names=g1.JOINT_NAMES, tol: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """(perm, sign), each (len(names),): the mirrored joint vector is ``sign * q[perm]``, in
    ``names`` order. Read from the joint axes of ``model`` at qpos0 (the robot straight, pelvis
    at the world origin unrotated). Raises ValueError naming the joint if a partner is missing or
    an axis is neither the mirror of its partner's nor its opposite."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    index = {n: i for i, n in enumerate(names)}
    perm = np.empty(len(names), dtype=np.int64)
    sign = np.empty(len(names))
    for i, n in enumerate(names):
        p = partner_name(n)
        if p not in index:
            raise ValueError(f"joint_mirror: {n}: no partner joint {p!r}")
        a = data.xaxis[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)] * AXIAL
        b = data.xaxis[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, p)]
        if np.allclose(a, b, atol=tol):
            sign[index[p]] = 1.0
        elif np.allclose(a, -b, atol=tol):
            sign[index[p]] = -1.0
        else:
            raise ValueError(f"joint_mirror: {n}: mirrored axis {a.round(6).tolist()} is not +-{p}'s axis {b.round(6).tolist()}")
        perm[index[p]] = i
    return perm, sign


@dataclass
class MirrorMaps:
    """Index and sign maps: mirrored = sign * x[perm], for one policy observation (all history
    frames) and for one action."""

    obs_perm: np.ndarray
    obs_sign: np.ndarray
    act_perm: np.ndarray
    act_sign: np.ndarray

    def obs(self, x):
        """Mirror observations (..., obs_dim): numpy or torch."""
        return _apply(x, self.obs_perm, self.obs_sign)

    def action(self, x):
        """Mirror actions (..., 29): numpy or torch."""
        return _apply(x, self.act_perm, self.act_sign)


def _apply(x, perm, sign):
    if isinstance(x, torch.Tensor):
        return x[..., torch.as_tensor(perm, device=x.device)] * torch.as_tensor(sign, dtype=x.dtype, device=x.device)
    return np.asarray(x)[..., perm] * sign


def mirror_maps(model: mujoco.MjModel, terms: list[dict], default_pos=g1.DEFAULT_JOINT_POS,
                action_scale=g1.ACTION_SCALE) -> MirrorMaps:
    """Maps for a frame-major observation of ``terms`` (bundle.json's ``observation.terms``:
    name, dim, scale, history_length) and for actions. Raises ValueError if a term has no mirror,
    or a per-element scale, the default pose or the action scale is not mirror-symmetric (then a
    mirrored observation would not be an observation of the mirrored robot)."""
    jp, js = joint_mirror(model)
    if not np.allclose(js * np.asarray(default_pos)[jp], default_pos, atol=1e-9):
        raise ValueError("mirror_maps: the default joint pose is not mirror-symmetric")
    if not np.allclose(np.asarray(action_scale)[jp], action_scale, atol=1e-12):
        raise ValueError("mirror_maps: the action scale is not mirror-symmetric")
    vec = {"base_ang_vel": (np.arange(3), AXIAL), "projected_gravity": (np.arange(3), POLAR),
           "velocity_commands": (np.arange(3), np.array([1.0, -1.0, -1.0])),  # vx, vy, wz
           "gait_phase": (np.arange(2), np.array([-1.0, -1.0]))}
    joints = ("joint_pos_rel", "joint_vel", "last_action")
    perm, sign, off = [], [], 0
    for t in terms:
        name, dim = t["name"], int(t["dim"])
        if name in vec:
            p, s = vec[name]
        elif name in joints:
            p, s = jp, js
        else:
            raise ValueError(f"mirror_maps: observation term {name!r} has no mirror")
        if len(p) != dim:
            raise ValueError(f"mirror_maps: observation term {name!r} has dim {dim}, its mirror {len(p)}")
        scale = np.broadcast_to(np.asarray(t.get("scale", 1.0), dtype=np.float64), (dim,))
        if not np.allclose(scale[p], scale):
            raise ValueError(f"mirror_maps: observation term {name!r}: scale {scale.tolist()} is not mirror-symmetric")
        perm.append(off + p)
        sign.append(s)
        off += dim
    frame_perm, frame_sign = np.concatenate(perm), np.concatenate(sign)
    hist = {int(t["history_length"]) for t in terms}
    if len(hist) != 1:
        raise ValueError(f"mirror_maps: frame-major history needs one history length, got {sorted(hist)}")
    n = hist.pop()
    obs_perm = np.concatenate([k * off + frame_perm for k in range(n)])
    return MirrorMaps(obs_perm, np.tile(frame_sign, n), jp, js)


def env_mirror_maps(env) -> MirrorMaps:
    """``mirror_maps`` of a ``G1Env`` (its compiled model and policy terms), built once per env."""
    maps = getattr(env, "_mirror_maps", None)
    if maps is None:
        maps = mirror_maps(env.model, env.obs_term_specs())
        env._mirror_maps = maps
    return maps


POLICY_GROUP = "policy"


def mirror_batch(env, obs=None, actions=None):
    """rsl-rl-lib's ``data_augmentation_func``: returns (obs, actions), each the input followed by
    its mirror along the batch dimension (None stays None). ``obs`` is a TensorDict; its policy
    group is mirrored, every other group is repeated unchanged (see the module docstring)."""
    maps = env_mirror_maps(env)
    out_obs = out_act = None
    if obs is not None:
        out_obs = torch.cat([obs, obs], dim=0)  # a copy: the mirrored half is written below
        n = obs.batch_size[0]
        out_obs[POLICY_GROUP][n:] = maps.obs(obs[POLICY_GROUP])
    if actions is not None:
        out_act = torch.cat([actions, maps.action(actions)], dim=0)
    return out_obs, out_act
