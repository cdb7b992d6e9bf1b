"""The AMP interface of the real G1 env and motion library (what the algorithm reads from them)."""

import numpy as np
import pytest
import torch

from sdamp.amp.glue import build_env, motion_sample_fn
from sdamp.robot.gate import route_rec
from sdamp.config.train_cfg import smoke


@pytest.fixture(scope="module")
def env_and_iface():
    cfg = smoke()
    cfg.runner.num_envs = 4
    cfg.runner.threads = 1
    env, iface, _ = build_env(cfg)
    yield env, iface
    env.close()


def test_interface_reads_the_env(env_and_iface):
    env, iface = env_and_iface
    obs = env.get_observations()
    assert obs[iface.obs_group].shape == (4, iface.feature_dim)
    assert torch.equal(iface.forward_command(), env.commands[:, 0].float())
    # The gate read from the features is the env's own gate signal.
    assert torch.allclose((obs["amp"][:, iface.gravity_z_index] + 1).abs(), env.gate_signal.float(), atol=1e-6)
    assert iface.step_dt == pytest.approx(0.02) and iface.task_reward_dt_scaled is False
    obs2, _, dones, extras = env.step(torch.zeros(4, env.num_actions))
    assert torch.equal(iface.terminal_features(extras, dones)[~dones], obs2["amp"][~dones])


def test_expert_transitions_come_from_the_named_clips(env_and_iface):
    _, iface = env_and_iface
    g = torch.Generator().manual_seed(0)
    s, s_next, _ = iface.expert.rec(4000, g)
    assert s.shape == s_next.shape == (4000, iface.feature_dim)
    assert route_rec(s[:, iface.gravity_z_index], 0.6).float().mean() > 0.2  # the recovery clip lies down
    s, _, cond = iface.expert.loco(torch.zeros(2000), g)  # v_hat 0: walk only
    assert (s[:, iface.gravity_z_index] + 1).abs().max() < 0.13 + 1e-3  # walk1_subject1 max |g_z + 1| = 0.129
    assert torch.equal(cond, torch.zeros(2000, 1))


def test_motion_sample_fn_is_driven_by_the_torch_generator():
    class Lib:
        def sample_transitions(self, clip, n, rng):
            x = rng.standard_normal((n, 2)).astype(np.float32)
            return type("B", (), {"state": x, "next_state": x + 1})()

    fn = motion_sample_fn(Lib())
    a = fn("c", 5, torch.Generator().manual_seed(3))
    b = fn("c", 5, torch.Generator().manual_seed(3))
    c = fn("c", 5, torch.Generator().manual_seed(4))
    assert torch.equal(a[0], b[0]) and not torch.equal(a[0], c[0]) and torch.equal(a[1], a[0] + 1)


@pytest.mark.parametrize("std_type", ["scalar", "log"])
def test_set_action_std_sets_every_dimension_in_either_parameterisation(std_type):
    from tensordict import TensorDict
    from rsl_rl.models import MLPModel
    from sdamp.amp.glue import set_action_std

    obs = TensorDict({"policy": torch.zeros(2, 5)}, batch_size=[2])
    actor = MLPModel(obs, {"actor": ["policy"]}, "actor", 3, hidden_dims=[8],
                     distribution_cfg={"class_name": "GaussianDistribution", "init_std": 0.5, "std_type": std_type})
    set_action_std(actor, 0.3)
    actor(obs, stochastic_output=True)
    assert torch.allclose(actor.output_std, torch.full((2, 3), 0.3))
    with pytest.raises(ValueError, match="policy.init_noise_std"):
        set_action_std(actor, 0.0)


def test_expert_features_are_the_clips_lifted_out_of_the_floor_as_starts_are(env_and_iface):
    # The discriminators must judge robots and clips at the same height: the env raises every
    # reference-state start by clip_floor_lift, so the expert features are raised the same way.
    from sdamp.amp.glue import lifted_expert_features
    from sdamp.motions.features import FEATURE_LAYOUT, lift_features

    env, iface = env_and_iface
    lib = env._library()
    clips = (iface.expert.rec_clip, iface.expert.walk_clip, iface.expert.run_clip)
    lifted = lifted_expert_features(env, lib, clips)
    h = FEATURE_LAYOUT["base_height"].start
    for c in clips:
        lift = env.clip_floor_lift(c)
        np.testing.assert_allclose(lifted[c][:, h], lib[c].features[:, h] + lift, atol=1e-6)
        assert np.array_equal(lifted[c], lift_features(lib[c].features, lift, lib.rate_hz).astype(np.float32))
    # What the sampler hands the recovery discriminator is made of those rows only.
    s, s_next, _ = iface.expert.rec(100, torch.Generator().manual_seed(1))
    rows = torch.from_numpy(lifted[iface.expert.rec_clip])
    for a, b in zip(s, s_next):
        t = (rows == a).all(1).nonzero().squeeze(1)
        assert t.numel() >= 1 and torch.equal(b, rows[t[0] + 1])
    assert env.clip_floor_lift(iface.expert.rec_clip).max() > 0.05  # the recovery clip is lifted by cm


