"""Commands stay in their ranges, the curriculum opens the fast range on measured tracking (and
round-trips through state_dict), and bad configurations fail naming the field."""
from __future__ import annotations

import numpy as np
import pytest

from sdamp.config.env_cfg import CommandCfg, ConfigError, EnvCfg, ObsTermCfg
from sdamp.envs import check_env_cfg
from sdamp.envs.commands import CommandManager


def _in(x, r):
    return (x >= r[0]) & (x <= r[1])


def test_commands_stay_in_range_and_zero_share():
    cfg = CommandCfg()
    cfg.curriculum.initial_level = 1.0
    mgr = CommandManager(cfg, 20000, 0.02, np.random.default_rng(0))
    mgr.resample(np.arange(20000))
    c, fast = mgr.commands, mgr.fast
    for mode, sel in (("normal", ~fast), ("fast", fast)):
        rng = getattr(cfg, mode)
        assert np.all(_in(c[sel, 0], rng.vx) & _in(c[sel, 1], rng.vy) & _in(c[sel, 2], rng.wz)), mode
    assert abs(fast.mean() - 0.5) < 0.02  # level 1 * fast_probability_max 0.5
    assert c[fast, 0].max() > 2.5 and c[fast, 0].min() < -1.2  # the fast range is used
    zero = np.all(c == 0, axis=1).mean()
    assert abs(zero - cfg.zero_fraction) < 0.01
    assert np.all((np.abs(c[:, :2]) >= cfg.small_to_zero_mps) | (c[:, :2] == 0))
    assert np.all((mgr.time_left_s >= 4.0) & (mgr.time_left_s <= 8.0))


def _all_level_one(cfg: CommandCfg, n: int = 40000) -> CommandManager:
    """A manager at curriculum level 1 (half the commands fast) that has drawn ``n`` commands, seed 5."""
    cfg.curriculum.initial_level = 1.0
    mgr = CommandManager(cfg, n, 0.02, np.random.default_rng(5))
    mgr.resample(np.arange(n))
    return mgr


def test_fast_top_fraction_puts_that_share_of_fast_commands_in_the_top_band():
    cfg = CommandCfg()
    cfg.zero_fraction = 0.0
    cfg.fast_top_fraction = 0.5
    mgr = _all_level_one(cfg)
    c, fast = mgr.commands, mgr.fast
    in_top = _in(c[:, 0], cfg.fast_top_vx)
    # hand-derived: a fast command is in (2.5, 3.0) with 0.5 + 0.5 * 0.5 / 4.5 = 0.5556
    assert abs(in_top[fast].mean() - (0.5 + 0.5 * 0.5 / 4.5)) < 0.01
    assert not in_top[~fast].any()  # normal commands never (normal vx tops out at 1.0)
    assert np.all(_in(c[fast, 0], cfg.fast.vx)) and np.all(_in(c[fast, 1], cfg.fast.vy))
    # off by default: the share in the band is the uniform one, 0.5 / 4.5
    cfg.fast_top_fraction = 0.0
    mgr = _all_level_one(cfg)
    assert abs(_in(mgr.commands[mgr.fast, 0], cfg.fast_top_vx).mean() - 0.5 / 4.5) < 0.01


def test_fast_back_fraction_puts_its_share_in_the_backward_band_and_leaves_the_top_band_alone():
    cfg = CommandCfg()
    cfg.zero_fraction = 0.0
    cfg.fast_top_fraction = 0.3
    base = _all_level_one(cfg)
    cfg.fast_back_fraction = 0.2
    mgr = _all_level_one(cfg)
    c, fast = mgr.commands, mgr.fast
    # hand-derived shares of fast commands: the top band (2.5, 3.0) keeps 0.3 + 0.5 * 0.5 / 4.5,
    # the backward band (-1.5, -1.0) gets 0.2 + 0.5 * 0.5 / 4.5 (the uniform half covers both)
    uniform = 0.5 * 0.5 / 4.5
    assert abs(_in(c[fast, 0], cfg.fast_top_vx).mean() - (0.3 + uniform)) < 0.01
    assert abs(_in(c[fast, 0], cfg.fast_back_vx).mean() - (0.2 + uniform)) < 0.01
    assert not _in(c[~fast, 0], cfg.fast_back_vx).any()  # normal vx bottoms out at -0.5
    assert np.all(_in(c[fast, 0], cfg.fast.vx))
    # the band choice is one draw per robot and the top band draws first, so turning the backward
    # band on changes only the vx of its own 0.2 share of fast commands, each moved into the band
    changed = np.any(c != base.commands, axis=1)
    assert np.array_equal(mgr.fast, base.fast) and not changed[~fast].any()
    assert np.array_equal(c[:, 1:], base.commands[:, 1:])
    assert abs(changed[fast].mean() - 0.2) < 0.01 and np.all(_in(c[changed, 0], cfg.fast_back_vx))
    # off (the default 0): the stream is exactly the one before the band existed
    cfg.fast_back_fraction = 0.0
    assert np.array_equal(_all_level_one(cfg).commands, base.commands)


