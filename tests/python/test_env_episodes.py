"""Episodes: standing and fallen resets, falls do not end episodes, time-outs, numerical failure,
and the true terminal AMP features of ended robots."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from env_helpers import small_cfg
from sdamp.envs import G1Env
from sdamp.envs.resets import LYING_POSES, load_fallen_states, lying_quat
from sdamp.motions.quat import projected_gravity


@pytest.fixture(scope="module")
def fallen_cache(tmp_path_factory):
    return str(tmp_path_factory.mktemp("fallen") / "fallen_states.npz")


def test_standing_reset_has_gravity_down():
    env = G1Env(small_cfg(8))
    m = env._measure(np.arange(8))
    g = m["gravity_b"]
    np.testing.assert_allclose(g[:, 2], -1.0, atol=1e-9)
    # the torso (head link) stands upright on an upright pelvis, tilted at most by the reset's
    # joint noise on the three waist joints (+-0.05 rad each)
    assert np.all(m["torso_up_z"] >= np.cos(3 * 0.05)) and np.all(m["torso_up_z"] <= 1.0)
    np.testing.assert_allclose(env.gate_signal.numpy(), 0.0, atol=1e-6)
    obs = env.get_observations()["policy"].numpy()
    np.testing.assert_allclose(obs[:, 3:6], np.tile([0, 0, -1.0], (8, 1)), atol=1e-6)
    env.close()


def test_fallen_reset_is_lying_and_cache_is_generated(fallen_cache):
    env = G1Env(small_cfg(8, standing=0.0, fallen=1.0, fallen_cache_path=fallen_cache))
    cache = load_fallen_states(fallen_cache, env.scene_digest, env.model.nq, env.model.nv)
    assert cache is not None and cache["qpos"].shape == (8, env.model.nq)
    g = env._measure(np.arange(8))["gravity_b"]
    assert np.all(np.abs(g[:, 2] + 1.0) > 0.6), g
    prone = g[:, 0] > 0.5  # chest down: the body x axis points at the floor
    assert np.all(np.abs(g[prone, 2]) < 0.5) and np.all(g[:, 2] > -0.4)
    assert np.all(env.fallen)
    # lying: the torso is nearer horizontal than vertical (|z . z| < cos 45 deg)
    assert np.all(np.abs(env._measure(np.arange(8))["torso_up_z"]) < np.sqrt(0.5))
    env.close()


def test_lying_poses_have_the_hand_derived_gravity_and_the_evaluation_convention():
    from sdamp.envs.startpose import axis_angle

    rng = np.random.default_rng(0)
    pose = np.repeat(np.arange(len(LYING_POSES)), 5)
    yaw = rng.uniform(-np.pi, np.pi, pose.size)
    g = projected_gravity(lying_quat(pose, yaw, 0.0, rng))
    # chest down: gravity along body +x; back down: -x; left flank down: +y; right flank: -y.
    # Yaw about world z never changes the projected gravity.
    want = {"prone": (1, 0, 0), "supine": (-1, 0, 0), "left": (0, 1, 0), "right": (0, -1, 0)}
    for i, name in enumerate(LYING_POSES):
        np.testing.assert_allclose(g[pose == i], np.tile(want[name], (5, 1)), atol=1e-12)
    # at yaw 0 prone and supine are the evaluation's start quaternions (sdamp.envs.startpose)
    q = lying_quat(np.array([0, 1]), np.zeros(2), 0.0, rng)
    np.testing.assert_allclose(q[0], axis_angle(0, 1, 0, 0.5 * np.pi), atol=1e-12)
    np.testing.assert_allclose(q[1], axis_angle(0, 1, 0, -0.5 * np.pi), atol=1e-12)
    # a tilt noise of 0.2 rad about world x and y moves gravity off the body axis by at most
    # the combined tilt, sqrt(2) x 0.2 rad
    g = projected_gravity(lying_quat(pose, yaw, 0.2, rng))
    assert np.all(np.abs(g).max(axis=1) >= np.cos(np.sqrt(2) * 0.2) - 1e-12)


def test_cache_lays_its_flat_share_flat_and_is_stale_with_another_share(fallen_cache):
    env = G1Env(small_cfg(2, standing=0.0, fallen=1.0, fallen_cache_path=fallen_cache))
    env._fallen_states()
    nq, nv = env.model.nq, env.model.nv
    cache = load_fallen_states(fallen_cache, env.scene_digest, nq, nv, flat_fraction=0.5)
    assert cache is not None
    flat = cache["flat"]
    assert flat.sum() == 4 and flat.size == 8  # round(0.5 x 8) of resets.fallen_cache_generate_count
    g = projected_gravity(cache["qpos"][:, 3:7])
    # laid flat (tilt noise 0.2 rad) and settled: gravity within 30 deg of the body's x or y axis
    # (chest, back or a flank on the floor); of 256 such states of tools/make_fallen_states.py the
    # farthest was 15 deg off (|g_x| or |g_y| >= 0.964)
    assert np.all(np.abs(g[flat, :2]).max(axis=1) > np.cos(np.radians(30))), g[flat]
    assert load_fallen_states(fallen_cache, env.scene_digest, nq, nv, flat_fraction=0.0) is None
    assert load_fallen_states(fallen_cache, env.scene_digest, nq, nv, flat_fraction=1.0) is None
    assert load_fallen_states(fallen_cache, env.scene_digest, nq, nv) is not None
    env.close()


def test_a_fall_does_not_end_the_episode(fallen_cache):
    cfg = small_cfg(4, standing=0.0, fallen=1.0, fallen_cache_path=fallen_cache)
    cfg.terminations.long_down_s = 2.0
    env = G1Env(cfg)
    steps_to_limit = int(round(2.0 / env.step_dt))
    for k in range(steps_to_limit - 1):
        _, _, done, extras = env.step(torch.zeros(4, 29))
        assert not done.any(), f"step {k}: a fallen robot ended its episode"
        assert env.fallen.all()
    assert (env.episode_length_buf == steps_to_limit - 1).all()
    _, _, done, extras = env.step(torch.zeros(4, 29))
    assert done.all() and extras["time_outs"].all(), "the long-down limit ends as a time-out"
    env.close()


def test_time_out_and_terminal_amp_features_are_the_true_last_state():
    cfg = small_cfg(3)
    a, b = G1Env(cfg), G1Env(cfg)
    for env in (a, b):
        env.step(torch.zeros(3, 29))
    a.episode_length_buf[1] = a.max_episode_length - 1
    act = 0.2 * torch.randn(3, 29, generator=torch.Generator().manual_seed(0))
    obs_a, _, done, extras = a.step(act)
    obs_b, _, done_b, _ = b.step(act)
    assert done.tolist() == [False, True, False] and extras["time_outs"].tolist() == [False, True, False]
    assert not done_b.any()
    assert extras["amp_terminal_ids"].tolist() == [1]
    # b did not reset: its current state is a's pre-reset state.
    assert torch.equal(extras["amp_terminal"][1], obs_b["amp"][1])
    assert torch.equal(extras["amp_terminal"][[0, 2]], obs_a["amp"][[0, 2]])
    assert not torch.allclose(obs_a["amp"][1], obs_b["amp"][1])
    assert a.episode_length_buf[1] == 0
    policy = obs_a["policy"][1].reshape(4, 96)
    assert all(torch.equal(policy[k], policy[-1]) for k in range(3)), "history refilled at reset"
    a.close()
    b.close()


def test_numerical_failure_ends_without_time_out():
    env = G1Env(small_cfg(2))
    env.state[0, env.layout.state_qvel.start + 10] = np.nan
    _, rew, done, extras = env.step(torch.zeros(2, 29))
    assert done.tolist() == [True, False] and not extras["time_outs"].any()
    assert rew[0] == 0.0 and torch.isfinite(env.get_observations()["policy"]).all()
    env.close()


def test_reference_state_init_uses_clip_frames():
    from sdamp.motions.dataset import RECOVERY_CLIP, RUN_CLIP, WALK_CLIP
    from sdamp.motions.library import MotionLibrary

    lib = MotionLibrary()
    cfg = small_cfg(24, standing=0.0)
    cfg.resets.rsi_locomotion_fraction = 0.5
    cfg.resets.rsi_recovery_fraction = 0.5
    env = G1Env(cfg, motion_library=lib)
    qpos = env.state[:, env.layout.state_qpos]
    joints = {c: lib[c].qpos[:, 7:] for c in (WALK_CLIP, RUN_CLIP, RECOVERY_CLIP)}
    found = {c: 0 for c in joints}
    for i in range(24):
        for c, j in joints.items():
            k = np.flatnonzero(np.all(j == qpos[i, 7:], axis=1))
            if len(k):
                found[c] += 1
                np.testing.assert_allclose(qpos[i, 2], lib[c].qpos[k[0], 2] + cfg.resets.clip_height_offset_m
                                           + env.clip_floor_lift(c)[k[0]])
                run = env.commands_mgr.commands[i, 0] > cfg.resets.rsi_run_above_mps
                assert c == RECOVERY_CLIP or (c == RUN_CLIP) == run
                break
        else:
            raise AssertionError(f"robot {i}: initial joints are not a clip frame")
    assert found[RECOVERY_CLIP] > 0 and found[WALK_CLIP] > 0
    for _ in range(10):
        obs, _, done, _ = env.step(torch.zeros(24, 29))
    assert torch.isfinite(obs["policy"]).all() and not done.any()
    env.close()


def test_clip_floor_lift_puts_every_frame_on_the_floor_not_in_it():
    """After the lift no collision geom is inside the floor (deepest floor contact >= 0), a frame
    that was clear is not moved, and a lifted frame just touches it (1 mm lower it is 1 mm in)."""
    import mujoco

    from sdamp.motions.dataset import RECOVERY_CLIP
    from sdamp.motions.library import MotionLibrary

    lib = MotionLibrary()
    env = G1Env(small_cfg(1), motion_library=lib)
    lift = env.clip_floor_lift(RECOVERY_CLIP)
    c, model = lib[RECOVERY_CLIP], env.model
    assert lift.shape == (c.num_frames,) and (lift >= 0).all()
    assert (lift > 0.005).mean() > 0.25  # the clip as retargeted: about half its frames in the floor
    data = mujoco.MjData(model)
    floor = model.geom_bodyid == 0

    def deepest(q):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)
        con = data.contact[:data.ncon]
        on = floor[con.geom1] | floor[con.geom2]
        return float(con.dist[on].min()) if on.any() else np.inf

    for f in np.random.default_rng(0).choice(c.num_frames, size=40, replace=False):
        before = deepest(c.qpos[f])
        q = c.qpos[f].copy()
        q[2] += lift[f]
        after = deepest(q)
        assert after >= -1e-6, (f, after)
        if before >= 0:
            assert lift[f] == 0.0
        else:  # just touching: 1 mm lower it is 1 mm in
            q[2] -= 0.001
            assert deepest(q) == pytest.approx(-0.001, abs=1e-6), (f, before)
    env.close()


def test_recovery_window_starts_only_near_a_get_up():
    """resets.rsi_recovery_window_s = 1: every recovery start is a fallen frame of the recovery clip
    from which the clip stands within 1 s (71 of its 8196 frames)."""
    from sdamp.motions.dataset import RECOVERY_CLIP
    from sdamp.motions.library import MotionLibrary

    lib = MotionLibrary()
    cfg = small_cfg(16, standing=0.0)
    cfg.resets.rsi_recovery_fraction, cfg.resets.rsi_recovery_window_s = 1.0, 1.0
    env = G1Env(cfg, motion_library=lib)
    fallen, to_stand = env.recovery_clip_to_stand()
    window = set(np.flatnonzero(fallen & (to_stand <= 1.0)).tolist())
    assert 0 < len(window) < 0.05 * lib[RECOVERY_CLIP].num_frames
    joints = lib[RECOVERY_CLIP].qpos[:, 7:]
    for i in range(16):
        k = np.flatnonzero(np.all(joints == env.state[i, env.layout.state_qpos][7:], axis=1))
        assert len(k) and window.intersection(k.tolist()), f"robot {i}: start is not a frame within 1 s of a get-up"
    env.close()
    cfg.resets.rsi_recovery_window_s = -1.0
    with pytest.raises(Exception, match="resets.rsi_recovery_window_s"):
        cfg.validate()


def test_self_penetrating_clip_frames_are_never_starts():
    """resets.rsi_max_self_penetration_m = 5 mm: no recovery start has two robot geoms more than
    5 mm into each other, though the clip has such frames within 2 s of a get-up; the measured
    overlap is MuJoCo's own deepest robot-robot contact of that frame."""
    import mujoco

    from sdamp.motions.dataset import RECOVERY_CLIP
    from sdamp.motions.library import MotionLibrary

    lib = MotionLibrary()
    cfg = small_cfg(32, standing=0.0)
    cfg.resets.rsi_recovery_fraction, cfg.resets.rsi_recovery_window_s = 1.0, 2.0
    cfg.resets.rsi_max_self_penetration_m = 0.005
    env = G1Env(cfg, motion_library=lib)
    pen = env.clip_self_penetration(RECOVERY_CLIP)
    fallen, to_stand = env.recovery_clip_to_stand()
    window = fallen & (to_stand <= 2.0)
    assert (pen[window] > 0.005).sum() >= 10  # the clip as retargeted overlaps in ~1 in 5 of them
    allowed = set(np.flatnonzero(window & (pen <= 0.005)).tolist())
    assert set(env._start_frames(RECOVERY_CLIP).tolist()) == allowed
    joints = lib[RECOVERY_CLIP].qpos[:, 7:]
    for i in range(32):
        k = np.flatnonzero(np.all(joints == env.state[i, env.layout.state_qpos][7:], axis=1))
        assert allowed.intersection(k.tolist()), f"robot {i}: start is not an allowed frame"
    # The overlap of the worst frame, by MuJoCo's collision pass on the bare clip pose.
    model, data = env.model, mujoco.MjData(env.model)
    f = int(np.argmax(pen))
    data.qpos[:] = lib[RECOVERY_CLIP].qpos[f]
    mujoco.mj_kinematics(model, data)
    mujoco.mj_collision(model, data)
    con = data.contact[:data.ncon]
    robot = (model.geom_bodyid[con.geom1] != 0) & (model.geom_bodyid[con.geom2] != 0)
    assert pen[f] == pytest.approx(-con.dist[robot].min(), abs=1e-12) and pen[f] > 0.02
    env.close()
    cfg.resets.rsi_max_self_penetration_m = 0.0
    with pytest.raises(Exception, match="resets.rsi_max_self_penetration_m"):
        cfg.validate()


