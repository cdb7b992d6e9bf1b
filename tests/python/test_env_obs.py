"""Policy observation of the env: the 96-d frame from a hand-built state, the frame-major history
(oldest first, filled at reset), projected gravity against MuJoCo's rotation, the term specs of
docs/bundle.md, and parity with the C++ ObservationBuilder when sdamp_cpp is built."""
from __future__ import annotations

import json
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch

from env_helpers import small_cfg
from sdamp.envs import G1Env
from sdamp.envs.observations import OBS_TERMS, LowState, ObservationBuilder
from sdamp.robot import g1

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def env():
    e = G1Env(small_cfg(3))
    yield e
    e.close()


def _set_state(env: G1Env, i: int, qpos: np.ndarray, qvel: np.ndarray) -> None:
    env.state[i] = 0.0
    env.state[i, env.layout.state_qpos] = qpos
    env.state[i, env.layout.state_qvel] = qvel


def test_frame_from_hand_built_state(env):
    rng = np.random.default_rng(1)
    qpos = env.layout.stand_qpos.copy()
    ang = 0.3
    qpos[3:7] = [np.cos(ang / 2), np.sin(ang / 2), 0.0, 0.0]  # roll by 0.3 rad about x
    qpos[7:] = g1.DEFAULT_JOINT_POS + rng.uniform(-0.2, 0.2, 29)
    qvel = rng.uniform(-1, 1, env.model.nv)
    for i in range(3):
        _set_state(env, i, qpos, qvel)
    env.commands_mgr.commands[:] = [0.5, -0.2, 0.8]
    env.actions[:] = np.linspace(-1, 1, 29)
    env._observe(np.arange(3), first=True)
    frame = env.get_observations()["policy"][0, -96:].double().numpy()
    expected = np.concatenate([
        0.25 * qvel[3:6],                                      # base_ang_vel (pelvis frame = IMU frame)
        [0.0, -np.sin(ang), -np.cos(ang)],                     # gravity after a roll of +0.3 about x
        [2.0 * 0.5, 2.0 * -0.2, 0.25 * 0.8],                   # velocity_commands
        qpos[7:] - g1.DEFAULT_JOINT_POS,                       # joint_pos_rel (model order = JOINT_NAMES)
        0.05 * qvel[6:],                                       # joint_vel
        np.linspace(-1, 1, 29),                                # last_action
    ])
    np.testing.assert_allclose(frame, expected, atol=1e-6)
    obs = env.get_observations()["policy"][0].numpy()
    assert obs.shape == (384,)
    for k in range(4):  # reset: every history slot holds the current frame
        np.testing.assert_array_equal(obs[96 * k:96 * (k + 1)], obs[-96:])


def test_history_is_frame_major_oldest_first():
    terms = small_cfg().observations.terms
    b = ObservationBuilder(terms, 4, 2)
    frames = [np.full((2, b.frame_dim), float(k)) for k in range(6)]
    out = b.push(frames[0], np.arange(2))
    np.testing.assert_array_equal(out[0], np.zeros(384))
    for k in range(1, 6):
        out = b.push(frames[k])
    # after frames 0..5 the history holds 2, 3, 4, 5, oldest first
    np.testing.assert_array_equal(out[1].reshape(4, 96)[:, 0], [2, 3, 4, 5])
    out = b.push(frames[5] + 1, np.array([1]))
    np.testing.assert_array_equal(out[1].reshape(4, 96)[:, 0], [6, 6, 6, 6])
    np.testing.assert_array_equal(out[0].reshape(4, 96)[:, 0], [3, 4, 5, 6])


def test_projected_gravity_matches_mujoco_rotation(env):
    rng = np.random.default_rng(2)
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    s = LowState(q, np.zeros((50, 3)), np.zeros((50, 29)), np.zeros((50, 29)), np.zeros((50, 3)), np.zeros((50, 29)))
    g = OBS_TERMS["projected_gravity"].fn(s)
    for i in range(50):
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, q[i])
        np.testing.assert_allclose(g[i], mat.reshape(3, 3).T @ [0.0, 0.0, -1.0], atol=1e-12)
    # and the env's own gravity of a simulated state equals data.xmat of the pelvis
    d = mujoco.MjData(env.model)
    qpos = env.layout.stand_qpos.copy()
    qpos[3:7] = q[0]
    d.qpos[:] = qpos
    mujoco.mj_kinematics(env.model, d)
    _set_state(env, 0, qpos, np.zeros(env.model.nv))
    m = env._measure(np.array([0]))
    pelvis = env.model.body(g1.BASE_BODY).id
    np.testing.assert_allclose(m["gravity_b"][0], d.xmat[pelvis].reshape(3, 3).T @ [0, 0, -1.0], atol=1e-12)


