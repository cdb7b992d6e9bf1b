"""The evaluation's view of a bundle: observation builder against the training env's, start poses
against their definitions, the suites' seeds and ramps."""

import copy
import math
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest

from sdamp import ASSETS_DIR
from sdamp.envs.observations import LowState as EnvLowState
from sdamp.envs.observations import ObservationBuilder as EnvObservationBuilder
from sdamp.eval import metrics as M
from sdamp.eval.policy import LowState, ObservationBuilder
from sdamp.envs.startpose import Mt19937_64, set_start_pose
from sdamp.eval.suites import RAMP_RATE, SUITES, build_suite, scenario_by_name, trial_seed
from sdamp.robot import deploy, g1



def random_state(rng):
    q = rng.normal(size=4)
    return LowState(q=g1.DEFAULT_JOINT_POS + rng.normal(scale=0.3, size=29), dq=rng.normal(size=29),
                    imu_quat_wxyz=q / np.linalg.norm(q), imu_gyro_b=rng.normal(size=3))


def test_observation_equals_the_training_env_builder(fixture_bundle):
    _, b = fixture_bundle
    terms = [SimpleNamespace(name=t["name"], scale=np.asarray(t["scale"]), clip=t["clip"], noise=0.0)
             for t in b["observation"]["terms"]]
    hist = b["observation"]["terms"][0]["history_length"]
    env = EnvObservationBuilder(terms, hist, 1)
    ours = ObservationBuilder(b)
    rng = np.random.default_rng(3)
    for k in range(6):
        s, cmd, act = random_state(rng), rng.normal(size=3), rng.normal(size=29)
        es = EnvLowState(imu_quat_wxyz=s.imu_quat_wxyz[None], imu_gyro_b=s.imu_gyro_b[None], joint_pos=s.q[None],
                         joint_vel=s.dq[None], commands=cmd[None], last_action=act[None])
        want = env.push(env.frame(es), reset_ids=np.array([0]) if k == 0 else None)[0]
        got = ours(s, cmd, act)
        assert got.shape == (b["observation"]["dim"],)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-6)


def test_term_major_history_keeps_each_terms_frames_together(fixture_bundle):
    _, b = fixture_bundle
    b = copy.deepcopy(b)
    b["observation"]["history_layout"] = "term_major"
    for t in b["observation"]["terms"]:
        t["scale"] = [1.0] * t["dim"]
        t["clip"] = None
    ob = ObservationBuilder(b)
    rng = np.random.default_rng(0)
    states = [random_state(rng) for _ in range(5)]
    cmds = [np.array([0.1 * i, 0.0, 0.0]) for i in range(5)]
    for s, c in zip(states, cmds):
        o = ob(s, c, np.zeros(29))
    # Terms in order, each with its 4 frames oldest first: base_ang_vel of states 1..4 first.
    np.testing.assert_allclose(o[:12], np.concatenate([s.imu_gyro_b for s in states[1:]]), atol=1e-6)
    vc = 12 + 12  # after base_ang_vel (3 x 4) and projected_gravity (3 x 4)
    np.testing.assert_allclose(o[vc:vc + 12], np.concatenate(cmds[1:]), atol=1e-6)


def test_the_first_observation_fills_the_history_with_the_current_frame(fixture_bundle):
    _, b = fixture_bundle
    ob = ObservationBuilder(b)
    o = ob(random_state(np.random.default_rng(1)), np.zeros(3), np.zeros(29))
    frames = o.reshape(4, -1)
    for k in range(1, 4):
        np.testing.assert_array_equal(frames[k], frames[0])


def test_mt19937_64_matches_the_cpp_standard():
    # [rand.predef]: the 10000th draw of a default-constructed std::mt19937_64.
    g = Mt19937_64()
    for _ in range(9999):
        g()
    assert g() == 9981545732273789042


@pytest.fixture(scope="module")
def model():
    m = mujoco.MjModel.from_xml_path(str(ASSETS_DIR / "scene.xml"))
    return m, mujoco.MjData(m), mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "stand")