def test_expert_transitions_skip_self_overlapping_frames_when_asked(env_and_iface):
    # amp.expert_max_self_penetration_m: the discriminators see only transitions whose two frames
    # keep the robot's own geoms within the limit. Oracle: the frames come from the env's
    # per-frame overlap (G1Env.clip_self_penetration), and the drawn rows are those frames' rows.
    from sdamp.amp.glue import expert_transition_frames, lifted_expert_features, make_amp_interface
    from sdamp.config.train_cfg import AmpCfg

    env, iface = env_and_iface
    lib = env._library()
    clips = (iface.expert.rec_clip, iface.expert.walk_clip, iface.expert.run_clip)
    assert expert_transition_frames(env, lib, clips, None) is None
    limit = 0.005
    frames = expert_transition_frames(env, lib, clips, limit)
    walk = iface.expert.walk_clip
    pen = env.clip_self_penetration(walk)
    t = frames[walk]
    assert (pen[t] <= limit).all() and (pen[t + 1] <= limit).all()
    # Every allowed transition is kept: the complement has an overlapping frame.
    rest = np.setdiff1d(np.arange(lib[walk].num_frames - 1), t)
    assert ((pen[rest] > limit) | (pen[rest + 1] > limit)).all()
    assert 0.5 < t.size / (lib[walk].num_frames - 1) < 0.8  # 30 % of the walk clip's frames overlap
    # What the sampler hands D_loco at v_hat 0 (walk only) is made of those transitions only.
    cfg = AmpCfg(expert_max_self_penetration_m=limit)
    filtered = make_amp_interface(env, lib, cfg)
    rows = torch.from_numpy(lifted_expert_features(env, lib, clips)[walk])
    s, s_next, _ = filtered.expert.loco(torch.zeros(300), torch.Generator().manual_seed(3))
    allowed = set(t.tolist())
    for a, b in zip(s, s_next):
        hit = (rows == a).all(1).nonzero().squeeze(1).tolist()
        assert any(f in allowed and torch.equal(b, rows[f + 1]) for f in hit)
    for bad in (0.0, -1.0, "5mm", True):
        with pytest.raises(ValueError, match="amp.expert_max_self_penetration_m"):
            make_amp_interface(env, lib, AmpCfg(expert_max_self_penetration_m=bad))
    with pytest.raises(ValueError, match="leaves clip"):  # a limit no frame meets
        expert_transition_frames(env, lib, clips, -1.0)


def test_gate_consistent_expert_frames_route_like_the_policy(env_and_iface):
    # amp.expert_gate_consistent: D_rec is shown only recovery-clip transitions whose s_t the gate
    # routes to D_rec, D_loco only walk/run transitions it routes to D_loco. Oracle: the gate's own
    # route_rec on each kept frame, and every dropped frame routes the other way.
    from sdamp.amp.glue import gate_consistent_frames, make_amp_interface
    from sdamp.config.train_cfg import AmpCfg
    from sdamp.motions.features import GRAVITY_Z_INDEX

    env, iface = env_and_iface
    lib = env._library()
    cfg = AmpCfg(expert_gate_consistent=True)
    frames = gate_consistent_frames(lib, cfg, None)
    for clip, want in ((cfg.rec_clip, True), (cfg.walk_clip, False), (cfg.run_clip, False)):
        gz = torch.as_tensor(lib[clip].features[:, GRAVITY_Z_INDEX])
        routed = route_rec(gz, cfg.gate_threshold).numpy()
        assert (routed[frames[clip]] == want).all()
        rest = np.setdiff1d(np.arange(lib[clip].num_frames - 1), frames[clip])
        assert (routed[rest] != want).all()
    # The recovery clip keeps only its tilted part: 2343 of its 8195 transitions (it stands between falls).
    assert 0.2 < frames[cfg.rec_clip].size / (lib[cfg.rec_clip].num_frames - 1) < 0.9
    s, _, _ = make_amp_interface(env, lib, cfg).expert.rec(2000, torch.Generator().manual_seed(0))
    assert route_rec(s[:, GRAVITY_Z_INDEX], cfg.gate_threshold).all()
    # The global ablation's single discriminator takes every transition: nothing is dropped.
    every = gate_consistent_frames(lib, AmpCfg(expert_gate_consistent=True, discriminators="global"), None)
    assert every[cfg.rec_clip].size == lib[cfg.rec_clip].num_frames - 1


def test_held_out_frames_are_a_clip_tail_the_discriminators_never_see(env_and_iface):
    from sdamp.amp.glue import held_out_frames, without_held_out
    from sdamp.config.train_cfg import AmpCfg

    env, _ = env_and_iface
    lib = env._library()
    cfg = AmpCfg(expert_holdout_fraction=0.1)
    kept = without_held_out(lib, cfg, None)
    for clip in (cfg.rec_clip, cfg.walk_clip, cfg.run_clip):
        m = lib[clip].num_frames
        held = held_out_frames(lib, clip, 0.1)
        assert np.array_equal(held, np.arange(held[0], m - 1))  # one contiguous tail
        assert held.size == pytest.approx(0.1 * m, abs=2)
        # No kept transition touches a frame of a held-back transition.
        assert kept[clip].max() + 1 < held[0]
    assert without_held_out(lib, AmpCfg(), None) is None
    with pytest.raises(ValueError, match="expert_holdout_fraction"):
        without_held_out(lib, AmpCfg(expert_holdout_fraction=0.7), None)
