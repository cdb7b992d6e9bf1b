"""AmpPPO on a toy VecEnv: optimizer separation, reward timing, routing, terminal states, dt footing."""

import copy

import pytest
import torch

from amp_toy_env import ToyEnv, toy_interface, toy_train_cfg
from sdamp.robot.gate import route_rec, v_hat
from sdamp.amp.runner import AmpRunner


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _runner(num_envs=16, seed=0, dt_scaled=False, **amp):
    torch.manual_seed(seed)
    env = ToyEnv(num_envs, max_episode_length=5, seed=seed)
    return AmpRunner(env, toy_train_cfg(**amp), toy_interface(env, task_reward_dt_scaled=dt_scaled))


def _rollout(r: AmpRunner):
    """One rollout like the runner's, recording what the env returned each step."""
    obs = r.env.get_observations()
    steps = []
    with torch.inference_mode():
        for _ in range(r.cfg["num_steps_per_env"]):
            s_t = obs["amp"].clone()
            v_cmd = r.env.commands[:, 0].clone()
            actions = r.alg.act(obs)
            values = r.alg.transition.values.clone()
            obs, rew, dones, extras = r.env.step(actions)
            steps.append(dict(s_t=s_t, v_cmd=v_cmd, values=values, rew=rew.clone(), dones=dones.clone(),
                              extras={k: (v.clone() if torch.is_tensor(v) else v) for k, v in extras.items()},
                              obs_amp=obs["amp"].clone()))
            r.alg.process_env_step(obs, rew, dones, extras)
        r.alg.compute_returns(obs)
    return steps


def test_ppo_optimizer_holds_no_discriminator_parameters():
    r = _runner()
    ppo_params = {id(p) for g in r.alg.optimizer.param_groups for p in g["params"]}
    disc_params = {id(p) for k in ("rec", "loco") for p in r.alg.disc[k].parameters()}
    assert ppo_params.isdisjoint(disc_params)
    assert ppo_params == {id(p) for p in list(r.alg.actor.parameters()) + list(r.alg.critic.parameters())}
    for k in ("rec", "loco"):
        own = {id(p) for g in r.alg.disc[k].optimizer.param_groups for p in g["params"]}
        assert own == {id(p) for p in r.alg.disc[k].trunk.parameters()}


def test_rewards_come_from_pre_update_discriminators():
    r = _runner()
    r.alg.train_mode()
    _rollout(r)  # iteration 0 (fills replay, normalizers)
    r.alg.update()
    _rollout(r)
    before = copy.deepcopy(r.alg.disc)
    k = r.alg.amp_step
    s, s2 = r.alg.amp_s[:k].clone(), r.alg.amp_s_next[:k].clone()
    vh, rec, stored = r.alg.amp_v_hat[:k].clone(), r.alg.amp_rec[:k].clone(), r.alg.amp_style[:k].clone()

    def recompute(disc):
        out = []
        for t in range(k):
            rr = disc["rec"].style_reward(s[t], s2[t])
            rl = disc["loco"].style_reward(s[t], s2[t], vh[t][:, None])
            out.append(torch.where(rec[t], rr, rl))
        return torch.stack(out)

    assert torch.allclose(recompute(before), stored, atol=1e-6)
    r.alg.update()
    after = recompute(r.alg.disc)
    assert not torch.allclose(after, stored, atol=1e-4)  # the update changed D; the stored rewards did not


def test_style_reward_added_before_time_out_bootstrap_and_routed_by_gate():
    r = _runner()
    steps = _rollout(r)
    st = r.alg.storage
    gamma = r.alg.gamma
    scale = r.alg.style_scale
    assert scale == pytest.approx(0.5)
    saw_timeout = False
    for t, d in enumerate(steps):
        rec = route_rec(d["s_t"][:, 2], 0.6)
        assert torch.equal(r.alg.amp_rec[t], rec)
        assert torch.allclose(r.alg.amp_v_hat[t], v_hat(d["v_cmd"], 3.0))
        s_next = r.alg.amp_s_next[t]
        r_rec = r.alg.disc["rec"].style_reward(d["s_t"], s_next)
        r_loco = r.alg.disc["loco"].style_reward(d["s_t"], s_next, v_hat(d["v_cmd"], 3.0)[:, None])
        style = torch.where(rec, r_rec, r_loco)
        assert torch.allclose(r.alg.amp_style[t], style, atol=1e-6)
        timeout = d["extras"]["time_outs"]
        saw_timeout |= bool(timeout.any())
        expected = d["rew"] + scale * style + gamma * d["values"].squeeze(-1) * timeout
        assert torch.allclose(st.rewards[t].squeeze(-1), expected, atol=1e-5)
    assert saw_timeout


