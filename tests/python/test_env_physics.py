"""Physics of the env: batched FK against MuJoCo, action -> PD target mapping and the PD law of
the actuators, PD stability at the gains, latency, and determinism (same seed, same rollout)."""
from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch

from env_helpers import small_cfg
from sdamp.config.env_cfg import SimCfg
from sdamp.envs import G1Env
from sdamp.envs.kinematics import BatchedFK
from sdamp.envs.sim import load_training_model
from sdamp.motions.features import KEY_BODIES, key_body_pos_b
from sdamp.motions.model import load_model
from sdamp.robot import g1


@pytest.fixture(scope="module")
def model_layout():
    return load_training_model(SimCfg().scene_path)


def test_batched_fk_matches_mujoco(model_layout):
    model, lay = model_layout
    bodies = KEY_BODIES + (g1.HEAD_BODY, g1.TORSO_BODY)
    fk = BatchedFK(model, bodies)
    rng = np.random.default_rng(0)
    q = np.tile(lay.stand_qpos, (20, 1))
    q[:, :3] += rng.normal(size=(20, 3))
    q[:, 3:7] = rng.normal(size=(20, 4))
    q[:, 7:] += rng.uniform(-1, 1, (20, 29))
    pos, rot = fk(q)
    d = mujoco.MjData(model)
    ids = [model.body(b).id for b in bodies]
    for i in range(20):
        d.qpos[:] = q[i]
        mujoco.mj_kinematics(model, d)
        np.testing.assert_allclose(pos[i], d.xpos[ids], atol=1e-12)
        np.testing.assert_allclose(rot[i], d.xmat[ids].reshape(-1, 3, 3), atol=1e-12)


def test_action_maps_to_pd_target_and_pd_law(model_layout):
    env = G1Env(small_cfg(2))
    a = np.linspace(-1.0, 1.0, 29)[None].repeat(2, 0)
    env.step(torch.as_tensor(a, dtype=torch.float32))
    q_des = g1.DEFAULT_JOINT_POS + g1.ACTION_SCALE * a.astype(np.float32).astype(np.float64)
    np.testing.assert_allclose(env._ctrl[:, :, env.layout.actuator_ids], np.repeat(q_des[:, None], 4, 1), atol=1e-12)
    # The actuator force MuJoCo applies is tau = clip(kp (q_des - q) - kd dq, +-effort).
    model, lay = env.model, env.layout
    d = mujoco.MjData(model)
    rng = np.random.default_rng(1)
    d.qpos[:] = lay.stand_qpos
    d.qpos[7:] += rng.uniform(-0.5, 0.5, 29)
    d.qvel[:] = rng.uniform(-3, 3, model.nv)
    d.ctrl[lay.actuator_ids] = q_des[0]
    mujoco.mj_forward(model, d)
    target = np.clip(q_des[0], lay.joint_range[:, 0], lay.joint_range[:, 1])
    q, dq = d.qpos[lay.qpos_adr], d.qvel[lay.dof_adr]
    tau = np.clip(g1.KP * (target - q) - g1.KD * dq, -g1.EFFORT_LIMIT, g1.EFFORT_LIMIT)
    np.testing.assert_allclose(d.actuator_force[lay.actuator_ids], tau, atol=1e-9)
    assert np.any(np.abs(tau) == g1.EFFORT_LIMIT), "the test state should saturate some joints"
    env.close()


def test_latency_holds_previous_target_for_k_substeps():
    cfg = small_cfg(3)
    cfg.domain_rand.action_latency = True
    env = G1Env(cfg)
    env.latency_substeps[:] = [0, 2, 4]
    a1 = torch.full((3, 29), 0.5)
    env.step(torch.zeros(3, 29))
    env.step(a1)
    ctrl = env._ctrl[:, :, env.layout.actuator_ids]
    new = g1.DEFAULT_JOINT_POS + g1.ACTION_SCALE * 0.5
    old = g1.DEFAULT_JOINT_POS
    for i, k in enumerate([0, 2, 4]):
        for s in range(4):
            np.testing.assert_allclose(ctrl[i, s], old if s < k else new, atol=1e-12)
    env.close()


