"""The training recipe's knobs: ``--set`` / env overrides, slim checkpoints, the global-discriminator
ablation mode, and the shipped policy's checkpoint."""

import dataclasses
import functools
import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from amp_toy_env import ToyEnv, tagged_clip_sampler, toy_interface, toy_train_cfg
from sdamp.amp.expert import ExpertSampler
from sdamp.amp.glue import apply_env_overrides
from sdamp.amp.runner import AmpRunner, latest_checkpoint
from sdamp.config.env_cfg import ConfigError, EnvCfg
from sdamp.config.train_cfg import from_dict, full, set_value, smoke, to_dict

ROOT = Path(__file__).resolve().parents[2]
RUN_PY = ROOT / "python" / "train" / "run.py"
SHIPPED = ROOT / "policies" / "g1_unified"

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_set_value_sets_nested_fields_and_collects_env_overrides():
    cfg = smoke()
    set_value(cfg, "amp.disc.gp_weight", 20.0)
    set_value(cfg, "runner.num_envs", 7)
    set_value(cfg, "policy.actor_hidden_dims", [16, 8])
    set_value(cfg, "env.terminations.long_down_s", 2.5)
    assert cfg.amp.disc.gp_weight == 20.0 and cfg.runner.num_envs == 7
    assert cfg.policy.actor_hidden_dims == (16, 8)
    assert cfg.env == {"terminations.long_down_s": 2.5}
    back = from_dict(json.loads(json.dumps(to_dict(cfg))))
    assert back == cfg


@pytest.mark.parametrize("key, named", [("amp.disc.nope", "amp.disc.nope"), ("bogus.x", "bogus"),
                                        ("amp.disc", "a section"), ("env", "after 'env.'")])
def test_set_value_rejects_unknown_keys_by_name(key, named):
    with pytest.raises(ValueError, match=named.replace(".", r"\.")):
        set_value(smoke(), key, 1)


def test_env_overrides_reach_the_env_config_and_unknown_ones_are_named():
    env_cfg = apply_env_overrides(EnvCfg(), {"terminations.long_down_s": 1.5, "commands.normal.vx": [-0.2, 0.4]})
    assert env_cfg.terminations.long_down_s == 1.5
    assert env_cfg.commands.normal.vx == (-0.2, 0.4)
    with pytest.raises(ConfigError, match=r"terminations\.long_dwn_s"):
        apply_env_overrides(EnvCfg(), {"terminations.long_dwn_s": 1.0})
    with pytest.raises(ValueError, match=r"train_cfg\.env"):
        from_dict({"env": [1, 2]})


def test_full_preset_carries_its_recipe_changes():
    cfg = full()
    env_cfg = apply_env_overrides(EnvCfg(), cfg.env).validate()
    assert env_cfg.fall_curriculum.enabled
    assert env_cfg.rewards.weights["feet_air_time"] == 5.0 and env_cfg.rewards.weights["track_lin_vel_xy"] == 2.0
    assert cfg.amp.disc_update_interval == 2 and cfg.runner.torch_threads == 2


def _make(run_dir, seed=0, **amp):
    torch.manual_seed(seed)
    env = ToyEnv(8, max_episode_length=5, seed=seed)
    return AmpRunner(env, toy_train_cfg(**amp), toy_interface(env), log_dir=run_dir, printer=lambda s: None)


def test_slim_checkpoint_holds_weights_and_counters_but_no_optimizer_or_replay(tmp_path):
    r = _make(tmp_path / "a")
    r.learn(2)
    slim_path = tmp_path / "a" / "checkpoints" / "slim_2.pt"
    full_path = tmp_path / "a" / "checkpoints" / "model_2.pt"
    slim = torch.load(slim_path, weights_only=False)
    assert slim["slim"] is True and slim["iter"] == 2 and slim["total_steps"] == r.total_steps
    assert "optimizer_state_dict" not in slim and "replay" not in slim
    assert set(slim["amp_state_dict"]) == {"disc", "generator", "num_amp_updates"}
    assert slim["learning_rate"] == r.alg.learning_rate
    assert slim_path.stat().st_size < full_path.stat().st_size


