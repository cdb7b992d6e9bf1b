"""Motion library: CSV loading and validation, resampling, velocities, AMP features, transitions,
fetch and the tools/motions.py CLI. Oracles: hand-derived kinematics of synthetic clips, MuJoCo's
own kinematics (mj_forward, mj_objectVelocity), the dataset's published hashes and measured gate
fractions."""

from __future__ import annotations

import contextlib
import functools
import io
import http.server
import math
import shutil
import subprocess
import sys
import threading
import types
from pathlib import Path

import mujoco
import numpy as np
import pytest

import motions as motions_cli  # tools/motions.py
import sdamp
from env_helpers import real_clip_dir
from sdamp.motions import (CLIP_NAMES, CLIP_SHA256, FEATURE_DIM, FEATURE_LAYOUT, GRAVITY_Z_INDEX, KEY_BODIES,
                           MotionFormatError, MotionLibrary, amp_features, default_data_dir, finite_difference_qvel,
                           gate_signal, key_body_ids, key_body_pos_b, key_body_pos_b_from_data,
                           key_body_pos_b_from_xpos, lift_features, load_csv, load_model, model_info, projected_gravity, resample)
from sdamp.motions.dataset import DATASET_JOINT_NAMES, SOURCE_FPS
from sdamp.motions.model import MODEL_PATH
from sdamp.robot import g1

ROOT = Path(__file__).resolve().parents[2]
TOOL = ROOT / "tools" / "motions.py"
FPS = SOURCE_FPS


REAL = real_clip_dir()
needs_real = pytest.mark.skipif(REAL is None, reason="reference clips absent: neither motions/data/ "
                                "(tools/motions.py fetch) nor ../shared/motions/lafan1_g1 has the three CSVs")


@pytest.fixture(scope="module")
def model():
    return load_model()


@pytest.fixture(scope="module")
def info(model):
    return model_info(model, MODEL_PATH)


def _qz(a):
    return np.stack([np.cos(a / 2), np.zeros_like(a), np.zeros_like(a), np.sin(a / 2)], -1)


def _qy(a):
    return np.stack([np.cos(a / 2), np.zeros_like(a), np.sin(a / 2), np.zeros_like(a)], -1)


def _qmul(a, b):
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw], -1)


class Synthetic:
    """Root moving at constant world velocity V_W, yaw at constant world rate R about z on top of a
    fixed pitch TILT (q(t) = Rz(PSI0 + R t) Ry(TILT)), joints linear in time: q_j(t) = default_j + B_j (t - 1).

    Hand-derived, for every t: v_b = Ry(TILT)^T Rz(psi)^T V_W; w_b = R (-sin TILT, 0, cos TILT);
    projected gravity = (sin TILT, 0, -cos TILT); joint velocities = B.
    """

    V_W = np.array([0.6, -0.2, 0.01])
    P0 = np.array([0.1, -0.3, 0.75])
    PSI0, R, TILT = 0.3, 0.8, 0.3
    B = 0.05 * np.linspace(-1.0, 1.0, g1.NUM_JOINTS)   # rad/s, dataset order

    @classmethod
    def pos(cls, t):
        return cls.P0 + cls.V_W * t[:, None]

    @classmethod
    def quat_wxyz(cls, t):
        return _qmul(_qz(cls.PSI0 + cls.R * t), _qy(np.full_like(t, cls.TILT)))

    @classmethod
    def joints(cls, t):
        return g1.DEFAULT_JOINT_POS + cls.B * (t[:, None] - 1.0)

    @classmethod
    def rows(cls, n=61, fps=FPS):
        t = np.arange(n) / fps
        q = cls.quat_wxyz(t)
        return np.concatenate([cls.pos(t), q[:, [1, 2, 3, 0]], cls.joints(t)], axis=1)

    @classmethod
    def lin_vel_b(cls, t):
        psi = cls.PSI0 + cls.R * t
        c, s = np.cos(psi), np.sin(psi)
        ux, uy, uz = c * cls.V_W[0] + s * cls.V_W[1], -s * cls.V_W[0] + c * cls.V_W[1], np.full_like(t, cls.V_W[2])
        ct, st = math.cos(cls.TILT), math.sin(cls.TILT)
        return np.stack([ct * ux - st * uz, uy, st * ux + ct * uz], -1)

    @classmethod
    def ang_vel_b(cls):
        return cls.R * np.array([-math.sin(cls.TILT), 0.0, math.cos(cls.TILT)])


