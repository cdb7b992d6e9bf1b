"""The randomized plant condition: its draws (deterministic, inside ranges at least as wide as
training's) and what the python backend does with them (body parameters as training sets them,
restored exactly; PD scales; measurement latency and noise)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sdamp.config.env_cfg import DomainRandCfg, EnvCfg
from sdamp.eval import conditions as C
from sdamp.eval.backend_python import PythonBackend
from sdamp.eval.policy import load_bundle_json
from sdamp.eval.suites import build_suite

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "policies" / "g1_unified"


@pytest.fixture(scope="module")
def bundle(fixture_bundle):
    return fixture_bundle


def test_ranges_contain_trainings():
    r, dr = C.ranges(), DomainRandCfg()
    for key, train in (("friction", dr.friction_range), ("link_mass_scale", dr.link_mass_scale_range),
                       ("base_mass_add_kg", dr.base_mass_add_kg), ("base_com_offset_m", dr.base_com_offset_m),
                       ("kp_scale", dr.kp_scale_range), ("kd_scale", dr.kd_scale_range),
                       ("motor_strength", dr.motor_strength_range)):
        assert r[key][0] <= train[0] and train[1] <= r[key][1], key
    half = {t.name: t.noise for t in EnvCfg().observations.terms}
    assert (r["noise_q"], r["noise_dq"], r["noise_gyro"]) == (half["joint_pos_rel"], half["joint_vel"], half["base_ang_vel"])
    assert r["latency_s"] == [0.0, C.LATENCY_MAX_S]


def test_draws_are_deterministic_and_inside_the_ranges():
    assert C.draw("nominal", 5, 30) is C.NOMINAL
    a, b, c = C.draw("randomized", 5, 30), C.draw("randomized", 5, 30), C.draw("randomized", 6, 30)
    assert a == b and a != c
    r = C.ranges()
    for p in (a, c):
        assert r["friction"][0] <= p.friction <= r["friction"][1]
        assert r["latency_s"][0] <= p.latency_s <= r["latency_s"][1]
        assert len(p.body_mass_scale) == 30 and p.body_mass_scale[0] == 1.0
        assert all(r["link_mass_scale"][0] <= x <= r["link_mass_scale"][1] for x in p.body_mass_scale[1:])
        for k in ("kp_scale", "kd_scale", "motor_strength", "base_mass_add_kg"):
            assert r[k][0] <= getattr(p, k) <= r[k][1], k
    with pytest.raises(ValueError, match="--conditions: unknown condition 'windy'"):
        C.draw("windy", 5, 30)


def test_the_randomized_suite_draws_one_plant_per_trial_and_repeats_tracking(bundle):
    _, b = bundle
    n = build_suite("quick", 1_000_000, b["commands"]["normal"], b["commands"]["fast"])
    full_r = build_suite("full", 1_000_000, b["commands"]["normal"], b["commands"]["fast"], "randomized", None, 30)
    full_n = build_suite("full", 1_000_000, b["commands"]["normal"], b["commands"]["fast"])
    assert all(s.plant is C.NOMINAL for s in n)
    tr_r = [s for s in full_r if s.kind == "tracking"]
    assert len(tr_r) == 3 * len([s for s in full_n if s.kind == "tracking"])
    assert len({s.seed for s in full_r}) == len(full_r) and len({s.plant.friction for s in full_r}) == len(full_r)


def test_python_backend_applies_and_restores_the_plant(bundle):
    d, b = bundle
    be = PythonBackend(d, b)
    nominal = {f: getattr(be.model, f).copy() for f in ("geom_friction", "body_mass", "body_inertia", "body_ipos",
                                                          "body_subtreemass", "actuator_ctrlrange")}
    sc = [s for s in build_suite("quick", 1_000_000, b["commands"]["normal"], b["commands"]["fast"])
          if s.kind == "tracking"][0]
    pc = C.draw("randomized", 11, be.model.nbody)
    be.reset(replace(sc, plant=pc))
    np.testing.assert_array_equal(be.model.geom_friction[:, 0], pc.friction)
    base = be.pelvis
    np.testing.assert_allclose(be.model.body_ipos[base], be.nominal.body_ipos[base] + np.asarray(pc.base_com_offset_m))
    other = base + 1
    np.testing.assert_allclose(be.model.body_mass[other], be.nominal.body_mass[other] * pc.body_mass_scale[other])
    np.testing.assert_allclose(be.model.body_mass[base],
                               be.nominal.body_mass[base] * pc.body_mass_scale[base] + pc.base_mass_add_kg)
    # the PD: tau = clip(kp_s kp (q_des - q) - kd_s kd dq, +-strength effort)
    q, dq = be.data.qpos[be.qadr_policy].copy(), be.data.qvel[be.dadr_policy].copy()
    q_des = q + 0.01
    be._pd_step(q_des, be.kp, be.kd)
    expect = np.clip(pc.kp_scale * be.kp * (q_des - q) - pc.kd_scale * be.kd * dq, -pc.motor_strength * be.effort,
                     pc.motor_strength * be.effort)
    np.testing.assert_allclose(be.tau, expect)
    np.testing.assert_array_equal(be.data.actuator_force[be.act_policy], be.tau)  # applied as recorded
    strong = replace(pc, motor_strength=2.0)  # a torque past the model's own limit is applied too
    be.reset(replace(sc, plant=strong))
    be._pd_step(be.data.qpos[be.qadr_policy] + 1.0, be.kp, be.kd)
    assert (np.abs(be.tau) > be.effort).any()
    np.testing.assert_array_equal(be.data.actuator_force[be.act_policy], be.tau)
    be.reset(sc)  # nominal again: every body parameter exactly as built
    for f, v in nominal.items():
        np.testing.assert_array_equal(getattr(be.model, f), v, err_msg=f)


def test_python_backend_latency_and_noise(bundle):
    d, b = bundle
    be = PythonBackend(d, b)
    sc = [s for s in build_suite("quick", 1_000_000, b["commands"]["normal"], b["commands"]["fast"])
          if s.kind == "recovery"][0]
    dt = be.model.opt.timestep
    be.reset(replace(sc, plant=replace(C.NOMINAL, name="randomized", latency_s=2 * dt)))
    assert be.latency_steps == 2
    truth = [be.data.qpos[be.qadr].copy()]
    for _ in range(4):
        be._pd_step(be.data.qpos[be.qadr_policy].copy(), np.zeros(29), be.damp_kd)
        truth.append(be.data.qpos[be.qadr].copy())
    np.testing.assert_array_equal(be.low_state().q, truth[-3])  # the state two substeps before the current one
    assert not np.array_equal(truth[-3], truth[-1])
    be.reset(replace(sc, plant=replace(C.NOMINAL, name="randomized", noise_q=0.01, noise_seed=3)))
    err = np.concatenate([be.low_state().q - be.data.qpos[be.qadr] for _ in range(200)])
    assert abs(err.std() - 0.01) < 0.001 and abs(err.mean()) < 0.001


@pytest.mark.skipif(not (SHIPPED / "bundle.json").is_file(), reason="needs the shipped policy")
def test_load_of_a_walking_policy_is_a_share_of_the_limit():
    """The shipped policy walks 0.5 m/s: every joint's mean load lies in [0, 1], p95 >= mean, and
    the recorded torque is the PD's (|tau| <= effort limit)."""
    from sdamp.eval.runner import aggregate
    from sdamp.robot import g1
    from sdamp.robot.standing import CriteriaCfg

    b = load_bundle_json(SHIPPED)
    be = PythonBackend(SHIPPED, b)
    sc = [s for s in build_suite("quick", 1_000_000, b["commands"]["normal"], b["commands"]["fast"])
          if s.name == "track_normal_vx+0.5_vy+0.0_wz+0.0"]
    r = be.run(sc[0])
    assert (np.abs(r.joint_tau) <= np.asarray(g1.EFFORT_LIMIT) + 1e-9).all()
    load = aggregate(sc, [r], CriteriaCfg())["load"]
    assert set(load) == set(g1.JOINT_NAMES)
    for j, v in load.items():
        assert 0.0 <= v["walk_mean"] <= v["walk_p95"] <= 1.0 and 0.0 <= v["walk_at_limit"] <= 1.0, j
