"""The evaluation's held-out start-pose bank (sdamp.eval.posebank): deterministic from an
evaluation seed, every pose a valid start, wider than training's flat starts, the file's errors
named; and training refusing the evaluation's seeds."""

from __future__ import annotations

import inspect
import json

import mujoco
import numpy as np
import pytest

import make_fallen_states
import make_pose_bank
from sdamp.config.env_cfg import ConfigError, EnvCfg, ResetCfg
from sdamp.config.train_cfg import smoke, to_rsl_rl_dict
from sdamp.envs import resets
from sdamp.envs.startpose import set_pose
from sdamp.eval import posebank
from sdamp.motions.dataset import RECOVERY_CLIP, clip_filename
from sdamp.motions.library import default_data_dir
from sdamp.motions.quat import projected_gravity
from sdamp.robot import g1
from sdamp.robot.gate import gate_signal
from sdamp.robot.seeds import EVAL_SEED_SETS, TRAINING_SEEDS
from sdamp.robot.standing import CriteriaCfg

PER_FAMILY = 3
DEV = EVAL_SEED_SETS["dev"].start
RELEASE = EVAL_SEED_SETS["release"].start
HAVE_CLIP = (default_data_dir() / clip_filename(RECOVERY_CLIP)).is_file()
FAMILIES = posebank.FAMILIES if HAVE_CLIP else tuple(f for f in posebank.FAMILIES if f != "clip_lying")
needs_clip = pytest.mark.skipif(not HAVE_CLIP, reason=f"{RECOVERY_CLIP}.csv absent (tools/motions.py fetch)")


@pytest.fixture(scope="module")
def model():
    return posebank.default_model()


@pytest.fixture(scope="module")
def bank(model):
    return posebank.make_bank(DEV, PER_FAMILY, model, families=FAMILIES)


def _ranges(model):
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in g1.JOINT_NAMES]
    return np.array([model.jnt_range[j] for j in ids]).T


def _contacts(model, data):
    """(deepest robot-floor, deepest robot-robot) penetration, m, read off data.contact."""
    con = data.contact[:data.ncon]
    on_floor = (model.geom_bodyid[con.geom1] == 0) | (model.geom_bodyid[con.geom2] == 0)
    depth = np.maximum(0.0, -con.dist)
    return (float(depth[on_floor].max(initial=0.0)), float(depth[~on_floor].max(initial=0.0)))


def test_same_seed_same_bank_other_seed_other_bank(model, bank):
    assert posebank.make_bank(DEV, PER_FAMILY, model, families=FAMILIES) == bank
    other = posebank.make_bank(DEV + 1, PER_FAMILY, model, families=FAMILIES)
    assert all(a.joint_pos != b.joint_pos and a.base_quat_wxyz != b.base_quat_wxyz for a, b in zip(bank, other))


def test_every_family_has_the_requested_count(bank):
    assert [p.family for p in bank] == [f for f in FAMILIES for _ in range(PER_FAMILY)]
    assert [p.index for p in bank] == list(range(PER_FAMILY)) * len(FAMILIES)


def test_every_pose_is_a_valid_start(model, bank):
    data = mujoco.MjData(model)
    lo, hi = _ranges(model)
    max_self = ResetCfg().rsi_max_self_penetration_m
    for p in bank:
        values = np.concatenate([p.base_pos_w, p.base_quat_wxyz, p.joint_pos])
        assert np.all(np.isfinite(values)), p
        assert abs(np.linalg.norm(p.base_quat_wxyz) - 1.0) < 1e-12, p
        q = np.array(p.joint_pos)
        assert np.all((q >= lo) & (q <= hi)), p
        set_pose(model, data, p.base_pos_w, p.base_quat_wxyz, p.joint_pos)
        floor, self_ = _contacts(model, data)
        assert floor == 0.0, (p.family, p.index, floor)
        assert self_ <= max_self, (p.family, p.index, self_)