def test_term_specs_match_bundle_doc(env):
    doc = (ROOT / "docs" / "bundle.md").read_text().split("## Observation terms", 1)[1]
    doc_terms = [(n, int(d)) for n, d in re.findall(r"^\| `(\w+)` \| (\d+) \|", doc, flags=re.M)]
    assert len(doc_terms) == 7 and set(OBS_TERMS) == {n for n, _ in doc_terms}
    specs = env.obs_term_specs()  # the defaults: every term but the gait clock
    assert [(s["name"], s["dim"]) for s in specs] == doc_terms[:6] and doc_terms[6] == ("gait_phase", 2)
    assert sum(s["dim"] for s in specs) == 96
    assert all(s["history_length"] == 4 and len(s["scale"]) == s["dim"] for s in specs)
    info = env.bundle_info()
    assert info["observation"]["dim"] == 384
    assert info["timing"] == {"policy_dt_s": 0.02, "sim_dt_s": 0.005, "decimation": 4}
    assert info["commands"]["normal"]["vx"] == [-0.5, 1.0] and info["commands"]["fast"]["vx"] == [-1.5, 3.0]
    np.testing.assert_allclose(info["joints"]["kp"], g1.KP)
    json.dumps(info)


def _cpp_module():
    from sdamp.cmake_build import cpp_module

    try:
        return cpp_module()
    except ImportError:
        return None


def _cpp_parity(env, tmp_path, dim: int) -> float:
    """Worst |C++ - Python| over 6 frames of random states, commands and actions, with the env's
    gait clock advancing one step per frame under the previous frame's command, as in training."""
    cpp = _cpp_module()
    if cpp is None:
        pytest.skip("sdamp_cpp is not built (no $SDAMP_BUILD_DIR/cpp/python/sdamp_cpp*.so; default build/): "
                    "build the sdamp_cpp target to run the C++/Python observation parity")
    from sdamp.export import g1_bundle_spec, terms_from_env_cfg, write_bundle

    info = env.bundle_info()
    spec = g1_bundle_spec(name="parity", source="test", terms=terms_from_env_cfg(env.cfg.observations),
                          sim_dt_s=env.sim_dt, decimation=env.decimation,
                          commands_normal=info["commands"]["normal"], commands_fast=info["commands"]["fast"],
                          action_clip=env.cfg.sim.action_clip)
    assert [t.to_json() for t in spec.terms] == info["observation"]["terms"]
    write_bundle(tmp_path, spec, torch.nn.Linear(spec.obs_dim, 29), None, parity_samples=4)
    builder = cpp.ObservationBuilder(str(tmp_path))
    assert builder.dim == dim
    rng = np.random.default_rng(3)
    ids = np.array([0])
    worst = 0.0
    for k in range(6):
        qpos = env.layout.stand_qpos.copy()
        qpos[3:7] = rng.normal(size=4)
        qpos[3:7] /= np.linalg.norm(qpos[3:7])
        qpos[7:] += rng.uniform(-0.3, 0.3, 29)
        qvel = rng.uniform(-2, 2, env.model.nv)
        _set_state(env, 0, qpos, qvel)
        env._gait_phase = env.gait_phase(ahead=1) if k else np.zeros(env.num_envs)  # under the last command
        env.commands_mgr.commands[0] = rng.uniform(-1, 1, 3)
        env.actions[0] = rng.uniform(-1, 1, 29)
        if k == 0:
            env._observe(ids, first=True)
        else:
            env._observe(ids)
            env._push_history(np.array([], dtype=np.int64))
        py = env.get_observations()["policy"][0].numpy()
        s = env._low_state(env._measure(ids), ids, biased=False)
        if k == 0:
            builder.reset()
        cc = builder.build(s.joint_pos[0], s.joint_vel[0], s.imu_quat_wxyz[0], s.imu_gyro_b[0], s.commands[0], env.actions[0])
        worst = max(worst, float(np.abs(np.asarray(cc) - py).max()))
    return worst


def test_cpp_observation_builder_parity(env, tmp_path):
    worst = _cpp_parity(env, tmp_path, 384)
    print(f"C++ vs Python observation: max |diff| = {worst:.3g} over 6 frames")
    assert worst <= 1e-6, f"C++ and Python 384-vectors differ by {worst}"


