"""The style metric against the clips (sdamp.eval.style): W1 against hand-derived values and an
independent formula, the features, the joint mapping by name, the get-up and walk selections on
hand-made trajectories, the kinematic contact rule against the simulator's touch sensors, and
the validation order on the real clips: the clip against itself < the clip with the shipped
policy's arm pose frozen in < a random-action rollout."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest

import sdamp
from env_helpers import real_clip_dir
from sdamp.eval import style as S
from sdamp.eval.rollout import Rollout
from sdamp.motions.quat import projected_gravity, quat_mul
from sdamp.robot import g1
from sdamp.robot.standing import CriteriaCfg

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "policies" / "g1_unified"


REAL = real_clip_dir()
needs_clips = pytest.mark.skipif(REAL is None, reason="reference clips absent (python tools/motions.py fetch)")
needs_policy = pytest.mark.skipif(not (SHIPPED / "bundle.json").is_file(), reason="policies/g1_unified absent")


def _quat_axis(axis, angle) -> np.ndarray:
    a = np.asarray(axis, dtype=np.float64)
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * a / np.linalg.norm(a)])


def _cdf_w1(x, y) -> float:
    """W1 as the integral of |F - G| over the line (the CDF form, independent of the quantile form)."""
    x, y = np.sort(x), np.sort(y)
    t = np.union1d(x, y)
    f = np.searchsorted(x, t[:-1], side="right") / x.size
    g = np.searchsorted(y, t[:-1], side="right") / y.size
    return float(np.sum(np.abs(f - g) * np.diff(t)))


# --- W1 and the distance ----------------------------------------------------------------------

def test_w1_hand_derived_values():
    assert S.wasserstein1([0.0, 1.0], [0.0, 0.0]) == pytest.approx(0.5, abs=1e-15)
    assert S.wasserstein1([0.0], [1.0, 2.0, 3.0]) == pytest.approx(2.0, abs=1e-15)
    # quantile steps at 1/3, 1/2, 2/3: |0 - 1| on (1/3, 1/2], |1 - 2| on (2/3, 1] -> 1/6 + 1/3
    assert S.wasserstein1([0.0, 1.0], [0.0, 1.0, 2.0]) == pytest.approx(0.5, abs=1e-15)
    assert S.wasserstein1([3.0, 1.0, 2.0], [2.0, 3.0, 1.0]) == 0.0
    with pytest.raises(ValueError):
        S.wasserstein1([], [1.0])


def test_w1_of_a_shift_is_the_shift_and_matches_the_cdf_form():
    rng = np.random.default_rng(3)
    x = rng.normal(size=257)
    assert S.wasserstein1(x, x + 0.37) == pytest.approx(0.37, abs=1e-12)
    for n, m in ((50, 73), (1, 9), (128, 128)):
        a, b = rng.normal(size=n), rng.gamma(2.0, size=m)
        assert S.wasserstein1(a, b) == pytest.approx(_cdf_w1(a, b), rel=1e-12, abs=1e-12)
        assert S.wasserstein1(a, b) == pytest.approx(S.wasserstein1(b, a), rel=1e-12)


def test_clip_distance_of_every_feature_shifted_by_c_spreads_is_c():
    rng = np.random.default_rng(0)
    fc = rng.normal(size=(400, S.NUM_FEATURES)) * rng.uniform(0.5, 3.0, S.NUM_FEATURES)
    c = 0.2
    assert S.clip_distance(fc + c * S.reference_spread(fc), fc) == pytest.approx(c, rel=1e-12)
    assert S.clip_distance(fc, fc) == 0.0


def test_a_constant_clip_feature_is_divided_by_its_floor():
    fc = np.zeros((10, S.NUM_FEATURES))
    fp = np.zeros((7, S.NUM_FEATURES))
    k = S.FEATURE_NAMES.index("joint_pos:left_knee_joint")
    fp[:, k] = 0.01
    per = S.feature_distances(fp, fc)
    assert per[k] == pytest.approx(0.01 / S.SPREAD_FLOOR_RAD, rel=1e-12)
    assert np.count_nonzero(per) == 1


def test_groups_partition_the_features():
    g = [S.feature_group(n) for n in S.FEATURE_NAMES]
    assert {k: g.count(k) for k in S.GROUPS} == {"joint_pos_legs": 12, "joint_pos_waist": 3, "joint_pos_arms": 14,
                                                 "joint_vel": 29, "base": 3}
    per = np.array([float(S.GROUPS.index(x)) for x in g])
    assert S.group_means(per) == {k: float(i) for i, k in enumerate(S.GROUPS)}


# --- features and joint order -----------------------------------------------------------------

def test_features_names_shapes_and_pitch_roll():
    t = 5
    rng = np.random.default_rng(1)
    jp, jv = rng.normal(size=(t, 29)), rng.normal(size=(t, 29))
    pos = np.tile([0.1, 0.2, 0.7], (t, 1))
    # yaw 1 rad, then pitch 0.3 (about body y: the x axis dips, leaning forward), then roll -0.2
    q = quat_mul(quat_mul(_quat_axis([0, 0, 1], 1.0), _quat_axis([0, 1, 0], 0.3)), _quat_axis([1, 0, 0], -0.2))
    f, names = S.style_features(pos, np.tile(2.0 * q, (t, 1)), jp, jv)  # unnormalized quaternion
    assert f.shape == (t, 61) and names == S.FEATURE_NAMES and len(set(names)) == 61
    assert names[:29] == tuple(f"joint_pos:{j}" for j in g1.JOINT_NAMES)
    np.testing.assert_array_equal(f[:, :29], jp)
    np.testing.assert_array_equal(f[:, 29:58], jv)
    np.testing.assert_array_equal(f[:, names.index("base_height")], 0.7)
    np.testing.assert_allclose(f[:, names.index("base_pitch")], 0.3, atol=1e-12)
    np.testing.assert_allclose(f[:, names.index("base_roll")], -0.2, atol=1e-12)
    with pytest.raises(ValueError):
        S.style_features(pos, np.tile(q, (t, 1)), jp[:, :28], jv)


def test_joints_are_mapped_to_motor_order_by_name():
    rng = np.random.default_rng(2)
    qpos, qvel = rng.normal(size=(20, 36)), rng.normal(size=(20, 35))
    ref = S.track_of_qpos(qpos, qvel, g1.JOINT_NAMES, 50.0)
    perm = rng.permutation(29)
    names = [g1.JOINT_NAMES[i] for i in perm]
    pq, pv = qpos.copy(), qvel.copy()
    pq[:, 7:], pv[:, 6:] = qpos[:, 7:][:, perm], qvel[:, 6:][:, perm]
    got = S.track_of_qpos(pq, pv, names, 50.0)
    np.testing.assert_array_equal(got.features(), ref.features())
    with pytest.raises(KeyError, match="left_knee_joint"):
        S.track_of_qpos(qpos, qvel, ["x" if n == "left_knee_joint" else n for n in g1.JOINT_NAMES], 50.0)


# --- selections on hand-made trajectories -----------------------------------------------------

def test_getup_runs_from_the_last_fallen_frame_to_the_first_standing_frame():
    cfg = CriteriaCfg()
    rate = 50.0
    hold = int(cfg.stand_hold_s * rate)
    h = np.concatenate([np.full(10, 0.3), np.linspace(0.3, 0.75, 10), np.full(hold + 20, 0.75)])
    gz = np.full(h.size, -1.0)
    last_fallen = int(np.flatnonzero(h < cfg.fall_height_m)[-1])
    first_up = int(np.flatnonzero(h >= cfg.stand_height_m)[0])
    assert S.getup_segments(h, gz, rate, cfg) == [(last_fallen, first_up + 1)]
    # lying on the back (gate on the rec branch) at standing height is fallen too
    gz2 = gz.copy()
    gz2[:10] = 0.0
    h2 = np.concatenate([np.full(10, 0.7), np.full(hold + 20, 0.75)])
    assert S.getup_segments(h2, gz2[:h2.size], rate, cfg) == [(9, 11)]  # frames 9 (on its back) and 10
    # standing shorter than the hold, then down again: no get-up; never fallen: none either
    h3 = np.concatenate([np.full(10, 0.3), np.full(hold // 2, 0.75), np.full(10, 0.3)])
    assert S.getup_segments(h3, np.full(h3.size, -1.0), rate, cfg) == []
    assert S.getup_segments(np.full(200, 0.75), np.full(200, -1.0), rate, cfg) == []


def test_walk_selection_keeps_forward_frames_near_the_median_speed():
    rate, n = 50.0, 200
    yaw = 0.7
    t = np.arange(n) / rate
    heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    left = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    q = np.tile(_quat_axis([0, 0, 1], yaw), (n, 1))
    z = np.zeros((n, 29))
    fwd = S.PoseTrack(rate, 0.5 * t[:, None] * heading + [0, 0, 0.75], q, z, z)
    segs, med = S.locomotion_segments(fwd, S.WALK_MIN_SPEED_MPS)
    assert segs == [(0, n)] and med == pytest.approx(0.5, rel=1e-9)
    side = S.PoseTrack(rate, 0.5 * t[:, None] * left + [0, 0, 0.75], q, z, z)
    assert S.locomotion_segments(side, S.WALK_MIN_SPEED_MPS)[0] == []
    slow = S.PoseTrack(rate, 0.1 * t[:, None] * heading + [0, 0, 0.75], q, z, z)
    assert S.locomotion_segments(slow, S.WALK_MIN_SPEED_MPS)[0] == []


def test_self_split_deals_interleaved_blocks_and_keeps_every_frame():
    rate = 50.0
    z = np.zeros((230, 29))
    tr = S.PoseTrack(rate, np.c_[np.arange(230.0), np.zeros(230), np.zeros(230)], np.tile([1.0, 0, 0, 0], (230, 1)), z, z)
    a, b = S.self_split([tr, tr.slice(0, 30)])
    # 230 frames: blocks 0-100 (A), 100-230 (B, the remainder joins the last block); 30 frames: A
    assert [len(x) for x in a] == [100, 30] and [len(x) for x in b] == [130]
    assert b[0].base_pos_w[0, 0] == 100.0


# --- the clips, the kinematics, the policy ----------------------------------------------------

@pytest.fixture(scope="module")
def fk():
    return S.FootKinematics()


@pytest.fixture(scope="module")
def refs(fk):
    if REAL is None:
        pytest.skip("reference clips absent (python tools/motions.py fetch)")
    from sdamp.motions.library import MotionLibrary
    return S.clip_references(MotionLibrary(REAL), fk)


@pytest.fixture(scope="module")
def policy_runs(refs):
    """The shipped policy on the python backend: the quick suite's trials that style_picks
    chooses for walk and run, and its first supine recovery trial. {regime: [(rollout, window)]}."""
    if not (SHIPPED / "bundle.json").is_file():
        pytest.skip("policies/g1_unified absent")
    from sdamp.eval.backend_python import PythonBackend
    from sdamp.eval.policy import load_bundle_json
    from sdamp.eval.suites import build_suite
    b = load_bundle_json(SHIPPED)
    be = PythonBackend(SHIPPED, b)
    suite = build_suite("quick", 0, b["commands"]["normal"], b["commands"]["fast"])
    picks = S.style_picks(suite, refs)
    picks["getup"] = [(i, w) for i, w in picks["getup"] if suite[i].name == "recovery_supine_000"]
    return {k: [(be.run(suite[i]), w) for i, w in v] for k, v in picks.items()}


def test_sole_of_the_stand_keyframe_is_on_the_floor(fk):
    m = mujoco.MjModel.from_xml_path(str(sdamp.ASSETS_DIR / "scene.xml"))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "stand"))
    tr = _track_of_data([d.qpos.copy()], [d.qvel.copy()], m)
    sole, pos = fk(tr)
    np.testing.assert_allclose(sole, 0.0, atol=2e-3)  # the keyframe's height is found from the feet
    mujoco.mj_kinematics(m, d)
    np.testing.assert_allclose(pos[0], d.site_xpos[[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, n)
                                                    for n in ("left_foot", "right_foot")]], atol=1e-12)


def _track_of_data(qpos_rows, qvel_rows, m) -> S.PoseTrack:
    """A PoseTrack from scene qpos/qvel rows, joints read by name."""
    jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in g1.JOINT_NAMES]
    qa, da = m.jnt_qposadr[jid], m.jnt_dofadr[jid]
    q, v = np.asarray(qpos_rows), np.asarray(qvel_rows)
    return S.PoseTrack(50.0, q[:, 0:3], q[:, 3:7], q[:, qa], v[:, da])


@needs_clips
def test_references_have_their_documented_gaits(refs):
    walk, run, up = refs["walk"], refs["run"], refs["getup"]
    assert walk.clip == "walk1_subject1" and run.clip == "run1_subject2" and up.clip == "fallAndGetUp2_subject2"
    assert 0.3 < walk.speed_mps < 0.7 and S.RUN_MIN_SPEED_MPS <= run.speed_mps < 2.6
    assert walk.samples >= 20 * 50 and run.samples >= 20 * 50 and up.samples >= 5 * 50
    # by the kinematic rule: walking never leaves the ground, running flies
    assert walk.figures["flight_fraction"] < 0.01 < 0.1 < run.figures["flight_fraction"]
    assert walk.figures["double_support_fraction"] > 0.2 > run.figures["double_support_fraction"]
    assert walk.figures["strides"] >= 20 and run.figures["strides"] >= 20
    cfg = CriteriaCfg()
    for tr in up.tracks:  # fallen at the first frame, standing at the last
        gate = abs(projected_gravity(tr.base_quat_wxyz[0])[2] + 1.0)
        assert tr.base_pos_w[0, 2] < cfg.fall_height_m or gate > cfg.gate_threshold
        assert tr.base_pos_w[-1, 2] >= cfg.stand_height_m


@needs_policy
def test_kinematic_contact_agrees_with_the_touch_sensors_on_the_policy_walk(policy_runs, fk):
    """Measured 93 % of the foot samples at 0.5 m/s: the rule counts an unloaded sole that skims
    the floor slowly as contact, the sensors do not. 90 % is the floor this test holds."""
    (r, (t0, t1)), = policy_runs["walk"]
    tr = S.track_of_rollout(r, t0, t1)
    sole, pos = fk(tr)
    c = S.foot_contact(sole, pos, tr.rate_hz)
    m = (r.t_s >= t0 - 1e-9) & (r.t_s < t1 - 1e-9)
    assert np.mean(c == r.foot_contact[m]) >= 0.9


def _frozen_arms(features: np.ndarray, arm_pos: np.ndarray) -> np.ndarray:
    out = features.copy()
    idx = np.array([g1.JOINT_NAMES.index(j) for j in S.ARM_JOINTS])
    out[:, idx] = arm_pos
    out[:, 29 + idx] = 0.0
    return out


def _random_action_track(seconds: float = 4.0, seed: int = 0) -> S.PoseTrack:
    """scene.xml from the stand keyframe; every 0.02 s a random target default + ACTION_SCALE *
    U(-1, 1) (an untrained policy's action), held by the plant's PD clip(kp (q_des - q) - kd dq,
    +-effort) every physics step, as the python backend does."""
    m = mujoco.MjModel.from_xml_path(str(sdamp.ASSETS_DIR / "scene.xml"))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "stand"))
    jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in g1.JOINT_NAMES]
    act = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in g1.JOINT_NAMES]
    qa, da = m.jnt_qposadr[jid], m.jnt_dofadr[jid]
    lo, hi = m.jnt_range[jid].T
    rng = np.random.default_rng(seed)
    decimation = int(round(0.02 / m.opt.timestep))
    qs, vs = [], []
    for _ in range(int(round(seconds * 50))):
        qs.append(d.qpos.copy())
        vs.append(d.qvel.copy())
        q_des = np.clip(g1.DEFAULT_JOINT_POS + g1.ACTION_SCALE * rng.uniform(-1.0, 1.0, 29), lo, hi)
        for _ in range(decimation):
            d.ctrl[act] = np.clip(g1.KP * (q_des - d.qpos[qa]) - g1.KD * d.qvel[da], -g1.EFFORT_LIMIT, g1.EFFORT_LIMIT)
            mujoco.mj_step(m, d)
    return _track_of_data(qs, vs, m)


@pytest.mark.parametrize("regime", ["walk", "run"])
def test_clip_itself_scores_below_frozen_arms_below_random_actions(regime, refs, policy_runs):
    """All three scored against the same half B of the reference (``self_split``):
    (a) half A scores below 0.2, i.e. closer than a copy of B with every feature shifted by 0.2
        spreads (exactly 0.2, test_clip_distance_of_every_feature_shifted_by_c_spreads_is_c);
        measured 0.11 (walk), 0.12 (run);
    (b) half A with the arms frozen at the shipped policy's median arm pose of its 0.5 m/s walk
        (arms at the torso), velocities 0, scores at least twice (a) and above 0.2: measured 0.66, 1.55;
    (c) 4 s of random actions from the stand pose (it falls) scores above (b): measured 2.49, 1.92.
    """
    a, b = S.self_split(refs[regime].tracks)
    fa = np.concatenate([t.features() for t in a])
    fb = np.concatenate([t.features() for t in b])
    (r, (t0, t1)), = policy_runs["walk"]
    walk = S.track_of_rollout(r, t0, t1)
    arms = np.median(walk.joint_pos[:, [g1.JOINT_NAMES.index(j) for j in S.ARM_JOINTS]], axis=0)
    d_self = S.clip_distance(fa, fb)
    d_frozen = S.clip_distance(_frozen_arms(fa, arms), fb)
    d_random = S.clip_distance(_random_action_track().features(), fb)
    assert d_self < 0.2 < d_frozen and 2.0 * d_self < d_frozen < d_random
    per = S.group_means(S.feature_distances(_frozen_arms(fa, arms), fb))
    assert max(per, key=per.get) == "joint_pos_arms"


# --- the section ------------------------------------------------------------------------------

def _no_nan(x) -> bool:
    json.dumps(x, allow_nan=False)
    return True


@needs_policy
def test_section_of_the_shipped_policy(policy_runs, refs, fk):
    t = time.perf_counter()
    sec = S.style_section(policy_runs, refs, fk=fk)
    assert time.perf_counter() - t < 10.0
    assert set(sec) == set(S.REGIMES) and _no_nan(sec)
    for regime in ("walk", "run"):
        e = sec[regime]
        assert e["clip"] == refs[regime].clip and e["clip_speed_mps"] == refs[regime].speed_mps
        assert e["trials"] == [policy_runs[regime][0][0].name] and e["samples"] > 100
        assert abs(e["cmd_vx_mps"] - e["clip_speed_mps"]) <= 0.5
        # the policy is no copy of the clip: farther than the clip from itself
        assert e["clip_distance"] > e["clip_self_distance"]
        assert set(e["per_group"]) == set(S.GROUPS) and len(e["worst_features"]) == S.WORST_FEATURES
        w = [x["distance"] for x in e["worst_features"]]
        assert w == sorted(w, reverse=True)
        assert set(e["figures"]["policy"]) == set(S.FIGURE_KEYS) == set(e["figures"]["clip"])
    assert sec["getup"]["samples"] > 0 and sec["getup"]["cmd_vx_mps"] is None


@needs_clips
def test_regimes_without_a_usable_rollout_are_null(refs, fk):
    n = 30
    z3 = np.zeros((n, 3))
    bare = Rollout(name="no_joints", t_s=np.arange(n) * 0.02, base_pos_w=z3 + [0, 0, 0.75],
                   base_quat_wxyz=np.tile([1.0, 0, 0, 0], (n, 1)), base_lin_vel_w=z3, base_ang_vel_b=z3,
                   foot_contact=np.ones((n, 2), bool), foot_pos_w=np.zeros((n, 2, 3)), cmd=z3, cmd_requested=z3,
                   mode=np.zeros(n, int), fsm_state=np.zeros(n, int))
    sec = S.style_section({"walk": [(bare, None)], "run": []}, refs, fk=fk)
    assert _no_nan(sec)
    for regime in S.REGIMES:
        e = sec[regime]
        assert e["clip_distance"] is None and e["per_group"] is None and e["worst_features"] == []
        assert e["samples"] == 0 and e["figures"]["policy"] is None and e["trials"] == []
        assert e["figures"]["clip"]["samples"] == refs[regime].samples


@needs_policy
def test_twenty_trials_take_seconds(policy_runs, refs, fk):
    """~20 trials: the walk and run windows ten times each, and ten get-ups."""
    trials = {k: v * 10 for k, v in policy_runs.items()}
    t = time.perf_counter()
    S.style_section(trials, refs, fk=fk)
    assert time.perf_counter() - t < 20.0
