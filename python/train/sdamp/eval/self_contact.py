"""Where the robot touches itself, and how hard (tools/self_contact.py).

Both shipped policies hold their upper arms against the torso (README, "Where the shipped
policies stand": the highest walking load is a shoulder roll). A joint can only hold torque
without moving against something, and here the something is the torso: the model's arm capsules
collide with it (``assets/g1/g1_29dof.xml``, contype 16 against the torso's conaffinity 17). This
module measures those contacts: per pair of robot geoms, the normal force MuJoCo's constraint
solver applies, in a checkpoint's own training env (``sdamp.eval.probe.probe_env_cfg``: no noise,
pushes or curricula) at held commands.

The force is the contact's normal component from ``mujoco.mj_contactForce`` after ``mj_forward``
on the robot's full physics state, one sample per policy step. Contacts with the floor (a geom of
the world body) are not self-contacts and are left out.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ARM_GEOM_KEYS = ("shoulder", "upper_arm", "forearm", "wrist", "hand")
"""Substrings of the model's arm collision geoms' names (``left_shoulder_collision``,
``left_upper_arm_collision``, ...; the shoulder capsule collides with the floor only)."""


def is_arm_geom(name: str) -> bool:
    return any(k in name for k in ARM_GEOM_KEYS)


def self_contacts(model, data) -> dict[tuple[str, str], float]:
    """{(geom, geom) sorted by name: summed normal force (N)} of the contacts between two robot
    geoms in ``data`` (after ``mj_forward``); floor contacts are left out."""
    import mujoco

    out: dict[tuple[str, str], float] = {}
    f6 = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        if model.geom_bodyid[c.geom1] == 0 or model.geom_bodyid[c.geom2] == 0:
            continue
        mujoco.mj_contactForce(model, data, i, f6)
        names = tuple(sorted(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}" for g in (c.geom1, c.geom2)))
        out[names] = out.get(names, 0.0) + abs(float(f6[0]))
    return out


@dataclass
class SelfContact:
    """One command's self-contacts over the robots' samples after ``settle_s``."""

    cmd_vx: float
    samples: int
    arm_force_mean_n: float
    """Mean over samples of the summed normal force of every contact with an arm geom on one side."""
    arm_contact_share: float
    """Share of samples with any such contact."""
    pairs: dict[str, float] = field(default_factory=dict)
    """'geom / geom' -> mean normal force over all samples (0 where not in contact), largest first."""


def measure(run_dir: Path, ckpt: Path, commands: list[float], robots: int = 4, seconds: float = 6.0,
            settle_s: float = 1.5, seed: int = 0) -> list[SelfContact]:
    """Self-contacts of checkpoint ``ckpt`` of ``run_dir`` (a run dir or a policy folder) walking
    each forward command of ``commands`` (normal mode, m/s) for ``seconds``; samples of robots
    that ended (fell) that step are left out."""
    import mujoco
    import torch

    from sdamp.envs.g1_env import G1Env
    from sdamp.eval.probe import act, load_actor, probe_env_cfg

    tc, actor = load_actor(run_dir, ckpt)
    out = []
    for vx in commands:
        cfg = probe_env_cfg(tc, robots, seconds)
        cfg.sim.seed = int(seed)
        env = G1Env(cfg)
        env.commands_mgr.commands[:] = [vx, 0.0, 0.0]
        if hasattr(env.commands_mgr, "fast"):
            env.commands_mgr.fast[:] = False
        env._observe(np.arange(robots), first=True)
        obs = env.get_observations()
        model, data = env.model, mujoco.MjData(env.model)
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        if env.state.shape[1] != mujoco.mj_stateSize(model, spec):
            raise RuntimeError(f"env state has {env.state.shape[1]} values, MuJoCo's full physics state {mujoco.mj_stateSize(model, spec)}")
        totals, arm, samples = {}, [], 0
        for k in range(int(round(seconds / env.step_dt))):
            with torch.no_grad():
                actions = act(actor, obs)
            obs, _, dones, _ = env.step(actions)
            if k * env.step_dt < settle_s:
                continue
            for i in np.flatnonzero(dones.numpy() == 0):
                mujoco.mj_setState(model, data, env.state[i], spec)
                mujoco.mj_forward(model, data)
                pairs = self_contacts(model, data)
                for key, f in pairs.items():
                    totals[key] = totals.get(key, 0.0) + f
                arm.append(sum(f for key, f in pairs.items() if is_arm_geom(key[0]) != is_arm_geom(key[1])))
                samples += 1
        env.close()
        arm_f = np.asarray(arm)
        ranked = sorted(totals.items(), key=lambda kv: -kv[1])
        out.append(SelfContact(cmd_vx=float(vx), samples=samples,
                               arm_force_mean_n=float(arm_f.mean()) if samples else float("nan"),
                               arm_contact_share=float(np.mean(arm_f > 0)) if samples else float("nan"),
                               pairs={f"{a} / {b}": f / samples for (a, b), f in ranked}))
    return out