@pytest.fixture(scope="module")
def clock_env():
    cfg = small_cfg(2)
    cfg.observations.gait_clock = True
    cfg.observations.gait_period_s = 0.7
    e = G1Env(cfg)
    yield e
    e.close()


@pytest.fixture(scope="module")
def fast_clock_env():
    cfg = small_cfg(2)
    cfg.observations.gait_clock = True
    cfg.observations.gait_period_s = 0.7
    cfg.observations.gait_period_fast_s = 0.5
    cfg.observations.gait_period_speeds_mps = (0.3, 1.2)  # the parity's U(-1, 1) commands cross the ramp
    e = G1Env(cfg)
    yield e
    e.close()


def test_cpp_observation_builder_parity_with_a_speed_dependent_clock(fast_clock_env, tmp_path):
    worst = _cpp_parity(fast_clock_env, tmp_path, 392)
    print(f"C++ vs Python observation with a speed-dependent clock: max |diff| = {worst:.3g} over 6 frames")
    assert worst <= 1e-6, f"C++ and Python 392-vectors differ by {worst}"


def test_speed_dependent_clock_runs_faster_under_a_fast_command(fast_clock_env):
    """Hand-derived: at |v_cmd| = 0.75 m/s, halfway up the (0.3, 1.2) m/s ramp, the period is
    (0.7 + 0.5) / 2 = 0.6 s; at 2 m/s it is 0.5 s; at rest 0.7 s. The phase integrates: 5 steps
    at 0.6 s then 5 at 0.5 s reach 5 x 0.02 / 0.6 + 5 x 0.02 / 0.5. The bundle term carries the
    schedule."""
    env = fast_clock_env
    spec = env.obs_term_specs()[-1]
    assert spec["period_fast_s"] == 0.5 and spec["period_speeds_mps"] == [0.3, 1.2] and spec["period_s"] == 0.7
    env._reset(np.arange(2))
    env._observe(np.arange(2), first=True)
    env.commands_mgr.commands[:] = [[0.75, 0.0, 0.0], [0.0, 0.0, 0.5]]  # robot 1: turning in place, rest period
    for _ in range(5):
        env.step(torch.zeros(2, 29))
    env.commands_mgr.commands[0] = [0.0, -2.0, 0.0]
    for _ in range(5):
        env.step(torch.zeros(2, 29))
    want = [5 * 0.02 / 0.6 + 5 * 0.02 / 0.5, 10 * 0.02 / 0.7]
    np.testing.assert_allclose(env.gait_phase(), want, atol=1e-12)


def test_gait_clock_term(clock_env):
    """The frame ends with sin, cos of 2 pi k dt / period at episode step k; the bundle spec
    carries the period; a reset restarts the clock at phase 0 (sin 0, cos 1)."""
    env = clock_env
    spec = env.obs_term_specs()[-1]
    assert spec == {"name": "gait_phase", "dim": 2, "scale": [1.0, 1.0], "clip": None, "history_length": 4,
                    "period_s": 0.7}
    assert env.get_observations()["policy"].shape == (2, 4 * 98)
    env._reset(np.arange(2))
    env._observe(np.arange(2), first=True)
    for _ in range(9):
        obs, *_ = env.step(torch.zeros(2, 29))
    k = env.episode_length_buf.numpy()
    assert (k == 9).all()
    a = 2 * np.pi * 9 * 0.02 / 0.7
    np.testing.assert_allclose(obs["policy"][:, -2:].numpy(), [[np.sin(a), np.cos(a)]] * 2, atol=1e-6)
    a_old = 2 * np.pi * 6 * 0.02 / 0.7  # the oldest of the 4 frames: step 6
    np.testing.assert_allclose(obs["policy"][:, 96:98].numpy(), [[np.sin(a_old), np.cos(a_old)]] * 2, atol=1e-6)
    env._reset(np.array([1]))
    env._observe(np.array([1]))
    env._push_history(np.array([1]))
    np.testing.assert_allclose(env.get_observations()["policy"][1, -2:].numpy(), [0.0, 1.0], atol=1e-7)
    # the critic sees the clock too (its frame precedes the privileged terms)
    np.testing.assert_allclose(env.get_observations()["critic"][0, 96:98].numpy(), [np.sin(a), np.cos(a)], atol=1e-6)


def test_cpp_observation_builder_parity_with_gait_clock(clock_env, tmp_path):
    worst = _cpp_parity(clock_env, tmp_path, 392)
    print(f"C++ vs Python observation with the gait clock: max |diff| = {worst:.3g} over 6 frames")
    assert worst <= 1e-6, f"C++ and Python 392-vectors differ by {worst}"