def test_pd_is_stable_at_the_gains(model_layout):
    """Explicit PD (Euler): x'' = -(kp x + kd x') / m per joint, m >= armature (the reflected rotor
    inertia bounds the joint-space inertia 1/(M^-1)_ii from below). The semi-implicit Euler update
    matrix [[1 - b, 1 - a], [-b, 1 - a]], a = h kd / m, b = h^2 kp / m, must have spectral radius < 1
    for every joint at the largest kp/kd scales of the domain randomization."""
    model, lay = model_layout
    dr = small_cfg().domain_rand
    h = SimCfg().sim_dt_s
    d = mujoco.MjData(model)
    d.qpos[:] = lay.stand_qpos
    mujoco.mj_forward(model, d)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, full, d.qM)
    m_eff = 1.0 / np.diag(np.linalg.inv(full))[lay.dof_adr]
    arm = model.dof_armature[lay.dof_adr]
    assert np.all(m_eff >= arm - 1e-12)
    for m in (arm, m_eff):
        for kps in dr.kp_scale_range:
            for kds in dr.kd_scale_range:
                a = h * g1.KD * kds / m
                b = h * h * g1.KP * kps / m
                for ai, bi in zip(a, b):
                    rho = np.abs(np.linalg.eigvals([[1 - bi, 1 - ai], [-bi, 1 - ai]])).max()
                    assert rho < 1.0, (ai, bi, rho)


def _rollout(seed: int, steps: int = 25, threads: int = 1):
    cfg = small_cfg(4, dr=True, noise=True, seed=seed)
    cfg.sim.num_threads = threads
    cfg.domain_rand.push_interval_s = (0.1, 0.2)
    env = G1Env(cfg)
    gen = torch.Generator().manual_seed(7)
    out = []
    for _ in range(steps):
        obs, rew, done, extras = env.step(0.5 * torch.randn(4, 29, generator=gen))
        out.append((obs["policy"].clone(), obs["critic"].clone(), obs["amp"].clone(), rew.clone()))
    env.close()
    return out


def test_same_seed_same_rollout():
    a, b, c = _rollout(3), _rollout(3, threads=2), _rollout(4)
    for x, y in zip(a, b):  # also: the thread count does not change a robot's trajectory
        for u, v in zip(x, y):
            assert torch.equal(u, v)
    assert not all(torch.equal(x[0], y[0]) for x, y in zip(a, c))


def test_amp_features_equal_motion_library_features():
    """The env's amp group = sdamp.motions.features.amp_features with key bodies from MuJoCo FK."""
    from sdamp.motions.features import amp_features

    env = G1Env(small_cfg(3))
    for _ in range(5):
        obs, *_ = env.step(torch.randn(3, 29) * 0.3)
    qpos = env.state[:, env.layout.state_qpos]
    qvel = env.state[:, env.layout.state_qvel]
    ref = amp_features(qpos, qvel, key_body_pos_b(load_model(), qpos))
    np.testing.assert_allclose(obs["amp"].numpy(), ref.astype(np.float32), atol=1e-5)
    env.close()


def test_domain_randomization_redrawn_per_episode_reaches_the_robots_models():
    # domain_rand.redraw_per_episode: a reset robot gets new friction, masses, COM, gains and motor
    # strength, in its own model copy (what the physics steps) and in env.params (what the critic
    # and the torque record read); robots that were not reset keep theirs.
    from sdamp.envs.g1_env import G1Env

    cfg = small_cfg(3, dr=True)
    cfg.domain_rand.redraw_per_episode = True
    env = G1Env(cfg)
    before = {k: getattr(env.params, k).copy() for k in ("friction", "kp", "effort", "base_mass_add_kg")}
    mass_before = [m.body_mass.copy() for m in env.physics._model_list]
    env._reset(np.array([1]))
    for k, old in before.items():
        new = getattr(env.params, k)
        assert not np.allclose(new[1], old[1]), k
        np.testing.assert_array_equal(np.delete(new, 1, axis=0), np.delete(old, 1, axis=0))
    m1 = env.physics._model_list[1]
    aids = env.layout.actuator_ids
    assert m1.geom_friction[0, 0] == env.params.friction[1]
    np.testing.assert_array_equal(m1.actuator_gainprm[aids, 0], env.params.kp[1])
    np.testing.assert_array_equal(m1.actuator_forcerange[aids, 1], env.params.effort[1])
    np.testing.assert_array_equal(env._kp[1, 0], env.params.kp[1])  # the env's PD view follows
    assert not np.allclose(m1.body_mass, mass_before[1])
    np.testing.assert_array_equal(env.physics._model_list[0].body_mass, mass_before[0])
    env.close()
    # Off (the default): a reset keeps the robot's parameters.
    cfg.domain_rand.redraw_per_episode = False
    env = G1Env(cfg)
    kp = env.params.kp.copy()
    env._reset(np.array([1]))
    np.testing.assert_array_equal(env.params.kp, kp)
    env.close()