def test_resume_from_a_slim_checkpoint_restores_weights_and_normalizers_with_empty_replay(tmp_path):
    r = _make(tmp_path / "a")
    r.learn(2)
    (tmp_path / "a" / "checkpoints" / "model_2.pt").unlink()
    ckpt = latest_checkpoint(tmp_path / "a")
    assert ckpt.name == "slim_2.pt"
    r2 = _make(tmp_path / "b", seed=3)
    r2.load(ckpt)
    for name in ("actor", "critic"):
        a, b = getattr(r.alg, name).state_dict(), getattr(r2.alg, name).state_dict()
        assert all(torch.equal(a[k], b[k]) for k in a), name
    for d in ("rec", "loco"):
        a, b = r.alg.disc[d].state_dict(), r2.alg.disc[d].state_dict()
        assert all(torch.equal(a[k], b[k]) for k in a), d
        assert len(r2.alg.replay[d]) == 0
        assert r2.alg.disc[d].optimizer.state_dict()["state"] == {}
    assert r2.current_learning_iteration == 2 and r2.alg.learning_rate == r.alg.learning_rate
    assert r2.alg.num_amp_updates == r.alg.num_amp_updates
    r2.learn(1)  # and it trains on from there
    assert r2.current_learning_iteration == 3 and len(r2.alg.replay["loco"]) + len(r2.alg.replay["rec"]) > 0


def test_latest_checkpoint_takes_a_full_one_on_a_tie_and_a_newer_slim_one(tmp_path):
    d = tmp_path / "checkpoints"
    d.mkdir()
    for name in ("model_4.pt", "slim_4.pt", "model_2.pt"):
        (d / name).write_bytes(b"")
    assert latest_checkpoint(tmp_path).name == "model_4.pt"
    (d / "slim_6.pt").write_bytes(b"")
    assert latest_checkpoint(tmp_path).name == "slim_6.pt"


def test_pruning_keeps_the_newest_slim_checkpoints_too(tmp_path):
    r = _make(tmp_path / "k")
    r.cfg["keep_checkpoints"] = 2
    r.learn(6)  # saves at 2, 4, 6
    assert sorted(p.name for p in (tmp_path / "k" / "checkpoints").iterdir()) == [
        "model_4.pt", "model_6.pt", "slim_4.pt", "slim_6.pt"]


def test_global_mode_routes_every_transition_to_the_one_discriminator(tmp_path):
    r = _make(None, discriminators="global")
    r.learn(1)
    record = r.history[-1]
    assert record["gate_rec_fraction"] == 1.0
    assert record["loss/loco/trained"] == 0.0 and record["loss/rec/trained"] == 1.0
    gated = _make(None)
    gated.learn(1)
    assert gated.history[-1]["gate_rec_fraction"] < 1.0  # the toy env has loco states: the mode matters


def test_unknown_discriminator_mode_is_rejected():
    with pytest.raises(ValueError, match="amp.discriminators"):
        _make(None, discriminators="three")


def test_all_clips_draws_each_clip_a_third_of_the_time():
    calls = []
    sampler = ExpertSampler(functools.partial(tagged_clip_sampler, calls=calls), "rec", "walk", "run")
    g = torch.Generator().manual_seed(0)
    s, s_next, cond = sampler.all_clips(3000, g)
    assert cond is None and s.shape == s_next.shape and s.shape[0] == 3000
    assert torch.equal(s, s_next)  # every row's s and s' come from the same clip
    tags = s[:, 0]
    for tag in (0.0, 1.0, 2.0):
        share = float((tags == tag).float().mean())
        assert abs(share - 1 / 3) < 0.04, (tag, share)  # 4 sigma of a binomial share at n = 3000
    assert sorted(calls) == ["rec", "run", "walk"]


def _run_py(*args):
    return subprocess.run([sys.executable, str(RUN_PY), *args], capture_output=True, text=True, timeout=120, cwd=ROOT)


@pytest.mark.parametrize("args, message", [
    (["--set", "amp.disc.nope=1"], "amp.disc.nope"),
    (["--set", "no_equals_sign"], "not KEY=VALUE"),
    (["--set", "env=1"], "after 'env.'"),
])
def test_run_py_rejects_bad_set_arguments_by_name(args, message, tmp_path):
    out = _run_py("--preset", "smoke", "--out", str(tmp_path / "r"), *args)
    assert out.returncode == 2 and message in out.stderr, out.stderr