def test_terminal_states_are_true_last_states():
    r = _runner()
    steps = _rollout(r)
    ended = 0
    for t, d in enumerate(steps):
        done = d["dones"] > 0
        s_next = r.alg.amp_s_next[t]
        assert torch.equal(s_next[~done], d["obs_amp"][~done])
        if done.any():
            ended += int(done.sum())
            assert torch.equal(s_next[done], d["extras"]["amp_terminal"][done])
            assert not torch.allclose(s_next[done], d["obs_amp"][done])  # not the next episode's first state
    assert ended > 0


def test_style_reward_follows_task_reward_dt_footing():
    assert _runner(dt_scaled=True).alg.style_scale == pytest.approx(0.5 * 0.02)
    assert _runner(dt_scaled=False, lambda_amp=0.25).alg.style_scale == pytest.approx(0.25)


def test_rank_without_recovery_samples_skips_d_rec_but_trains_d_loco():
    r = _runner(gate_threshold=10.0)  # |g_z + 1| <= 2 < 10: nothing is ever routed to rec
    r.alg.train_mode()
    w_rec = [p.clone() for p in r.alg.disc["rec"].parameters()]
    w_loco = [p.clone() for p in r.alg.disc["loco"].parameters()]
    _rollout(r)
    info = r.alg.update()
    assert info["rec/trained"] == 0.0 and info["loco/trained"] == 1.0
    assert all(torch.equal(a, b) for a, b in zip(w_rec, r.alg.disc["rec"].parameters()))
    assert not all(torch.equal(a, b) for a, b in zip(w_loco, r.alg.disc["loco"].parameters()))
    assert torch.isfinite(r.alg.disc["rec"].normalizer._std).all()


def test_construct_rejects_missing_amp_group():
    env = ToyEnv(4)
    iface = toy_interface(env)
    iface.obs_group = "nope"
    with pytest.raises(ValueError, match="nope"):
        AmpRunner(env, toy_train_cfg(), iface)


def test_discriminator_normalizers_are_fed_raw_features():
    r = _runner()
    r.alg.train_mode()
    _rollout(r)
    k = r.alg.amp_step
    s, rec = r.alg.amp_s[:k].flatten(0, 1).clone(), r.alg.amp_rec[:k].flatten(0, 1).clone()
    r.alg.update()
    b = r.alg.disc_batch_size
    for key, sel, expert_gz in (("loco", ~rec, -1.0), ("rec", rec, -torch.cos(torch.tensor(1.5)).item())):
        norm = r.alg.disc[key].normalizer
        n_new = int(sel.sum())
        assert int(norm.count) == n_new + b
        # Toy expert clips have a constant g_z (walk/run upright: -1; rec: -cos 1.5), so the raw mean is known.
        expected = (s[sel][:, 2].double().sum().item() + b * expert_gz) / (n_new + b)
        assert norm.mean[2].item() == pytest.approx(expected, abs=1e-5)


def test_discriminators_train_only_every_kth_iteration():
    r = _runner(disc_update_interval=3)
    r.alg.train_mode()
    trained, sizes = [], []
    for _ in range(6):
        _rollout(r)
        w = [p.clone() for p in r.alg.disc["loco"].parameters()]
        info = r.alg.update()
        changed = not all(torch.equal(a, b) for a, b in zip(w, r.alg.disc["loco"].parameters()))
        trained.append((info["loco/trained"], changed))
        sizes.append(r.alg.replay["loco"].size + r.alg.replay["rec"].size)
    assert trained == [(1.0, True), (0.0, False), (0.0, False), (1.0, True), (0.0, False), (0.0, False)]
    assert sizes == sorted(sizes) and sizes[2] > sizes[1] > sizes[0]  # the replay takes skipped rollouts too


def _ppo_runner(**alg):
    """A toy runner with PPO (``algorithm``) fields overridden."""
    cfg = toy_train_cfg()
    cfg["algorithm"].update(alg)
    torch.manual_seed(0)
    env = ToyEnv(16, max_episode_length=5, seed=0)
    return AmpRunner(env, cfg, toy_interface(env))