def test_set_pose_writes_joints_by_name_clamps_and_zeroes_velocity(model):
    data = mujoco.MjData(model)
    data.qvel[:] = 1.0
    lo, hi = _ranges(model)
    q = 0.5 * (lo + hi)
    q[3] = hi[3] + 1.0
    set_pose(model, data, (0.1, 0.2, 0.3), (2.0, 0.0, 0.0, 0.0), q)
    knee = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, g1.JOINT_NAMES[3])
    assert data.qpos[model.jnt_qposadr[knee]] == hi[3]
    elbow = g1.JOINT_NAMES.index("right_elbow_joint")
    j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "right_elbow_joint")
    assert data.qpos[model.jnt_qposadr[j]] == q[elbow]
    assert np.array_equal(data.qpos[3:7], [1.0, 0.0, 0.0, 0.0]) and not data.qvel.any()
    with pytest.raises(ValueError, match="joint_pos_motor_order"):
        set_pose(model, data, (0, 0, 0), (1, 0, 0, 0), q[:28])
    with pytest.raises(ValueError, match="base_quat_wxyz"):
        set_pose(model, data, (0, 0, 0), (0, 0, 0, 0), q)


def test_drop_poses_start_at_least_the_lowest_lift_above_the_floor(model, bank):
    data = mujoco.MjData(model)
    lift_lo = posebank.BankCfg().drop_lift_m[0]
    for p in (p for p in bank if p.family == "drop"):
        lowered = np.array(p.base_pos_w) - (0.0, 0.0, lift_lo - 1e-6)
        set_pose(model, data, lowered, p.base_quat_wxyz, p.joint_pos)
        assert _contacts(model, data)[0] == 0.0, p.index


def test_flat_families_spread_their_joints_wider_than_training(bank):
    """Training's flat cache draws U(+-flat_joint_noise_rad) about the default (the default of
    resets.generate_fallen_states, which the env and make_fallen_states do not override); most
    of the bank's flat joint draws lie outside that box."""
    training = inspect.signature(resets.generate_fallen_states).parameters["flat_joint_noise_rad"].default
    dev = np.concatenate([np.abs(np.array(p.joint_pos) - g1.DEFAULT_JOINT_POS)
                          for p in bank if p.family.startswith("flat_")])
    assert dev.max() > 2.0 * training
    assert np.mean(dev > training) > 0.5


@needs_clip
def test_clip_lying_poses_are_down(bank):
    crit = CriteriaCfg()
    for p in (p for p in bank if p.family == "clip_lying"):
        g_z = projected_gravity(np.array([p.base_quat_wxyz]))[0, 2]
        assert p.base_pos_w[2] < crit.fall_height_m or gate_signal(g_z) > crit.gate_threshold, p.index


def test_make_bank_refuses_a_training_seed(model):
    for seed in (TRAINING_SEEDS.start, TRAINING_SEEDS.stop - 1, EVAL_SEED_SETS["dev"].stop):
        with pytest.raises(ValueError, match=rf"seed: {seed} is not an evaluation seed.*dev \[{DEV}, .*release"):
            posebank.make_bank(seed, 1, model, families=("drop",))
    with pytest.raises(ValueError, match="per_family"):
        posebank.make_bank(DEV, 0, model)


def test_save_load_round_trip_is_exact(tmp_path, bank):
    path = posebank.save_bank(tmp_path / "bank.json", bank, DEV)
    seed, poses = posebank.load_bank(path)
    assert seed == DEV and poses == bank
    doc = json.loads(path.read_text())
    assert doc["schema_version"] == posebank.SCHEMA_VERSION and doc["seed_set"] == "dev"
    assert doc["procedure"]["joint_noise_rad"] == posebank.BankCfg().joint_noise_rad


def _edit(doc, path, value):
    """Sets (or, value None, deletes) doc[path...]."""
    *head, last = path
    for k in head:
        doc = doc[k]
    if value is None:
        del doc[last]
    else:
        doc[last] = value