def test_level_zero_gives_only_normal_commands():
    cfg = CommandCfg()
    mgr = CommandManager(cfg, 5000, 0.02, np.random.default_rng(1))
    mgr.resample(np.arange(5000))
    assert not mgr.fast.any() and mgr.commands[:, 0].min() >= -0.5 and mgr.commands[:, 0].max() <= 1.0


def test_resampling_happens_every_few_seconds():
    cfg = CommandCfg()
    mgr = CommandManager(cfg, 100, 0.02, np.random.default_rng(2))
    mgr.resample(np.arange(100))
    first = mgr.time_left_s.copy()
    counts = np.zeros(100, dtype=int)
    for _ in range(int(8.0 / 0.02) + 1):
        counts[mgr.step(np.zeros(100), np.ones(100, bool))] += 1
    assert np.all(counts >= 1) and first.min() >= 4.0


def test_curriculum_is_gated_on_tracking_and_restorable():
    cfg = CommandCfg()
    cfg.curriculum.update_interval_steps = 10
    cfg.curriculum.ema_decay = 0.5
    bad = CommandManager(cfg, 8, 0.02, np.random.default_rng(3))
    good = CommandManager(cfg, 8, 0.02, np.random.default_rng(3))
    up = np.ones(8, bool)
    for _ in range(100):
        bad.step(np.full(8, 0.6), up)
        good.step(np.full(8, 0.05), up)
    assert bad.level == 0.0, "poor tracking must not open the fast range however many steps pass"
    assert good.level == pytest.approx(1.0)
    other = CommandManager(cfg, 8, 0.02, np.random.default_rng(4))
    other.load_state_dict(good.state_dict())
    assert other.state_dict() == good.state_dict() and other.fast_probability == pytest.approx(0.5)
    with pytest.raises(KeyError, match="level"):
        other.load_state_dict({"steps": 1})


def _expect(cfg: EnvCfg, field: str):
    with pytest.raises(ConfigError, match=field.replace("[", r"\[").replace("]", r"\]")):
        check_env_cfg(cfg)


def test_bad_config_fails_naming_the_field():
    cfg = EnvCfg()
    cfg.rewards.weights["track_feet_air_time"] = 1.0
    _expect(cfg, "rewards.weights['track_feet_air_time']")
    cfg = EnvCfg()
    cfg.commands.normal.vx = (1.0, 1.0)
    _expect(cfg, "commands.normal.vx")
    cfg = EnvCfg()
    cfg.commands.fast.wz = (1.0, -1.0)
    _expect(cfg, "commands.fast.wz")
    cfg = EnvCfg()
    cfg.commands.fast_top_fraction = 1.5
    _expect(cfg, "commands.fast_top_fraction")
    cfg = EnvCfg()
    cfg.commands.fast.vx = (-1.5, 2.5)  # a narrower fast range is fine while the band is off
    cfg.validate()
    cfg.commands.fast_top_fraction = 0.3
    _expect(cfg, "commands.fast_top_vx")
    cfg = EnvCfg()
    cfg.commands.fast_back_fraction = -0.1
    _expect(cfg, "commands.fast_back_fraction")
    cfg = EnvCfg()
    cfg.commands.fast_top_fraction, cfg.commands.fast_back_fraction = 0.7, 0.4  # shares add past 1
    _expect(cfg, "commands.fast_back_fraction")
    cfg = EnvCfg()
    cfg.commands.fast_back_fraction, cfg.commands.fast_back_vx = 0.2, (-2.0, -1.0)  # outside (-1.5, 3.0)
    _expect(cfg, "commands.fast_back_vx")
    cfg = EnvCfg()
    cfg.observations.terms = cfg.observations.terms + (ObsTermCfg("base_lin_vel"),)
    _expect(cfg, "observations.terms[6].name")
    cfg = EnvCfg()
    cfg.domain_rand.friction_range = (1.2, 0.4)
    _expect(cfg, "domain_rand.friction_range")
    cfg = EnvCfg()
    cfg.resets.standing_fraction = 0.9
    _expect(cfg, "resets")
    cfg = EnvCfg()
    cfg.domain_rand.action_latency_substeps = (0, 5)
    _expect(cfg, "domain_rand.action_latency_substeps")
    EnvCfg().validate()
