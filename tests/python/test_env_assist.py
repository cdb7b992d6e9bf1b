"""Get-up assist (sdamp/envs/assist.py): the pull's rule, its curriculum, the physics of the
torso wrench and the env that applies it."""
from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
import torch
from env_helpers import small_cfg

from sdamp.config.env_cfg import ConfigError, EnvCfg, GetUpAssistCfg
from sdamp.envs.assist import GetUpAssist, eligible
from sdamp.envs.g1_env import G1Env
from sdamp.envs.sim import BatchedPhysics, load_training_model
from sdamp.robot import g1

H0 = 0.76  # a standing pelvis height for the rule's tests, m


def _assist(**kw) -> GetUpAssist:
    cfg = GetUpAssistCfg(enabled=True, **kw)
    return GetUpAssist(cfg, body_weight_n=300.0)


def test_pull_acts_only_on_a_robot_that_fell_recently_sits_up_and_is_below_the_release_height():
    a = _assist()  # since 3 s, torso within 60 deg, release at 0.9 x 0.76 = 0.684 m, 0.5 x weight
    since = np.array([1.0, 3.5, 1.0, 1.0, 0.0])
    torso_up = np.array([0.9, 0.9, math.cos(math.radians(61.0)), 0.9, math.cos(math.radians(59.0))])
    height = np.array([0.3, 0.3, 0.3, 0.69, 0.683])
    assert eligible(a.cfg, since, torso_up, height, H0).tolist() == [True, False, False, False, True]
    np.testing.assert_allclose(a.force_z(since, torso_up, height, H0), [150.0, 0.0, 0.0, 0.0, 150.0])
    a.level = 0.4
    np.testing.assert_allclose(a.force_z(since, torso_up, height, H0)[0], 0.4 * 0.5 * 300.0)


def test_off_it_never_pulls_and_its_level_stays_zero():
    a = GetUpAssist(GetUpAssistCfg(enabled=False), body_weight_n=300.0)
    assert a.level == 0.0
    for _ in range(480):
        a.step(np.array([True, True]))
    assert a.level == 0.0 and a.success_ema == pytest.approx(1.0)  # it still measures
    assert not a.force_z(np.zeros(1), np.ones(1), np.zeros(1), H0).any()


def test_level_falls_while_fallen_starts_stand_and_rises_while_they_do_not():
    a = _assist(level_step=0.1, update_interval_steps=10, initial_level=1.0)
    for _ in range(30):  # every ended fallen-start episode stood: 3 updates down
        a.step(np.array([True]))
    assert a.level == pytest.approx(0.7)
    for _ in range(9):  # steps with no ended episode leave the EMA alone
        a.step(np.zeros(0, dtype=bool))
    assert a.success_ema == pytest.approx(1.0)
    for _ in range(300):
        a.step(np.array([False, False]))
    assert a.success_ema < 0.2 and a.level == pytest.approx(1.0)  # raised again, capped at 1
    for _ in range(100):  # between the thresholds the level holds
        a.success_ema = 0.3
        a.step(np.zeros(0, dtype=bool))
    assert a.level == pytest.approx(1.0)


def test_ema_weighs_each_ended_episode_once():
    a = _assist(ema_decay=0.5)
    a.step(np.array([True]))
    a.step(np.array([False, False]))  # two episodes: weight 0.5^2 on the old value
    assert a.success_ema == pytest.approx(0.25)


def test_state_round_trip_level_only_from_an_assist_that_was_on():
    a = _assist(initial_level=1.0)
    a.level, a.success_ema = 0.35, 0.6
    b = _assist(initial_level=1.0)
    b.load_state_dict(a.state_dict())
    assert (b.level, b.success_ema) == (0.35, 0.6)
    off = GetUpAssist(GetUpAssistCfg(enabled=False), 300.0)
    c = _assist(initial_level=0.8)
    c.load_state_dict(off.state_dict())  # turned on at a resume: starts at its initial level
    assert c.level == 0.8
    with pytest.raises(KeyError, match="enabled"):
        c.load_state_dict({"level": 1.0, "success_ema": 0.0, "steps": 0})