@pytest.mark.parametrize("start,gravity_b", [("supine", (-1, 0, 0)), ("prone", (1, 0, 0))])
def test_lying_poses_have_gravity_along_the_body_x_axis(model, start, gravity_b):
    m, d, key = model
    set_start_pose(m, d, start, 0, key)
    np.testing.assert_allclose(M.projected_gravity(d.qpos[3:7][None])[0], gravity_b, atol=1e-12)
    np.testing.assert_allclose(d.qpos[7:], m.key_qpos[key][7:], atol=0)  # default joints


def test_side_pose_lies_on_a_flank_and_random_pose_is_tilted_at_least_60_deg(model):
    m, d, key = model
    set_start_pose(m, d, "side", 1, key)
    assert abs(M.projected_gravity(d.qpos[3:7][None])[0][1]) == pytest.approx(1.0)
    for seed in range(5):
        set_start_pose(m, d, "random", seed, key)
        assert M.tilt_rad(d.qpos[3:7][None])[0] >= math.pi / 3 - 1e-9
        lo, hi = m.jnt_range[1:, 0], m.jnt_range[1:, 1]
        assert np.all(d.qpos[7:] >= lo - 1e-12) and np.all(d.qpos[7:] <= hi + 1e-12)


def test_fallen_poses_rest_just_above_the_floor(model):
    m, d, key = model
    for start, clearance in (("supine", 0.02), ("prone", 0.02), ("random", 0.05)):
        set_start_pose(m, d, start, 7, key)
        d.qpos[2] -= clearance
        mujoco.mj_forward(m, d)
        depth = max([-c.dist for c in d.contact[:d.ncon]] + [0.0])
        assert depth < 1e-5, start


def test_trial_seeds_are_distinct_reproducible_and_not_the_plain_seed():
    seeds = [trial_seed(0, "recovery", i) for i in range(400)]
    assert len(set(seeds)) == 400
    assert seeds == [trial_seed(0, "recovery", i) for i in range(400)]
    assert trial_seed(1, "recovery", 0) != seeds[0]
    assert 0 not in seeds[:5]


def test_suite_sizes():
    ranges = {"vx": [-0.5, 1.0], "vy": [-0.3, 0.3], "wz": [-1.0, 1.0]}
    fast = {"vx": [-1.5, 3.0], "vy": [-0.3, 0.3], "wz": [-1.0, 1.0]}
    for name, per_pose in (("quick", 10), ("full", 100)):
        sc = build_suite(name, 0, ranges, fast)
        assert len({s.name for s in sc}) == len(sc)
        for pose in ("supine", "prone", "side", "random"):
            assert sum(s.kind == "recovery" and s.start == pose for s in sc) == per_pose
        tr = [s for s in sc if s.kind == "tracking"]
        assert sorted(s.windows[0].target[0] for s in tr if s.windows[0].target[1:] == (0.0, 0.0)) == \
            sorted([-0.5, 0.0, 0.5, 1.0, -1.5, 1.5, 2.0, 2.5, 3.0])
        assert sum(s.windows[0].target[2] != 0.0 for s in tr) == 2
        assert {s.windows[0].target[1] for s in tr} == {0.0, 0.3, -0.3}   # lateral clipped to the range
    assert SUITES["full"].recovery_trials == 100


def test_command_ramps_at_the_documented_rates_and_windows_start_after_the_ramp():
    ranges = {"vx": [-0.5, 1.0], "vy": [-0.5, 0.5], "wz": [-1.0, 1.0]}
    s = scenario_by_name("track_fast_vx+3.0_vy+0.0_wz+0.0", 0, ranges, ranges)
    assert s.command_at(1.0)[:3] == (0.0, 0.0, 0.0)
    assert s.command_at(2.0)[0] == pytest.approx(RAMP_RATE[0] * 1.0)
    assert s.command_at(10.0)[0] == 3.0 and s.command_at(0.0)[3] is True
    assert s.windows[0].t0_s == pytest.approx(1.0 + 3.0 / RAMP_RATE[0])
    # Below g1_fsm's rate limit on every axis: the FSM's shaper passes the ramp through.
    assert all(0.0 < r < limit for r, limit in zip(RAMP_RATE, deploy.FSM_RATE_LIMIT))


