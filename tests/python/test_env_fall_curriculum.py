"""The fall curriculum: its reset mix and fallen-time limit per level, the measured signal that
moves it, its checkpoint state, and its effect on a real env."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from env_helpers import small_cfg
from sdamp.config.env_cfg import ConfigError, EnvCfg, FallCurriculumCfg, ResetCfg
from sdamp.envs import G1Env
from sdamp.envs.fall_curriculum import FallCurriculum


def _curriculum(**kw) -> FallCurriculum:
    cfg = FallCurriculumCfg(enabled=True, **kw)
    return FallCurriculum(cfg, ResetCfg(), long_down_s=10.0)


def test_off_it_keeps_the_reset_mix_and_the_limit():
    c = FallCurriculum(FallCurriculumCfg(), ResetCfg(), long_down_s=7.0)
    np.testing.assert_allclose(c.reset_fractions(), [0.3, 0.3, 0.15, 0.25])
    assert c.long_down_s == 7.0
    c.step(np.ones(4, bool), np.ones(4, bool), 0.02)
    assert c.level == 0.0


def test_levels_interpolate_the_fallen_share_split_as_the_reset_cfg():
    c = _curriculum()
    # level 0: 10 % fallen starts; ResetCfg splits upright 30:30 and fallen 15:25.
    np.testing.assert_allclose(c.reset_fractions(), [0.45, 0.45, 0.1 * 15 / 40, 0.1 * 25 / 40])
    assert c.long_down_s == 1.5
    c.level = 1.0
    np.testing.assert_allclose(c.reset_fractions(), [0.3, 0.3, 0.15, 0.25])
    assert c.long_down_s == 10.0
    c.level = 0.5
    np.testing.assert_allclose(c.reset_fractions().sum(), 1.0)
    assert c.long_down_s == pytest.approx(1.5 + 0.5 * 8.5)
    np.testing.assert_allclose(c.reset_fractions()[2:].sum(), 0.25)


def test_level_moves_on_the_fall_rate_of_upright_starts_only():
    c = _curriculum(update_interval_steps=10, ema_decay=0.0, level_step=0.1)
    dt = 0.02
    upright_start = np.array([True] * 10 + [False] * 10)
    none = np.zeros(20, bool)
    # No upright start falls (the fallen starts' falls do not count): advance.
    fell = none.copy()
    fell[15] = True
    for _ in range(10):
        c.step(fell, upright_start, dt)
    assert c.level == pytest.approx(0.1) and c.fall_rate_ema == 0.0
    # One of ten upright starts falls at a step: 0.1 / 0.02 s = 5 falls per robot-second > 0.1: retreat.
    fell = none.copy()
    fell[0] = True
    for _ in range(10):
        c.step(fell, upright_start, dt)
    assert c.level == pytest.approx(0.0) and c.fall_rate_ema == pytest.approx(5.0)
    # Between the thresholds (0.075 /s with the EMA off): hold.
    c.fall_rate_ema = float("nan")
    for _ in range(10):
        c.step(none, upright_start, dt)
    c.cfg.ema_decay = 1.0  # freeze the rate at a value between the thresholds
    c.fall_rate_ema = 0.075
    for _ in range(30):
        c.step(none, upright_start, dt)
    assert c.level == pytest.approx(0.1)  # the first 10 steps (rate 0) advanced once, then it held


def test_state_round_trip_and_missing_key_named():
    c = _curriculum(update_interval_steps=1, ema_decay=0.5)
    for _ in range(5):
        c.step(np.zeros(3, bool), np.ones(3, bool), 0.02)
    d = _curriculum()
    d.load_state_dict(c.state_dict())
    assert (d.level, d.fall_rate_ema, d._steps) == (c.level, c.fall_rate_ema, c._steps) and c.level == pytest.approx(0.5)
    with pytest.raises(KeyError, match="steps"):
        d.load_state_dict({"level": 0.0})
    d.load_state_dict({"level": 0.3, "fallen_ema": 0.2, "steps": 7})  # a first-version state
    assert d.level == 0.3 and np.isnan(d.fall_rate_ema)


@pytest.mark.parametrize("field, value, named", [
    ("falls_per_s_to_retreat", 0.01, "fall_curriculum.falls_per_s_to_retreat"),
    ("long_down_s", (0.0, 2.0), r"fall_curriculum.long_down_s\[0\]"),
    ("fallen_start_fraction", (0.1, 1.5), r"fall_curriculum.fallen_start_fraction\[1\]"),
    ("level_step", 0.0, "fall_curriculum.level_step"),
])
def test_bad_config_fails_naming_the_field(field, value, named):
    cfg = EnvCfg()
    setattr(cfg.fall_curriculum, field, value)
    with pytest.raises(ConfigError, match=named):
        cfg.validate()


def test_in_the_env_level_zero_ends_fallen_episodes_at_its_short_limit_and_records_start_kinds():
    cfg = small_cfg(4)
    cfg.terminations.long_down_s = 10.0
    cfg.fall_curriculum.enabled = True
    cfg.fall_curriculum.long_down_s = (0.5, 10.0)
    cfg.fall_curriculum.fallen_start_fraction = (0.0, 0.4)
    env = G1Env(cfg)
    assert (env.start_kind == 0).all()  # small_cfg: all upright starts are standing ones
    # Zero actions: every robot falls within about 1.2 s, then ends 0.5 s later, not 10 s.
    ended_at = np.full(4, -1)
    for k in range(150):
        _, _, done, extras = env.step(torch.zeros(4, 29))
        ended_at[(ended_at < 0) & done.numpy()] = k
    assert (ended_at > 0).all() and (ended_at < 100).all(), ended_at
    assert "Env/falls_per_s_upright_starts" in extras["log"] and extras["log"]["Env/fall_curriculum_level"] == 0.0
    state = env.state_dict()
    assert state["fall_curriculum"]["steps"] == 150
    env.load_state_dict({"commands": state["commands"]})  # a checkpoint from before the curriculum
    env.close()