@pytest.mark.parametrize("path,value,field", [
    (("schema_version",), 2, "schema_version"),
    (("seed",), None, "seed: missing"),
    (("seed",), 5, "seed: 5 is not an evaluation seed"),
    (("joint_names",), list(reversed(g1.JOINT_NAMES)), "joint_names"),
    (("poses",), {}, "poses"),
    (("poses", 0, "joint_pos"), None, r"poses\[0\].joint_pos: missing"),
    (("poses", 0, "joint_pos"), [0.0] * 28, r"poses\[0\].joint_pos: expected a list of 29"),
    (("poses", 1, "base_pos_w"), [0.0, float("nan"), 0.3], r"poses\[1\].base_pos_w: not all finite"),
    (("poses", 1, "family"), "handstand", r"poses\[1\].family: 'handstand'"),
    (("poses", 2, "base_quat_wxyz"), [1.1, 0.0, 0.0, 0.0], r"poses\[2\].base_quat_wxyz: norm"),
    (("poses", 2, "joint_pos", 3), 4.0, r"poses\[2\].joint_pos\[3\] \(left_knee_joint\): 4.0 outside"),
    (("poses", 0, "index"), -1, r"poses\[0\].index"),
])
def test_load_bank_names_the_field_of_each_defect(tmp_path, bank, path, value, field):
    good = posebank.save_bank(tmp_path / "good.json", bank[:3], DEV)
    doc = json.loads(good.read_text())
    _edit(doc, path, value)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(posebank.PoseBankError, match=rf"{bad}: {field}"):
        posebank.load_bank(bad)


def test_load_bank_refuses_a_file_that_is_not_json(tmp_path):
    bad = tmp_path / "bank.json"
    bad.write_text("{poses: ")
    with pytest.raises(posebank.PoseBankError, match=rf"{bad}: not a readable JSON"):
        posebank.load_bank(bad)
    with pytest.raises(posebank.PoseBankError, match="not a readable JSON"):
        posebank.load_bank(tmp_path / "absent.json")


def test_make_pose_bank_tool(tmp_path, capsys):
    assert make_pose_bank.main(["--seed", str(TRAINING_SEEDS.start)]) == 2
    assert "--seed" in capsys.readouterr().err
    assert make_pose_bank.main(["--seed", str(RELEASE), "--per-family", "0"]) == 2
    assert "--per-family" in capsys.readouterr().err
    out = tmp_path / "bank.json"
    if HAVE_CLIP:
        assert make_pose_bank.main(["--seed", str(RELEASE), "--per-family", "1", "--out", str(out)]) == 0
        text = capsys.readouterr().out
        assert all(f in text for f in posebank.FAMILIES) and "redraws" in text
        seed, poses = posebank.load_bank(out)
        assert seed == RELEASE and len(poses) == len(posebank.FAMILIES)


def test_env_cfg_refuses_an_evaluation_seed():
    cfg = EnvCfg()
    cfg.sim.seed = DEV
    with pytest.raises(ConfigError, match=rf"sim.seed: {DEV} is not a training seed"):
        cfg.validate()
    cfg.sim.seed = TRAINING_SEEDS.stop - 1
    with pytest.raises(ConfigError, match=r"sim.seed \+ 1"):
        cfg.validate()
    cfg.sim.seed = TRAINING_SEEDS.stop - 2
    cfg.validate()


def test_train_cfg_refuses_an_evaluation_seed():
    cfg = smoke()
    cfg.runner.seed = RELEASE
    with pytest.raises(ValueError, match=rf"runner.seed: {RELEASE} is not a training seed"):
        to_rsl_rl_dict(cfg)
    cfg.runner.seed = TRAINING_SEEDS.stop - 1
    to_rsl_rl_dict(cfg)


def test_make_fallen_states_refuses_an_evaluation_seed(tmp_path, capsys):
    out = tmp_path / "fallen.npz"
    assert make_fallen_states.main(["--seed", str(RELEASE), "--count", "1", "--out", str(out)]) == 2
    assert "--seed" in capsys.readouterr().err and not out.exists()