def _split_runner(critic_lr=3e-3, **alg):
    return _ppo_runner(critic_learning_rate=critic_lr, **alg)


def test_value_clip_keeps_rsl_rl_default_and_reaches_ppo():
    cfg = toy_train_cfg()
    assert cfg["algorithm"]["use_clipped_value_loss"] is True
    assert cfg["algorithm"]["critic_learning_rate"] is None
    assert _ppo_runner(use_clipped_value_loss=False).alg.use_clipped_value_loss is False


def test_critic_learning_rate_is_fixed_while_the_kl_schedule_moves_the_actor():
    # desired_kl tiny: every minibatch's KL exceeds 2x it, so the schedule divides the actor's rate.
    r = _split_runner(critic_lr=3e-3, learning_rate=1e-3, desired_kl=1e-9)
    opt = r.alg.optimizer
    assert {id(p) for g in opt.actor.param_groups for p in g["params"]} == {id(p) for p in r.alg.actor.parameters()}
    assert {id(p) for g in opt.critic.param_groups for p in g["params"]} == {id(p) for p in r.alg.critic.parameters()}
    critic_before = [p.detach().clone() for p in r.alg.critic.parameters()]
    _rollout(r)
    r.alg.update()
    updates = r.alg.num_learning_epochs * r.alg.num_mini_batches
    # The first minibatch sees the unchanged policy (KL exactly 0: no change), every later one divides.
    assert r.alg.learning_rate == pytest.approx(max(1e-5, 1e-3 / 1.5 ** (updates - 1)))
    assert opt.param_groups[0]["lr"] == r.alg.learning_rate
    assert opt.critic.param_groups[0]["lr"] == 3e-3
    assert any(not torch.equal(a, b) for a, b in zip(critic_before, r.alg.critic.parameters()))


def test_split_optimizer_state_round_trips_and_loads_a_single_adam_state():
    r = _split_runner()
    _rollout(r)
    r.alg.update()
    sd = r.alg.optimizer.state_dict()
    assert sd["param_groups"][0]["lr"] == r.alg.learning_rate   # what slim checkpoints read
    r2 = _split_runner(critic_lr=1e-4)
    r2.alg.optimizer.load_state_dict(sd)
    for a, b in ((r.alg.optimizer.actor, r2.alg.optimizer.actor), (r.alg.optimizer.critic, r2.alg.optimizer.critic)):
        for pa, pb in zip(a.param_groups[0]["params"], b.param_groups[0]["params"]):
            assert torch.equal(a.state[pa]["exp_avg"], b.state[pb]["exp_avg"])
    assert r2.alg.optimizer.critic.param_groups[0]["lr"] == 1e-4    # the configured rate wins
    # rsl-rl's single Adam over (actor, critic): the actor's moments carry over, in order.
    r3 = _ppo_runner()
    _rollout(r3)
    r3.alg.update()
    r4 = _split_runner()
    r4.alg.optimizer.load_state_dict(r3.alg.optimizer.state_dict())
    actor_params3 = list(r3.alg.actor.parameters())
    for p3, p4 in zip(actor_params3, r4.alg.optimizer.actor.param_groups[0]["params"]):
        assert torch.equal(r3.alg.optimizer.state[p3]["exp_avg"], r4.alg.optimizer.actor.state[p4]["exp_avg"])
    assert len(r4.alg.optimizer.critic.state) == 0


def test_critic_learning_rate_must_be_positive():
    with pytest.raises(ValueError, match="ppo.critic_learning_rate"):
        _split_runner(critic_lr=0.0)


def test_task_reward_scale_multiplies_the_task_reward_only():
    r = _runner(task_reward_scale=0.05)
    steps = _rollout(r)
    st = r.alg.storage
    for t, d in enumerate(steps):
        expected = 0.05 * d["rew"] + r.alg.style_scale * r.alg.amp_style[t] \
            + r.alg.gamma * d["values"].squeeze(-1) * d["extras"]["time_outs"]
        assert torch.allclose(st.rewards[t].squeeze(-1), expected, atol=1e-5)
    with pytest.raises(ValueError, match="task_reward_scale"):
        _runner(task_reward_scale=0.0)