def test_run_py_resume_of_a_policy_folder_needs_out(tmp_path):
    folder = tmp_path / "policy"
    folder.mkdir()
    (folder / "train_cfg.json").write_text(json.dumps(to_dict(smoke())))
    out = _run_py("--resume", str(folder))
    assert out.returncode == 2 and "neither checkpoints/ nor checkpoint.pt" in out.stderr, out.stderr
    (folder / "checkpoint.pt").write_bytes(b"")
    out = _run_py("--resume", str(folder))
    assert out.returncode == 2 and "--out NEW_RUN_DIR" in out.stderr, out.stderr


COMMITTED_POLICIES = sorted(p for p in (ROOT / "policies").iterdir() if (p / "bundle.json").is_file())


@pytest.mark.parametrize("folder", COMMITTED_POLICIES, ids=lambda p: p.name)
def test_committed_checkpoint_is_slim_small_and_is_the_bundles_policy(folder):
    from sdamp.amp.glue import actor_from_checkpoint

    if not (folder / "checkpoint.pt").is_file():
        pytest.skip(f"no {folder.name}/checkpoint.pt")
    assert (folder / "checkpoint.pt").stat().st_size < 8 * 2**20
    ckpt = torch.load(folder / "checkpoint.pt", weights_only=False, map_location="cpu")
    assert ckpt["slim"] is True
    actor = actor_from_checkpoint(ckpt, from_dict(json.loads((folder / "train_cfg.json").read_text())))
    doc = json.loads((folder / "bundle.json").read_text())
    from tensordict import TensorDict

    obs = torch.tensor([doc["selftest"]["obs"]], dtype=torch.float32)
    with torch.no_grad():
        actions = actor(TensorDict({"policy": obs}, batch_size=[1]))
    assert torch.allclose(actions[0], torch.tensor(doc["selftest"]["actions"]), atol=1e-5)


def test_a_second_training_on_one_run_dir_is_refused(tmp_path):
    import fcntl
    import os

    run = tmp_path / "r"
    (run / "checkpoints").mkdir(parents=True)
    (run / "train_cfg.json").write_text(json.dumps(to_dict(smoke())))
    (run / "checkpoints" / "model_1.pt").write_bytes(b"")
    with open(run / "run.lock", "a+") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        held.write(f"{os.getpid()}\n")
        held.flush()
        out = _run_py("--resume", str(run))
    assert out.returncode == 2 and f"another run.py (pid {os.getpid()})" in out.stderr, out.stderr


def test_env_overrides_set_dict_entries_such_as_reward_weights():
    env_cfg = apply_env_overrides(EnvCfg(), {"rewards.weights.track_lin_vel_xy": 2.0, "rewards.weights.fallen": -1.0})
    assert env_cfg.rewards.weights["track_lin_vel_xy"] == 2.0 and env_cfg.rewards.weights["fallen"] == -1.0
    assert EnvCfg().rewards.weights["track_lin_vel_xy"] == 1.0  # the defaults are not touched
    with pytest.raises(ConfigError, match="a section"):
        apply_env_overrides(EnvCfg(), {"rewards.weights": 1.0})


@pytest.mark.parametrize("item, named", [
    ("env.rewards.weights.no_such_term=1.0", "no_such_term"),
    # train fields the learner checks (sdamp.config.train_cfg.check_amp_cfg): refused before the
    # run dir is written, not by a traceback after it (session 24 found this one that way)
    ("amp.task_reward_scale=0.0", "amp.task_reward_scale must be a number > 0, got 0.0"),
    ("amp.disc_max_policy_accuracy=0.3", "amp.disc_max_policy_accuracy must be in (0.5, 1] or None, got 0.3"),
    ('amp.discriminators="three"', "amp.discriminators must be one of"),
    ("amp.disc_update_interval=0", "amp.disc_update_interval must be an integer >= 1, got 0"),
])
def test_a_bad_override_is_refused_before_the_run_dir_is_touched(tmp_path, item, named):
    run = tmp_path / "r"
    (run / "checkpoints").mkdir(parents=True)
    recipe = json.dumps(to_dict(smoke()))
    (run / "train_cfg.json").write_text(recipe)
    (run / "checkpoints" / "model_1.pt").write_bytes(b"")
    out = _run_py("--resume", str(run), "--set", item)
    assert out.returncode == 2 and named in out.stderr and "Traceback" not in out.stderr, out.stderr
    assert (run / "train_cfg.json").read_text() == recipe and not (run / "config_changes.jsonl").exists()