def write_csv(path: Path, rows: np.ndarray) -> Path:
    path.write_text("".join(",".join(repr(float(v)) for v in r) + "\n" for r in rows))
    return path


def run_tool_process(*args):
    """tools/motions.py in a child process: exit status, stdout, stderr."""
    return subprocess.run([sys.executable, str(TOOL), *map(str, args)], capture_output=True, text=True, timeout=120)


def run_tool(*args):
    """tools/motions.py's main() in this process (saves the interpreter start-up): same fields."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = motions_cli.main([str(a) for a in args])
    return types.SimpleNamespace(returncode=code, stdout=out.getvalue(), stderr=err.getvalue())


def test_synthetic_clip_round_trips_csv_to_hand_derived_features(tmp_path, model, info):
    write_csv(tmp_path / "synthetic.csv", Synthetic.rows())
    lib = MotionLibrary(tmp_path, clips=("synthetic",))
    c = lib["synthetic"]
    t = np.arange(c.num_frames) / 50.0
    assert c.num_frames == 101  # 2 s at 50 Hz, both ends included
    f = c.features
    L = FEATURE_LAYOUT
    np.testing.assert_allclose(f[:, L["base_height"]][:, 0], Synthetic.P0[2] + Synthetic.V_W[2] * t, atol=1e-12)
    g = np.array([math.sin(Synthetic.TILT), 0.0, -math.cos(Synthetic.TILT)])
    np.testing.assert_allclose(f[:, L["projected_gravity"]], np.broadcast_to(g, (t.size, 3)), atol=1e-12)
    np.testing.assert_allclose(f[:, L["base_lin_vel_b"]], Synthetic.lin_vel_b(t), atol=1e-9)
    np.testing.assert_allclose(f[:, L["base_ang_vel_b"]], np.broadcast_to(Synthetic.ang_vel_b(), (t.size, 3)),
                               atol=1e-9)
    model_of_dataset = info.index_of(DATASET_JOINT_NAMES)
    np.testing.assert_allclose(f[:, L["joint_pos"]][:, model_of_dataset], Synthetic.joints(t), atol=1e-12)
    np.testing.assert_allclose(f[:, L["joint_vel"]][:, model_of_dataset], np.broadcast_to(Synthetic.B, (t.size, 29)),
                               atol=1e-9)
    # Key bodies: forward kinematics of the analytic pose.
    joints_model_order = Synthetic.joints(t)[:, np.argsort(model_of_dataset)]
    qpos = np.concatenate([Synthetic.pos(t), Synthetic.quat_wxyz(t), joints_model_order], 1)
    np.testing.assert_allclose(f[:, L["key_body_pos_b"]], key_body_pos_b(model, qpos).reshape(t.size, -1), atol=1e-9)
    np.testing.assert_allclose(c.speed, np.hypot(*Synthetic.V_W[:2]), atol=1e-9)
    assert f.shape == (101, FEATURE_DIM)


def test_resampling_keeps_constant_velocity_and_yaw_rate(model):
    n = 91
    t30 = np.arange(n) / FPS
    rows = Synthetic.rows(n)
    qpos30 = np.concatenate([rows[:, 0:3], Synthetic.quat_wxyz(t30), rows[:, 7:]], 1)
    qvel30 = finite_difference_qvel(qpos30, FPS)
    qpos, qvel = resample(qpos30, qvel30, FPS, 50.0)
    t = np.arange(qpos.shape[0]) / 50.0
    assert qpos.shape == (151, 36) and qvel.shape == (151, 35)
    np.testing.assert_allclose(qpos[:, 0:3], Synthetic.pos(t), atol=1e-12)
    q_true = Synthetic.quat_wxyz(t)
    np.testing.assert_allclose(np.abs(np.sum(qpos[:, 3:7] * q_true, 1)), 1.0, atol=1e-12)  # slerp is exact here
    np.testing.assert_allclose(qpos[:, 7:], Synthetic.joints(t), atol=1e-12)
    np.testing.assert_allclose(qvel[:, 0:3], np.broadcast_to(Synthetic.V_W, (t.size, 3)), atol=1e-9)
    np.testing.assert_allclose(qvel[:, 3:6], np.broadcast_to(Synthetic.ang_vel_b(), (t.size, 3)), atol=1e-9)
    np.testing.assert_allclose(qvel[:, 6:], np.broadcast_to(Synthetic.B, (t.size, 29)), atol=1e-9)
    # Differencing the resampled 50 Hz poses gives the same velocities.
    np.testing.assert_allclose(finite_difference_qvel(qpos, 50.0), qvel, atol=1e-9)
    # MuJoCo integrates qvel (world linear, body angular) from frame k exactly onto frame k + 1.
    for k in range(0, t.size - 1, 10):
        q = qpos[k].copy()
        mujoco.mj_integratePos(model, q, qvel[k], 1.0 / 50.0)
        np.testing.assert_allclose(q[0:3], qpos[k + 1, 0:3], atol=1e-12)
        assert abs(np.dot(q[3:7], qpos[k + 1, 3:7])) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(q[7:], qpos[k + 1, 7:], atol=1e-12)


def test_body_frame_angular_velocity_of_a_constant_body_rate():
    w_b = np.array([0.7, -0.4, 1.1])  # rad/s about fixed body axes: q(t) = q0 exp(w_b t)
    t = np.arange(40) / FPS
    angle = np.linalg.norm(w_b) * t
    axis = w_b / np.linalg.norm(w_b)
    q = _qmul(np.broadcast_to(_qy(np.array(0.4)), (t.size, 4)),
              np.concatenate([np.cos(angle / 2)[:, None], np.sin(angle / 2)[:, None] * axis], 1))
    qpos = np.concatenate([np.zeros((t.size, 3)), q, np.zeros((t.size, 29))], 1)
    np.testing.assert_allclose(finite_difference_qvel(qpos, FPS)[:, 3:6], np.broadcast_to(w_b, (t.size, 3)), atol=1e-9)


def test_joints_are_mapped_by_name_into_a_model_with_another_order(tmp_path, info):
    import xml.etree.ElementTree as ET

    tree = ET.parse(MODEL_PATH)
    pelvis = next(b for b in tree.iter("body") if b.get("name") == g1.BASE_BODY)
    children = [b for b in pelvis if b.tag == "body"]
    for b in children:
        pelvis.remove(b)
    for b in reversed(children):  # torso and arms first, then the right leg, then the left leg
        pelvis.append(b)
    permuted_path = tmp_path / "permuted.xml"
    tree.write(permuted_path)
    permuted = load_model(permuted_path)
    pinfo = model_info(permuted, permuted_path)
    assert pinfo.joint_names != g1.JOINT_NAMES and sorted(pinfo.joint_names) == sorted(g1.JOINT_NAMES)
    clip_dir = tmp_path / "clips"
    clip_dir.mkdir()
    write_csv(clip_dir / "synthetic.csv", Synthetic.rows())
    a = MotionLibrary(clip_dir, clips=("synthetic",))["synthetic"]
    b = MotionLibrary(clip_dir, clips=("synthetic",), model_path=permuted_path)["synthetic"]
    perm = info.index_of(pinfo.joint_names)  # model-order index in the project MJCF of each permuted joint
    np.testing.assert_allclose(b.qpos[:, 7:], a.qpos[:, 7 + perm], atol=0)
    L = FEATURE_LAYOUT
    np.testing.assert_allclose(b.features[:, L["key_body_pos_b"]], a.features[:, L["key_body_pos_b"]], atol=1e-12)


def test_limit_violations_are_counted_and_clipped_only_when_asked(tmp_path, info):
    rows = Synthetic.rows()
    j = DATASET_JOINT_NAMES.index("left_knee_joint")
    lo = info.joint_range[info.index_of(["left_knee_joint"])[0], 0]
    rows[[10, 11, 12], 7 + j] = lo - np.array([0.02, 0.1, 0.05])
    path = write_csv(tmp_path / "over.csv", rows)
    k = info.index_of(["left_knee_joint"])[0]
    clip = load_csv(path, info)
    assert clip.limits.frames_over[k] == 3 and clip.limits.frames_any == 3 and clip.limits.joints_over == 1
    assert clip.limits.max_excess[k] == pytest.approx(0.1, abs=1e-12)
    assert clip.qpos[11, 7 + k] == pytest.approx(lo - 0.1)
    clipped = load_csv(path, info, clip_to_limits=True)
    assert clipped.qpos[10:13, 7 + k].tolist() == [lo, lo, lo] and clipped.limits.frames_over[k] == 3


def test_wxyz_quaternion_is_detected_not_loaded(tmp_path, info):
    rows = Synthetic.rows()
    rows[:, 3:7] = rows[:, [6, 3, 4, 5]]  # now w, x, y, z
    path = write_csv(tmp_path / "wxyz.csv", rows)
    with pytest.raises(MotionFormatError, match=r"w,x,y,z order"):
        load_csv(path, info)
    ok = load_csv(write_csv(tmp_path / "xyzw.csv", Synthetic.rows()), info)
    explicit = load_csv(path, info, quat_order="wxyz")
    np.testing.assert_allclose(explicit.qpos, ok.qpos, atol=1e-15)


@needs_real
def test_real_clip_reordered_to_wxyz_is_detected(tmp_path, info):
    rows = np.loadtxt(REAL / "walk1_subject1.csv", delimiter=",", max_rows=900)
    rows[:, 3:7] = rows[:, [6, 3, 4, 5]]
    result = run_tool("check", write_csv(tmp_path / "walk_wxyz.csv", rows))
    assert result.returncode == 2 and "w,x,y,z order" in result.stderr and "walk_wxyz.csv" in result.stderr


@pytest.mark.parametrize("defect, where", [
    ("35 columns", "row 5, column 36"),
    ("nan", "row 7, column 10"),
    ("non-unit quaternion", "row 3, column 4"),
    ("root jump", "row 8, column 1"),
    ("not a number", "row 2, column 1"),
    ("one row", "1 row"),
])
def test_bad_file_exits_2_naming_file_row_and_column(tmp_path, defect, where):
    rows = Synthetic.rows()
    lines = [",".join(repr(float(v)) for v in r) for r in rows]
    if defect == "35 columns":
        lines[4] = ",".join(lines[4].split(",")[:35])
    elif defect == "nan":
        f = lines[6].split(",")
        f[9] = "nan"
        lines[6] = ",".join(f)
    elif defect == "non-unit quaternion":
        rows[2, 3:7] *= 1.1
        lines[2] = ",".join(repr(float(v)) for v in rows[2])
    elif defect == "root jump":
        rows[7:, 0] += 1.0
        lines = [",".join(repr(float(v)) for v in r) for r in rows]
    elif defect == "not a number":
        lines[1] = "x" + lines[1]
    else:
        lines = lines[:1]
    path = tmp_path / "bad.csv"
    path.write_text("\n".join(lines) + "\n")
    result = (run_tool_process if defect == "35 columns" else run_tool)("check", path)
    assert result.returncode == 2, result.stderr
    assert str(path) in result.stderr and where in result.stderr, result.stderr
    assert "Traceback" not in result.stderr


def test_transitions_never_cross_a_clip_boundary(tmp_path):
    write_csv(tmp_path / "a.csv", Synthetic.rows(31))
    rows_b = Synthetic.rows(46)
    rows_b[:, 2] -= 0.1   # a lower pelvis: every feature row of b differs from every row of a
    write_csv(tmp_path / "b.csv", rows_b)
    lib = MotionLibrary(tmp_path, clips=("a", "b"))
    rng = np.random.default_rng(0)
    for name in ("a", "b"):
        c = lib[name]
        full = lib.transitions(name)
        assert full.state.shape == (c.num_frames - 1, FEATURE_DIM)
        np.testing.assert_array_equal(full.next_state, c.features[1:].astype(np.float32))
        batch = lib.sample_transitions(name, 5000, rng)
        assert batch.frame.max() == c.num_frames - 2   # the last frame is never an s_t
        np.testing.assert_array_equal(batch.state, c.features[batch.frame].astype(np.float32))
        np.testing.assert_array_equal(batch.next_state, c.features[batch.frame + 1].astype(np.float32))
        np.testing.assert_array_equal(batch.gate, gate_signal(c.features[batch.frame]).astype(np.float32))
        height = batch.next_state[:, FEATURE_LAYOUT["base_height"].start]
        other = lib["b" if name == "a" else "a"].features[:, 0].astype(np.float32)
        assert not np.isin(height, other).any()


def test_default_data_dir_follows_the_environment(tmp_path, monkeypatch):
    write_csv(tmp_path / "a.csv", Synthetic.rows())
    monkeypatch.setenv("SDAMP_MOTIONS_DATA", str(tmp_path))
    assert MotionLibrary(clips=("a",)).data_dir == tmp_path
    monkeypatch.delenv("SDAMP_MOTIONS_DATA")
    assert default_data_dir() == sdamp.MOTIONS_DATA_DIR
    with pytest.raises(FileNotFoundError, match="b.csv"):
        MotionLibrary(tmp_path, clips=("a", "b"))


def test_sample_states_respects_speed_range(tmp_path):
    write_csv(tmp_path / "a.csv", Synthetic.rows())
    lib = MotionLibrary(tmp_path, clips=("a",))
    s = lib.sample_states("a", 100, np.random.default_rng(1), speed_range=(0.0, 1.0))
    assert s.qpos.shape == (100, 36) and s.qvel.shape == (100, 35)
    np.testing.assert_array_equal(s.qpos, lib["a"].qpos[s.frame])
    with pytest.raises(ValueError, match="no frame with planar speed"):
        lib.sample_states("a", 1, np.random.default_rng(1), speed_range=(2.0, 3.0))


def test_sample_states_draws_only_the_given_frames(tmp_path):
    write_csv(tmp_path / "a.csv", Synthetic.rows())
    lib = MotionLibrary(tmp_path, clips=("a",))
    s = lib.sample_states("a", 200, np.random.default_rng(1), frames=np.array([3, 7]))
    assert set(s.frame.tolist()) == {3, 7}
    np.testing.assert_array_equal(s.qpos, lib["a"].qpos[s.frame])
    with pytest.raises(ValueError, match="no frame among the 1 given"):
        lib.sample_states("a", 1, np.random.default_rng(1), frames=np.array([10**6]))


def test_seconds_to_stand_hand_derived():
    """Heights 0.2 0.2 0.7 0.7 0.7 0.2 0.7 0.7(tilted 30 deg) 0.7 at 1 Hz, standing = >= 0.65 m and
    <= 25 deg held 2 s (or to the clip's end). Standing for good: frames 2 and 3 (a run of 3 and
    2), frame 8 (stands to the end); not 4 (a run of 1), not 6 (next is tilted), not 7 (tilted).
    So: 2 1 0 0 4 3 2 1 0."""
    from dataclasses import replace

    from sdamp.eval.metrics import tilt_rad
    from sdamp.robot.standing import CriteriaCfg, seconds_to_stand

    def to_stand(qpos, rate_hz, hold_s):
        cfg = replace(CriteriaCfg(), stand_height_m=0.65, stand_tilt_deg=25.0, stand_hold_s=hold_s)
        return seconds_to_stand(qpos[:, 2], tilt_rad(qpos[:, 3:7]), rate_hz, cfg)

    h = np.array([0.2, 0.2, 0.7, 0.7, 0.7, 0.2, 0.7, 0.7, 0.7])
    qpos = np.zeros((h.size, 7))
    qpos[:, 2], qpos[:, 3] = h, 1.0
    a = np.radians(30.0)
    qpos[7, 3:7] = [np.cos(a / 2), np.sin(a / 2), 0.0, 0.0]
    out = to_stand(qpos, 1.0, 2.0)
    np.testing.assert_array_equal(out, [2, 1, 0, 0, 4, 3, 2, 1, 0])
    qpos[8, 2] = 0.2   # the clip never stands again after frame 3
    assert np.isinf(to_stand(qpos, 1.0, 2.0)[4:]).all()
    np.testing.assert_array_equal(to_stand(qpos, 2.0, 1.0)[:4], [1.0, 0.5, 0.0, 0.0])


def test_projected_gravity_matches_mujoco_and_torch(model):
    import torch

    rng = np.random.default_rng(3)
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    for qi, gi in zip(q, projected_gravity(q)):
        np.testing.assert_allclose(gi, _mat(qi).T @ [0.0, 0.0, -1.0], atol=1e-14)
    np.testing.assert_allclose(projected_gravity(torch.from_numpy(q)).numpy(), projected_gravity(q), atol=1e-15)
    qpos = np.concatenate([rng.normal(size=(50, 3)), q, rng.normal(size=(50, 29))], 1)
    qvel = rng.normal(size=(50, 35))
    kb = rng.normal(size=(50, len(KEY_BODIES), 3))
    ref = amp_features(qpos, qvel, kb)
    got = amp_features(torch.from_numpy(qpos), torch.from_numpy(qvel), torch.from_numpy(kb))
    np.testing.assert_allclose(got.numpy(), ref, atol=1e-14)
    np.testing.assert_array_equal(ref[:, GRAVITY_Z_INDEX], projected_gravity(q)[:, 2])
    pos_w, base = rng.normal(size=(50, 4, 3)), rng.normal(size=(50, 3))
    rel = key_body_pos_b_from_xpos(pos_w, base, q)
    mats = np.stack([_mat(qi) for qi in q])
    np.testing.assert_allclose(rel, np.einsum("nji,nkj->nki", mats, pos_w - base[:, None]), atol=1e-14)
    rel_t = key_body_pos_b_from_xpos(torch.from_numpy(pos_w), torch.from_numpy(base), torch.from_numpy(q))
    np.testing.assert_allclose(rel_t.numpy(), rel, atol=1e-14)


def _mat(q_wxyz):
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, q_wxyz)
    return mat.reshape(3, 3)


def _env_features(model, data, ids, qpos, qvel):
    data.qpos[:] = qpos
    data.qvel[:] = qvel
    mujoco.mj_forward(model, data)
    key_bodies = key_body_pos_b_from_data(model, data, ids)
    return amp_features(data.qpos[None].copy(), data.qvel[None].copy(), key_bodies[None])[0]


@pytest.fixture(scope="module")
def real_library():
    """The three reference clips, or None where they are absent (tests using them are needs_real)."""
    return MotionLibrary(REAL) if REAL is not None else None


def test_clip_features_equal_features_of_an_mjdata_set_to_the_frame(tmp_path, model, real_library):
    write_csv(tmp_path / "s.csv", Synthetic.rows())
    clips = [MotionLibrary(tmp_path, clips=("s",))["s"]]
    if REAL is not None:
        clips += [real_library[CLIP_NAMES[2]]]
    data = mujoco.MjData(model)
    ids = key_body_ids(model)
    base = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, g1.BASE_BODY)
    L = FEATURE_LAYOUT
    for c in clips:
        for i in np.linspace(0, c.num_frames - 1, 25).astype(int):
            f = _env_features(model, data, ids, c.qpos[i], c.qvel[i])
            np.testing.assert_allclose(f, c.features[i], atol=1e-12, rtol=0)
            # MuJoCo's own velocity of the pelvis frame (XBODY: body origin, local axes; [angular, linear]).
            vel = np.zeros(6)
            mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_XBODY, base, vel, 1)
            np.testing.assert_allclose(c.features[i, L["base_lin_vel_b"]], vel[3:], atol=1e-10)
            np.testing.assert_allclose(c.features[i, L["base_ang_vel_b"]], vel[:3], atol=1e-10)
            g = data.xmat[base].reshape(3, 3).T @ [0.0, 0.0, -1.0]
            np.testing.assert_allclose(c.features[i, L["projected_gravity"]], g, atol=1e-12)


def test_lifted_features_equal_features_of_the_raised_clip(tmp_path, model):
    write_csv(tmp_path / "s.csv", Synthetic.rows())
    c = MotionLibrary(tmp_path, clips=("s",))["s"]
    L, m = FEATURE_LAYOUT, c.num_frames
    lift = 0.03 * (1 + np.sin(np.arange(m) * 0.7))  # a lift that changes every frame
    # Parity with amp_features of the raised poses, whose world z velocity gains the lift's rate.
    qpos, qvel = c.qpos.copy(), c.qvel.copy()
    qpos[:, 2] += lift
    qvel[:, 2] += np.gradient(lift, 1.0 / c.rate_hz)
    want = amp_features(qpos, qvel, key_body_pos_b(model, qpos))
    np.testing.assert_allclose(lift_features(c.features, lift, c.rate_hz), want, atol=1e-12, rtol=0)
    # Hand-derived: a constant 5 cm lift moves base_height only.
    out = lift_features(c.features, np.full(m, 0.05), c.rate_hz)
    np.testing.assert_allclose(out[:, L["base_height"]], c.features[:, L["base_height"]] + 0.05, atol=1e-15)
    keep = np.ones(FEATURE_DIM, bool)
    keep[L["base_height"]] = False
    assert np.array_equal(out[:, keep], c.features[:, keep])
    # An upright frame (g_b = 0 0 -1) on a lift rising 1 cm per 1/50 s gains vz_b = 0.5 m/s.
    f = np.zeros((3, FEATURE_DIM))
    f[:, L["projected_gravity"]] = [0.0, 0.0, -1.0]
    out = lift_features(f, np.array([0.0, 0.01, 0.02]), 50.0)
    np.testing.assert_allclose(out[:, L["base_lin_vel_b"]], [[0, 0, 0.5]] * 3, atol=1e-12)
    with pytest.raises(ValueError, match="lift_m"):
        lift_features(c.features, lift[:-1], c.rate_hz)
    with pytest.raises(ValueError, match="features"):
        lift_features(c.features[:, :5], lift, c.rate_hz)


@needs_real
def test_real_clips_gate_fractions(real_library):
    walk, run, fall = (real_library[n] for n in CLIP_NAMES)
    assert np.all(walk.source_gate <= 0.6) and np.all(walk.gate <= 0.6)
    assert np.all(run.source_gate <= 0.6) and np.all(run.gate <= 0.6)
    assert np.mean(fall.source_gate > 0.6) == pytest.approx(0.286, abs=0.005)
    assert fall.source_gate.size == 4918 and walk.source_gate.size == 7840 and run.source_gate.size == 7135
    assert walk.speed.mean() == pytest.approx(0.5, abs=0.05) and run.speed.mean() == pytest.approx(1.2, abs=0.05)


@needs_real
def test_check_prints_a_table_and_exits_0():
    result = run_tool("check", REAL)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0].split()[:2] == ["clip", "frames@30fps"]
    rows = {l.split()[0]: l.split() for l in lines[1:4]}
    assert rows["walk1_subject1"][1] == "7840" and rows["fallAndGetUp2_subject2"][7] == "0.2857"


def test_feature_cache_is_used_when_valid_and_rebuilt_when_inputs_change(tmp_path):
    clip_dir = tmp_path / "clips"
    clip_dir.mkdir()
    for k, n in enumerate(CLIP_NAMES):
        write_csv(clip_dir / f"{n}.csv", Synthetic.rows(31 + 10 * k))
    cache = tmp_path / "features.npz"
    result = run_tool("features", clip_dir, "--out", cache)
    assert result.returncode == 0, result.stderr
    with np.load(cache) as z:
        assert int(z["feature_names"].size) == FEATURE_DIM
        assert '"projected_gravity": [1, 4]' in str(z["feature_layout_json"])
    cached = MotionLibrary(clip_dir, cache=cache)
    assert cached.loaded_from_cache
    fresh = MotionLibrary(clip_dir)
    assert fresh.cache_key == cached.cache_key and not fresh.loaded_from_cache
    for n in CLIP_NAMES:
        for k in ("qpos", "qvel", "features", "gate", "speed", "source_gate"):
            np.testing.assert_array_equal(getattr(cached[n], k), getattr(fresh[n], k))
    write_csv(clip_dir / f"{CLIP_NAMES[0]}.csv", Synthetic.rows(25))
    changed = MotionLibrary(clip_dir, cache=cache)
    assert not changed.loaded_from_cache and changed[CLIP_NAMES[0]].source_gate.size == 25
    assert MotionLibrary(clip_dir, cache=cache).loaded_from_cache  # rewritten by the rebuild


def test_fetch_unreachable_url_exits_2_naming_the_file(tmp_path):
    result = run_tool("fetch", "--out", tmp_path / "out", "--url", "http://127.0.0.1:9/g1")
    assert result.returncode == 2
    assert "http://127.0.0.1:9/g1/walk1_subject1.csv" in result.stderr and "--from" in result.stderr
    assert not any((tmp_path / "out").iterdir())


def test_fetch_from_folder_rejects_absent_and_wrong_files(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    result = run_tool("fetch", "--from", src, "--out", tmp_path / "out")
    assert result.returncode == 2 and "walk1_subject1.csv: not found" in result.stderr
    for n in CLIP_NAMES:
        (src / f"{n}.csv").write_text("0\n")
    result = run_tool("fetch", "--from", src, "--out", tmp_path / "out")
    assert result.returncode == 2 and f"{src / 'walk1_subject1.csv'}: sha256" in result.stderr
    assert not (tmp_path / "out" / "walk1_subject1.csv").exists()


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


def test_download_verifies_hashes_from_a_local_server(tmp_path):
    served = tmp_path / "served" / "g1"
    served.mkdir(parents=True)
    for n in CLIP_NAMES:
        if REAL is not None:
            shutil.copyfile(REAL / f"{n}.csv", served / f"{n}.csv")
        else:
            (served / f"{n}.csv").write_text("0\n")
    (served / "run1_subject2.csv").write_bytes(b"tampered\n")
    handler = functools.partial(_QuietHandler, directory=str(served.parent))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        url = f"http://127.0.0.1:{server.server_address[1]}/g1/"
        result = run_tool("fetch", "--out", tmp_path / "out", "--url", url)
        first_bad = "run1_subject2.csv" if REAL is not None else "walk1_subject1.csv"
        assert result.returncode == 2 and f"{url}{first_bad}: sha256" in result.stderr, result.stderr
        assert "does not match" in result.stderr and not (tmp_path / "out" / first_bad).exists()
        if REAL is not None:
            assert "walk1_subject1.csv: downloaded" in result.stdout
            shutil.copyfile(REAL / "run1_subject2.csv", served / "run1_subject2.csv")
            assert run_tool("fetch", "--out", tmp_path / "out", "--url", url).returncode == 0
            again = run_tool("fetch", "--out", tmp_path / "out", "--url", "http://127.0.0.1:9/", "--quiet-if-present")
            assert again.returncode == 0 and len(again.stdout.splitlines()) == 1, again.stdout
    finally:
        server.shutdown()
        server.server_close()


@needs_real
def test_fetch_from_folder_then_quiet_second_run(tmp_path):
    out = tmp_path / "out"
    first = run_tool("fetch", "--from", REAL, "--out", out, "--quiet-if-present")
    assert first.returncode == 0 and len(first.stdout.splitlines()) == 3
    import hashlib

    for n in CLIP_NAMES:
        assert hashlib.sha256((out / f"{n}.csv").read_bytes()).hexdigest() == CLIP_SHA256[n]
    second = run_tool_process("fetch", "--from", REAL, "--out", out, "--quiet-if-present")
    assert second.returncode == 0 and second.stdout.splitlines() == [
        f"motions: 3 clips present in {out} (sha256 verified), nothing to do"]