def test_nan_discriminator_loss_stops_naming_the_discriminator():
    r = _runner()
    r.alg.train_mode()
    _rollout(r)
    with torch.no_grad():
        for p in r.alg.disc["loco"].trunk.parameters():
            p.fill_(float("nan"))
    with pytest.raises(RuntimeError, match="D_loco: discriminator loss is nan"):
        r.alg.update()


def test_a_discriminator_left_without_transitions_stops_the_run_naming_it():
    r = _runner(gate_threshold=10.0, max_untrained_updates=2)  # nothing ever reaches D_rec
    r.alg.train_mode()
    for _ in range(2):
        _rollout(r)
        r.alg.update()
    _rollout(r)
    with pytest.raises(RuntimeError, match="D_rec: no policy transition reached it for 3 update rounds"):
        r.alg.update()


def test_reset_discriminators_gives_fresh_weights_and_empty_replay():
    r = _runner()
    r.alg.train_mode()
    _rollout(r)
    r.alg.update()
    old = [p.clone() for p in r.alg.disc["loco"].parameters()]
    assert len(r.alg.replay["loco"]) > 0
    r.alg.reset_discriminators()
    assert len(r.alg.replay["loco"]) == 0 and len(r.alg.replay["rec"]) == 0
    assert int(r.alg.disc["loco"].normalizer.count) == 0
    assert not all(torch.equal(a, b) for a, b in zip(old, r.alg.disc["loco"].parameters()))


def _trunk_after_one_update(cap, confident: bool):
    r = _runner(disc_max_policy_accuracy=cap)
    r.alg.train_mode()
    if confident:  # every logit far below 0: each batch's policy accuracy is exactly 1
        with torch.no_grad():
            [m for m in r.alg.disc["loco"].trunk.modules() if isinstance(m, torch.nn.Linear)][-1].bias.fill_(-100.0)
    _rollout(r)
    before = [p.clone() for p in r.alg.disc["loco"].trunk.parameters()]
    info = r.alg.update()
    changed = any(not torch.equal(a, b) for a, b in zip(before, r.alg.disc["loco"].trunk.parameters()))
    return info, changed


def test_accuracy_cap_skips_the_step_of_a_discriminator_that_already_tells_the_policy_apart():
    info, changed = _trunk_after_one_update(0.9, confident=True)
    assert info["loco/acc_policy"] == 1.0 and info["loco/skipped_steps"] == 1.0 and not changed
    info, changed = _trunk_after_one_update(1.0, confident=True)  # accuracy 1 is not above a cap of 1
    assert info["loco/skipped_steps"] == 0.0 and changed
    info, changed = _trunk_after_one_update(None, confident=True)
    assert info["loco/skipped_steps"] == 0.0 and changed


def test_accuracy_cap_out_of_range_is_refused_naming_the_field():
    with pytest.raises(ValueError, match="amp.disc_max_policy_accuracy must be in"):
        _runner(disc_max_policy_accuracy=0.4)


def test_a_discriminator_frozen_by_the_cap_is_counted_and_named_in_a_notice(monkeypatch):
    import sdamp.amp.runner as runner_mod

    monkeypatch.setattr(runner_mod, "CAPPED_NOTICE_ROUNDS", 2)
    lines = []
    torch.manual_seed(0)
    env = ToyEnv(16, max_episode_length=5, seed=0)
    r = AmpRunner(env, toy_train_cfg(disc_max_policy_accuracy=0.6), toy_interface(env), printer=lines.append)
    with torch.no_grad():  # every logit far below 0: each batch's policy accuracy is 1, above the cap
        [m for m in r.alg.disc["loco"].trunk.modules() if isinstance(m, torch.nn.Linear)][-1].bias.fill_(-100.0)
    r.learn(4)
    assert [h["loss/loco/capped_rounds"] for h in r.history] == [1.0, 2.0, 3.0, 4.0]
    notices = [ln for ln in lines if ln.startswith("notice: D_loco")]
    assert len(notices) == 2 and "skipped every step of the last 2 discriminator updates" in notices[0]
    assert "the accuracy cap (0.6)" in notices[0] and "last 4" in notices[1]


def test_a_discriminator_step_taken_resets_the_capped_count():
    r = _runner(disc_max_policy_accuracy=1.0)  # accuracy is never above a cap of 1: every step is taken
    r.alg.train_mode()
    _rollout(r)
    info = r.alg.update()
    assert info["loco/capped_rounds"] == 0.0 and info["loco/skipped_steps"] == 0.0