PROBE = ROOT / "tools" / "probe_gait.py"


@pytest.mark.parametrize("tool", ["probe_gait.py", "probe_getup.py"])
@pytest.mark.parametrize("bad, named", [([], "train_cfg.json not found"), (["--seconds", "1"], "--seconds"),
                                        (["--robots", "0"], "--robots"), (["--checkpoint", "no/such.pt"], "--checkpoint")])
def test_probes_name_bad_arguments(tmp_path, tool, bad, named):
    run = str(tmp_path) if not bad else str(SHIPPED)
    out = subprocess.run([sys.executable, str(ROOT / "tools" / tool), run, *bad], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and named in out.stderr, out.stderr


@pytest.mark.skipif(not (SHIPPED / "checkpoint.pt").is_file(), reason="no shipped policy checkpoint")
def test_probe_gait_sees_the_shipped_policy_step_forward_at_a_walking_command():
    """The committed policy walks at 0.5 m/s by its evaluation (policies/g1_unified/eval:
    mean vx 0.44 m/s, double support 0.23 on python at the physics rate): the probe sees it travel forward with
    alternating steps and no fall, and step at a zero command too (it marches in place). At a turn
    command of 1 rad/s it stays up and turns further left than at a zero command (this probe:
    mean yaw rate +0.64 against -0.04 rad/s; the python evaluation: +0.67 against -0.02)."""
    out = subprocess.run([sys.executable, str(PROBE), str(SHIPPED), "--checkpoint", str(SHIPPED / "checkpoint.pt"),
                          "--vx", "0.0", "0.5", "--wz", "1.0", "--robots", "4", "--seconds", "4"], capture_output=True, text=True,
                         timeout=120, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    import re

    def nums(prefix):
        line = [ln for ln in out.stdout.splitlines() if ln.startswith(prefix)][0]
        return lambda name: float(re.search(rf"{name} ([-+0-9.]+)", line).group(1))
    walk, still, turn = nums("vx cmd +0.50 wz cmd +0.00"), nums("vx cmd +0.00 wz cmd +0.00"), nums("vx cmd +0.00 wz cmd +1.00")
    assert walk("vx") > 0.15 and walk("double support") < 0.6 and walk("fallen") == 0.0
    assert min(walk("airborne L"), walk("R")) > 0.1   # "airborne L <share> R <share>"
    # a walk has no flight phase; and by counting, flight = airborne L + airborne R - 1 + double support
    # (each printed to 3 decimals)
    assert walk("flight") <= 0.05
    assert abs(walk("flight") - (walk("airborne L") + walk(" R") - 1 + walk("double support"))) <= 0.002
    assert abs(still("vx")) < walk("vx") / 2 and still("fallen") == 0.0
    assert turn("fallen") == 0.0 and still("wz") < turn("wz") < 3.0   # rad/s, mean yaw rates


GETUP = ROOT / "tools" / "probe_getup.py"


@pytest.mark.skipif(not (SHIPPED / "checkpoint.pt").is_file(), reason="no shipped policy checkpoint")
def test_probe_getup_bins_the_recovery_clip_and_reports_shares():
    """The recovery clip's 4057 fallen frames (of 8196 at 50 Hz) by how long the clip takes to
    stand from them: 5 within 0.5 s, 71 within 1 s, 435 within 2 s, 1406 within 4 s, all 4057 at
    some point (counted with seconds_to_stand on the shared clip), less those whose own geoms
    overlap by more than the default 5 mm (resets.rsi_max_self_penetration_m), which the probe
    skips as the env's starts do: 0, 7, 70, 326 and 728 of the five bins (counted with
    G1Env.clip_self_penetration); the fallen cache's rows split it into its randomly dropped states
    and the flat ones by how they lie, half and half (resets.fallen_cache_flat_fraction 0.5 of an
    even count); every share is in [0, 1]."""
    import re

    out = subprocess.run([sys.executable, str(GETUP), str(SHIPPED), "--checkpoint", str(SHIPPED / "checkpoint.pt"),
                          "--robots", "2", "--seconds", "2"], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    rows = [ln for ln in out.stdout.splitlines() if "stood" in ln]
    frames = [int(re.search(r"\((\d+) (?:frames|states)\)", ln).group(1)) for ln in rows]
    assert frames[:5] == [5, 71 - 5 - 7, 435 - 71 - 70, 1406 - 435 - 326, 4057 - 1406 - 728], out.stdout
    cache = [re.search(r"fallen cache, ([a-z ]+) \(", ln).group(1) for ln in rows[5:]]
    assert cache[0] == "dropped" and set(cache[1:]) <= {"flat prone", "flat supine", "flat side"}, out.stdout
    assert frames[5] == sum(frames[6:]) > 0, out.stdout
    for ln in rows:
        for name in ("stood", "host", "up at end"):
            assert 0.0 <= float(re.search(rf"{name} ([0-9.]+)", ln).group(1)) <= 1.0, ln


def _run_module():
    import importlib.util

    spec = importlib.util.spec_from_file_location("run_py", RUN_PY)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_reset_discriminators_needs_resume_and_a_changed_discriminator_needs_a_reset(tmp_path):
    out = _run_py("--preset", "smoke", "--out", str(tmp_path / "r"), "--reset-discriminators")
    assert out.returncode == 2 and "--reset-discriminators: only with --resume" in out.stderr, out.stderr
    run_py = _run_module()
    old = to_dict(smoke())["amp"]
    new = json.loads(json.dumps(old))
    run_py._check_discriminator_change(old, new, reset=False)  # same discriminators: fine
    del old["disc"]["objective"]  # a recipe from before the field: logistic
    run_py._check_discriminator_change(old, new, reset=False)
    new["disc"]["objective"] = "lsgan"
    with pytest.raises(run_py.UsageError, match="amp.disc.objective: 'logistic' -> 'lsgan'.*--reset-discriminators"):
        run_py._check_discriminator_change(old, new, reset=False)
    run_py._check_discriminator_change(old, new, reset=True)
    new = json.loads(json.dumps(to_dict(smoke())["amp"]))
    new["disc"]["hidden_dims"] = [64]
    with pytest.raises(run_py.UsageError, match="amp.disc.hidden_dims"):
        run_py._check_discriminator_change(to_dict(smoke())["amp"], new, reset=False)

    new = json.loads(json.dumps(to_dict(smoke())["amp"]))
    new["loco_condition"] = False
    with pytest.raises(run_py.UsageError, match="amp.loco_condition: true -> false"):
        run_py._check_discriminator_change(to_dict(smoke())["amp"], new, reset=False)
    run_py._check_discriminator_change(to_dict(smoke())["amp"], new, reset=True)


def test_d_loco_without_v_hat_takes_no_condition_and_pays_the_same_for_any_command():
    # Issue 30's ablation: an unconditioned D_loco. Its input is the two frames only, so the style
    # reward of a transition does not depend on the v_hat it was taken under.
    r = _make(None, loco_condition=False)
    r.learn(1)
    d = r.alg.disc["loco"]
    assert d.cond_dim == 0 and r.history[-1]["loss/loco/trained"] == 1.0
    assert r.alg.disc["rec"].cond_dim == 0 and _make(None).alg.disc["loco"].cond_dim == 1
    s, s_next = torch.randn(50, d.feature_dim), torch.randn(50, d.feature_dim)
    rec = torch.zeros(50, dtype=torch.bool)
    with torch.inference_mode():
        low = r.alg.compute_style_reward(s, s_next, torch.zeros(50), rec)
        high = r.alg.compute_style_reward(s, s_next, torch.ones(50), rec)
    assert torch.equal(low, high)
    with pytest.raises(ValueError, match="amp.loco_condition must be true or false"):
        _make(None, loco_condition="no")


def test_unconditioned_loco_draws_walk_and_run_half_the_time_each():
    s, s_next, cond = ExpertSampler(tagged_clip_sampler, "rec", "walk", "run").loco_unconditioned(3000, torch.Generator().manual_seed(0))
    assert cond is None and s.shape[0] == 3000 and torch.equal(s, s_next)
    share_run = float((s[:, 0] == 2.0).float().mean())
    assert abs(share_run - 0.5) < 0.037 and not (s[:, 0] == 0.0).any()  # 4 sigma of a binomial share at n = 3000


def test_scale_critic_output_scales_the_values():
    run_py = _run_module()
    torch.manual_seed(0)
    critic = torch.nn.Sequential(torch.nn.Linear(5, 8), torch.nn.ELU(), torch.nn.Linear(8, 1))
    x = torch.randn(7, 5)
    before = critic(x).detach()
    run_py.scale_critic_output(critic, 0.04)
    assert torch.allclose(critic(x).detach(), 0.04 * before, atol=1e-7)


def test_paper_preset_is_the_papers_recipe():
    # Issue 30: 96 x 4 = 384 observation with no clock, the task reward from the paper's five
    # groups only (sdamp.envs.rewards tags each term), lambda_amp 0.5, the gated discriminators,
    # domain randomization drawn every episode.
    from sdamp.amp.glue import apply_env_overrides
    from sdamp.config.env_cfg import EnvCfg
    from sdamp.config.train_cfg import PRESETS, paper
    from sdamp.envs import check_env_cfg
    from sdamp.envs.g1_env import obs_layout
    from sdamp.envs.rewards import REWARD_GROUPS

    cfg = paper()
    assert PRESETS["paper"] is paper and cfg.preset == "paper"
    env = apply_env_overrides(EnvCfg(), cfg.env)
    check_env_cfg(env)
    assert not env.observations.gait_clock and env.observations.history_length == 4
    assert sum(d for _, d in obs_layout(env)["policy"]) == 384
    on = {k for k, w in env.rewards.weights.items() if w != 0.0}
    assert {REWARD_GROUPS[k] for k in on} == {"R_cmd", "R_smooth", "R_posture", "C_energy", "C_fall"}
    clocked = {"feet_air_time", "gait_contact", "gait_force", "gait_double_support", "feet_swing_height"}
    assert not on & clocked and not any(k.startswith("recovery_") for k in on)
    assert env.domain_rand.redraw_per_episode
    assert cfg.amp.lambda_amp == 0.5 and cfg.amp.discriminators == "gated" and cfg.amp.gate_threshold == 0.6
    assert cfg.amp.loco_condition  # D_loco takes v_hat
    # "The discriminators of issue 28": the committed cap80 arm's discriminator settings.
    capped = json.loads((ROOT / "experiments" / "issue28_cap80" / "cap80" / "train_cfg.json").read_text())["amp"]
    assert dataclasses.asdict(cfg.amp.disc) == {**capped["disc"], "hidden_dims": tuple(capped["disc"]["hidden_dims"])}
    assert (cfg.amp.disc_max_policy_accuracy, cfg.amp.expert_gate_consistent) == (
        capped["disc_max_policy_accuracy"], capped["expert_gate_consistent"])
    from sdamp.config.train_cfg import to_rsl_rl_dict

    to_rsl_rl_dict(cfg)


def test_a_reset_resume_may_change_d_locos_input_width_from_a_full_or_a_slim_checkpoint(tmp_path):
    """Issue 30's loco_no_vhat arm: resuming with --reset-discriminators and amp.loco_condition
    flipped loads everything but the discriminators, whose shapes differ (D_loco loses its v_hat
    input), from a run's full checkpoint and from a policy folder's slim one."""
    from sdamp.amp.runner import slim_state

    run = tmp_path / "r"
    out = _run_py("--preset", "smoke", "--out", str(run), "--envs", "4", "--threads", "1", "--max-iterations", "1",
                  "--no-export")
    assert out.returncode == 0, out.stderr[-2000:]
    full = run / "checkpoints" / "model_1.pt"
    folder = tmp_path / "policy"
    folder.mkdir()
    torch.save(slim_state(torch.load(full, weights_only=False)), folder / "checkpoint.pt")
    (folder / "train_cfg.json").write_text((run / "train_cfg.json").read_text())
    for i, start in enumerate((full, folder)):
        dst = tmp_path / f"arm{i}"
        args = ["--resume", str(start), "--out", str(dst)] if start == folder else ["--resume", str(run)]
        out = _run_py(*args, "--reset-discriminators", "--set", "amp.loco_condition=false", "--max-iterations", str(2 + i),
                      "--threads", "1", "--no-export")
        assert out.returncode == 0, out.stderr[-2000:]
        assert "discriminators reset" in out.stdout
        ckpt = torch.load((dst if start == folder else run) / "checkpoints" / f"model_{2 + i}.pt", weights_only=False)
        width = ckpt["amp_state_dict"]["disc"]["loco"]["trunk.0.weight"].shape[1]
        assert width == ckpt["amp_state_dict"]["disc"]["rec"]["trunk.0.weight"].shape[1]   # no v_hat column