@pytest.mark.parametrize("field,value,named", [
    ("force_body_weight", 0.0, "assist.force_body_weight"),
    ("initial_level", 1.5, "assist.initial_level"),
    ("torso_tilt_max_deg", 0.0, "assist.torso_tilt_max_deg"),
    ("torso_tilt_max_deg", 181.0, "assist.torso_tilt_max_deg"),
    ("success_to_raise", 0.9, "assist.success_to_raise"),
    ("update_interval_steps", 0, "assist.update_interval_steps"),
    ("ema_decay", 1.5, "assist.ema_decay"),
])
def test_bad_config_fails_naming_the_field(field, value, named):
    cfg = EnvCfg()
    setattr(cfg.assist, field, value)
    with pytest.raises(ConfigError, match=named):
        cfg.validate()


def test_torso_wrench_accelerates_the_centre_of_mass_by_f_over_m():
    """A robot in the air, joints held by PD: an upward force F at the torso leaves the centre of
    mass falling at g - F / M (internal forces cancel), here half of g with F = M g / 2."""
    model, lay = load_training_model(EnvCfg().sim.scene_path)
    mass = float(model.body_mass.sum())
    g = -model.opt.gravity[2]
    phys = BatchedPhysics(model, 2, 0)
    state = np.zeros((2, lay.nstate))
    q = lay.stand_qpos.copy()
    q[2] = 3.0  # far from the floor for the whole rollout
    state[:, lay.state_qpos] = q
    nstep = 40
    ctrl = np.zeros((2, nstep, model.nu))
    ctrl[:, :, lay.actuator_ids] = g1.DEFAULT_JOINT_POS
    xfrc = np.zeros((2, model.nbody, 6))
    xfrc[1, model.body(g1.TORSO_BODY).id, 2] = 0.5 * mass * g
    out = np.empty((2, nstep, lay.nstate))
    sens = np.empty((2, nstep, model.nsensordata))
    phys.step(np.ascontiguousarray(state), ctrl, out, sens, xfrc=xfrc)
    data = mujoco.MjData(model)

    def com(qpos):
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        return data.subtree_com[model.body(g1.BASE_BODY).id].copy()

    dt = model.opt.timestep
    drop = [com(q)[2] - com(out[i, -1, lay.state_qpos])[2] for i in range(2)]
    # Semi-implicit Euler: after n steps of acceleration a the drop is a dt^2 n (n + 1) / 2.
    expect = g * dt**2 * nstep * (nstep + 1) / 2
    assert drop[0] == pytest.approx(expect, rel=1e-3)
    assert drop[1] == pytest.approx(expect / 2, rel=1e-3)
    assert np.allclose(com(q)[:2], com(out[1, -1, lay.state_qpos])[:2], atol=1e-6)  # a pure vertical force
    phys.close()


def test_env_pulls_a_fallen_robot_up_to_the_release_height_and_only_with_the_assist_on():
    """Zero actions: every robot falls within about 1.2 s (test_env_fall_curriculum) and, without
    help, its pelvis stays below 0.4 m from 0.5 s after the fall on. With a pull of 1.5 body weights (torso rule relaxed to any tilt) the
    fallen robots are lifted until the pelvis passes the release height 0.9 x standing."""
    highest = {}
    for on in (False, True):
        cfg = small_cfg(3)
        cfg.terminations.long_down_s = None
        cfg.assist.enabled = on
        cfg.assist.force_body_weight = 1.5
        cfg.assist.torso_tilt_max_deg = 180.0
        env = G1Env(cfg)
        since_fall = np.full(3, -1)
        best = np.zeros(3)
        for _ in range(250):
            _, _, _, extras = env.step(torch.zeros(3, 29))
            since_fall = np.where((since_fall < 0) & env.fallen, 0, np.where(since_fall >= 0, since_fall + 1, -1))
            h = env.state[:, env.layout.state_qpos.start + 2]
            best = np.where(since_fall >= 25, np.maximum(best, h), best)  # from 0.5 s after the fall
        assert (since_fall >= 100).all(), since_fall
        highest[on] = best
        if on:
            assert extras["log"]["Env/assist_level"] == 1.0 and "Env/assist_pulled_frac" in extras["log"]
        else:
            assert "Env/assist_level" not in extras["log"]
        env.close()
    release = 0.9 * env.base_height_target
    assert (highest[True] >= release - 0.05).all(), highest
    assert (highest[False] < 0.4).all(), highest