def test_feet_air_time_bookkeeping_on_a_standing_robot():
    """Both feet on the ground: no air time accrues and the stepping reward pays nothing; a foot
    lifted (bookkeeping forced to 0.3 s in the air) pays min(0.3 + dt, 0.5) when it lands."""
    cfg = small_cfg(2)
    cfg.rewards.weights = {"feet_air_time": 1.0}
    cfg.commands.zero_fraction = 0.0
    cfg.commands.normal.vx = (0.5, 0.6)
    env = G1Env(cfg)
    _, rew, _, extras = env.step(torch.zeros(2, 29))
    assert (env.feet_air_time == 0.0).all() and float(rew.abs().max()) == 0.0
    env.feet_air_time[0, 0] = 0.3
    _, rew, _, _ = env.step(torch.zeros(2, 29))
    np.testing.assert_allclose(rew.numpy(), [0.3 + env.step_dt, 0.0], rtol=1e-6)
    assert env.feet_air_time[0, 0] == 0.0
    env.close()


def test_gait_double_support_on_a_standing_robot_follows_the_clocks_window():
    """Both feet on the ground through every substep: a walk command with the clock inside the
    both-stance window (phase 0.52 < 0.55 and 0.02 < 0.55) pays the full 1.0, with the clock at
    0.25 (the right foot should swing) 0.0."""
    cfg = small_cfg(2)
    cfg.observations.gait_clock = True
    cfg.rewards.weights = {"gait_double_support": 1.0}
    cfg.commands.zero_fraction = 0.0
    cfg.commands.normal.vx = (0.5, 0.6)
    env = G1Env(cfg)
    env.step(torch.zeros(2, 29))  # settle onto both feet
    step_adv = env.gait_phase(ahead=1) - env.gait_phase()
    env._gait_phase[:] = np.array([0.52, 0.25]) - step_adv
    _, rew, _, _ = env.step(torch.zeros(2, 29))
    np.testing.assert_allclose(env.gait_phase(), [0.52, 0.25], atol=1e-9)
    np.testing.assert_allclose(rew.numpy(), [1.0, 0.0], atol=1e-6)
    env.close()


def test_a_single_robot_env_steps_like_robot_0_of_a_batch():
    """One robot (N = 1, where out_state[:, -1] is already contiguous): the plant's clock moves one
    policy step (decimation x sim dt) per step, a robot standing at zero action never ends its
    episode in 0.5 s, and its states equal those of the same robot (seed, start) in a batch of two."""
    one, two = G1Env(small_cfg(1)), G1Env(small_cfg(2))
    two.state[:] = one.state[0]  # the same start (DR is off: the robots' models are the same)
    try:
        for k in range(25):
            t0 = one.state[0, 0]
            _, _, done1, _ = one.step(torch.zeros(1, one.num_actions))
            _, _, done2, _ = two.step(torch.zeros(2, two.num_actions))
            assert not done1.any() and not done2.any(), k
            assert one.state[0, 0] == pytest.approx(t0 + one.decimation * one.sim_dt, abs=1e-9)
            np.testing.assert_allclose(one.state[0], two.state[0], rtol=0, atol=1e-9)
    finally:
        one.close()
        two.close()