def test_unknown_scenario_names_the_examples():
    r = {"vx": [-0.5, 1.0], "vy": [-0.5, 0.5], "wz": [-1.0, 1.0]}
    with pytest.raises(ValueError, match="not a scenario.*demo_supine"):
        scenario_by_name("walk_on_the_moon", 0, r, r)


def _clock_builders(fixture_bundle, dst, **clock):
    """The fixture bundle copied to ``dst`` with a gait_phase term (keys ``clock``) appended; the
    evaluation's and g1_fsm's (sdamp_cpp) builders of it."""
    from sdamp.cmake_build import cpp_module

    sdamp_cpp = cpp_module()
    import json
    import shutil

    src, _ = fixture_bundle
    shutil.copytree(src, dst)
    doc = json.loads((dst / "bundle.json").read_text())
    doc["observation"]["terms"].append({"name": "gait_phase", "dim": 2, "scale": [1.0, 1.0], "clip": None,
                                        "history_length": 4, **clock})
    doc["observation"]["dim"] += 8
    doc["onnx"]["input_dim"] += 8  # the JSON must be consistent; the network itself is not run here
    doc["selftest"]["obs"] += [0.0] * 8
    (dst / "bundle.json").write_text(json.dumps(doc))
    return ObservationBuilder(doc), sdamp_cpp.ObservationBuilder(str(dst))


def test_gait_clock_of_the_evaluation_builder_matches_the_cpp_builder(fixture_bundle, tmp_path):
    """A bundle with the gait clock: the evaluation's builder and g1_fsm's (sdamp_cpp) agree over
    40 ticks and after a reset, when the clock restarts at phase 0."""
    ours, cpp = _clock_builders(fixture_bundle, tmp_path / "clock", period_s=0.7)
    rng = np.random.default_rng(5)
    cpp.reset()
    for k in range(45):
        if k == 40:  # a new policy start: both clocks restart
            ours.reset()
            cpp.reset()
        s, cmd, act = random_state(rng), rng.normal(size=3), rng.normal(size=29)
        got = ours(s, cmd, act)
        want = np.asarray(cpp.build(s.q, s.dq, s.imu_quat_wxyz, s.imu_gyro_b, cmd, act))
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-5)
        a = 2 * np.pi * (k % 40) * 0.02 / 0.7
        np.testing.assert_allclose(got[-2:], [np.sin(a), np.cos(a)], atol=1e-6)


def test_speed_dependent_gait_clock_of_the_evaluation_builder_matches_the_cpp_builder(fixture_bundle, tmp_path):
    """A bundle whose clock runs from 0.7 s at rest to 0.5 s from 1.2 m/s (linear from 0.3 m/s):
    the evaluation's builder and g1_fsm's (sdamp_cpp) integrate the same phase over 60 ticks of
    random commands, and the phase after 10 ticks at 0.75 m/s (0.6 s) and 10 at 2 m/s (0.5 s) is
    the hand-derived 10 x 0.02 / 0.6 + 10 x 0.02 / 0.5."""
    ours, cpp = _clock_builders(fixture_bundle, tmp_path / "fast_clock", period_s=0.7, period_fast_s=0.5,
                                period_speeds_mps=[0.3, 1.2])
    rng = np.random.default_rng(6)
    cpp.reset()
    for _ in range(60):
        s, cmd, act = random_state(rng), rng.uniform(-2, 2, size=3), rng.normal(size=29)
        got = ours(s, cmd, act)
        want = np.asarray(cpp.build(s.q, s.dq, s.imu_quat_wxyz, s.imu_gyro_b, cmd, act))
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-5)
    ours.reset()
    cpp.reset()
    s = random_state(rng)
    for k in range(21):
        cmd = np.array([0.75, 0.0, 0.0]) if k < 10 else np.array([0.0, 2.0, 0.0])
        got = ours(s, cmd, np.zeros(29))
        want = np.asarray(cpp.build(s.q, s.dq, s.imu_quat_wxyz, s.imu_gyro_b, cmd, np.zeros(29)))
    a = 2 * np.pi * (10 * 0.02 / 0.6 + 10 * 0.02 / 0.5)
    np.testing.assert_allclose(got[-2:], [np.sin(a), np.cos(a)], atol=1e-6)
    np.testing.assert_allclose(want[-2:], [np.sin(a), np.cos(a)], atol=1e-6)
