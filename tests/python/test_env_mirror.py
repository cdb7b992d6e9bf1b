"""The left-right mirror (sdamp.envs.mirror): the joint map read from the model against the one
derived by hand, and the physics oracle: the env's observation of a mirrored robot is the mirror
of its observation; plus the rsl-rl mirror-loss plumbing."""
from __future__ import annotations

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from env_helpers import small_cfg
from sdamp.envs import G1Env
from sdamp.envs.mirror import AXIAL, POLAR, env_mirror_maps, joint_mirror, mirror_batch, mirror_maps
from sdamp.robot import g1


@pytest.fixture(scope="module")
def env():
    cfg = small_cfg(2)
    cfg.observations.gait_clock = True
    e = G1Env(cfg)
    yield e
    e.close()


def test_joint_map_is_the_hand_derived_one(env):
    """Every left joint maps to its right partner and back, the waist to itself; by the G1's axes
    (pitch about y, roll about x, yaw about z) a pitch joint keeps its sign and a roll or yaw joint
    flips it."""
    perm, sign = joint_mirror(env.model)
    names = g1.JOINT_NAMES
    for i, n in enumerate(names):
        src = names[perm[i]]
        want = n.replace("left_", "@").replace("right_", "left_").replace("@", "right_")
        assert src == want, (n, src)
        assert sign[i] == (-1.0 if ("roll" in n or "yaw" in n) else 1.0), n
    assert np.array_equal(perm[perm], np.arange(29)) and np.array_equal(sign * sign[perm], np.ones(29))


def _mirrored_state(env, qpos, qvel):
    perm, sign = joint_mirror(env.model)
    lay = env.layout
    q, v = qpos.copy(), qvel.copy()
    q[0:3] = qpos[0:3] * POLAR
    q[3:7] = qpos[3:7] * np.array([1.0, -1.0, 1.0, -1.0])  # R -> M R M: (w, x, y, z) -> (w, -x, y, -z)
    q[lay.qpos_adr] = sign * qpos[lay.qpos_adr][perm]
    v[0:3] = qvel[0:3] * POLAR
    v[3:6] = qvel[3:6] * AXIAL
    v[lay.dof_adr] = sign * qvel[lay.dof_adr][perm]
    return q, v


def test_observation_of_the_mirrored_robot_is_the_mirrored_observation(env):
    """Physics oracle: robot 1 is robot 0 reflected through the pelvis x-z plane (state, command,
    last action, gait clock half a cycle on); MuJoCo computes both observations, and robot 1's is
    robot 0's mirrored. Noise and IMU biases are off (small_cfg)."""
    maps = env_mirror_maps(env)
    rng = np.random.default_rng(4)
    lay = env.layout
    qpos = lay.stand_qpos.copy()
    qpos[0:3] = [0.3, 0.2, 0.8]
    qpos[3:7] = rng.normal(size=4)
    qpos[3:7] /= np.linalg.norm(qpos[3:7])
    qpos[lay.qpos_adr] = g1.DEFAULT_JOINT_POS + rng.uniform(-0.3, 0.3, 29)
    qvel = rng.uniform(-1.5, 1.5, env.model.nv)
    mq, mv = _mirrored_state(env, qpos, qvel)
    for i, (q, v) in enumerate(((qpos, qvel), (mq, mv))):
        env.state[i] = 0.0
        env.state[i, lay.state_qpos] = q
        env.state[i, lay.state_qvel] = v
    cmd = np.array([0.7, 0.25, -0.6])
    env.commands_mgr.commands[0] = cmd
    env.commands_mgr.commands[1] = cmd * np.array([1.0, -1.0, -1.0])
    act = rng.uniform(-1, 1, 29)
    env.actions[0] = torch.as_tensor(act, dtype=env.actions.dtype) if isinstance(env.actions, torch.Tensor) else act
    env.actions[1] = maps.action(env.actions[0:1])[0]
    env._gait_phase[:] = [0.15, 0.65]
    env._observe(np.arange(2), first=True)
    obs = env.get_observations()["policy"].numpy().astype(np.float64)
    assert obs.shape[1] == 392
    np.testing.assert_allclose(maps.obs(obs[0]), obs[1], atol=2e-5)
    assert np.abs(obs[0] - obs[1]).max() > 0.1  # the two robots do differ


def test_mirror_is_an_involution_and_refuses_what_it_cannot_mirror(env):
    maps = env_mirror_maps(env)
    x = np.random.default_rng(0).normal(size=(3, 392))
    np.testing.assert_array_equal(maps.obs(maps.obs(x)), x)
    a = torch.randn(5, 29)
    torch.testing.assert_close(maps.action(maps.action(a)), a)
    terms = env.obs_term_specs()
    with pytest.raises(ValueError, match="observation term 'height_scan' has no mirror"):
        mirror_maps(env.model, terms + [{"name": "height_scan", "dim": 4, "history_length": 4}])
    bad = [dict(t) for t in terms]
    bad[4]["scale"] = list(np.linspace(0.01, 0.05, 29))  # joint_vel: no longer left-right alike
    with pytest.raises(ValueError, match="'joint_vel': scale .* is not mirror-symmetric"):
        mirror_maps(env.model, bad)


def test_mirror_batch_appends_mirrored_policy_observations_and_actions(env):
    """rsl-rl's Symmetry calls this with a TensorDict mini-batch: the output is the batch then its
    mirror; the critic group is repeated as it is."""
    maps = env_mirror_maps(env)
    pol, cri = torch.randn(4, 392), torch.randn(4, 7)
    td = TensorDict({"policy": pol, "critic": cri}, batch_size=[4])
    out, none = mirror_batch(env, obs=td, actions=None)
    assert none is None and out.batch_size[0] == 8
    torch.testing.assert_close(out["policy"][:4], pol)
    torch.testing.assert_close(out["policy"][4:], maps.obs(pol))
    torch.testing.assert_close(out["critic"][4:], cri)
    a = torch.randn(4, 29)
    _, aa = mirror_batch(env, obs=None, actions=a)
    torch.testing.assert_close(aa, torch.cat([a, maps.action(a)]))


def test_rsl_rl_mirror_loss_is_the_hand_computed_gap(env):
    """rsl-rl-lib's Symmetry with sdamp's mirror function computes
    mean((actor(mirror(obs)) - mirror(actor(obs)))^2) over the policy observations."""
    from rsl_rl.extensions import Symmetry
    from rsl_rl.models import MLPModel

    obs = TensorDict({"policy": torch.randn(6, 392), "critic": torch.randn(6, 5)}, batch_size=[6])
    actor = MLPModel(obs, {"actor": ["policy"]}, "actor", 29, hidden_dims=[32], activation="elu",
                     distribution_cfg={"class_name": "GaussianDistribution", "init_std": 0.5, "std_type": "scalar"})
    sym = Symmetry(env, "sdamp.envs.mirror:mirror_batch", use_mirror_loss=True, mirror_loss_coeff=1.0)

    class Batch:
        observations = obs

    loss = sym.compute_loss(actor, Batch(), 6)
    maps = env_mirror_maps(env)
    with torch.no_grad():
        want = torch.mean((actor(TensorDict({"policy": maps.obs(obs["policy"])}, batch_size=[6]))
                           - maps.action(actor(obs))) ** 2)
    torch.testing.assert_close(loss.detach(), want)
    assert loss.requires_grad  # use_mirror_loss: it trains the actor
