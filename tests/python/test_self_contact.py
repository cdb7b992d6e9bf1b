"""sdamp.eval.self_contact and tools/self_contact.py: self-contacts of the real model (the MJCF's
own collision bits), floor contacts left out, and a checkpoint's count of samples."""

import subprocess
import sys
from pathlib import Path

import mujoco
import pytest

from sdamp.eval.self_contact import is_arm_geom, measure, self_contacts
from sdamp.robot import g1

ROOT = Path(__file__).resolve().parents[2]
SCENE = ROOT / "assets" / "g1" / "scene.xml"
TOOL = ROOT / "tools" / "self_contact.py"
PAPER = ROOT / "policies" / "g1_paper"
PAIR = ("left_upper_arm_collision", "torso_collision")


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_path(str(SCENE))


def _stand_with_left_roll(model, roll: float):
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("stand").id)
    data.qpos[7 + g1.JOINT_NAMES.index("left_shoulder_roll_joint")] = roll
    data.qpos[2] -= 0.002   # feet 2 mm into the floor: a floor contact that must not count
    mujoco.mj_forward(model, data)
    return data


def test_the_default_pose_has_no_self_contact_and_floor_contacts_are_left_out(model):
    data = _stand_with_left_roll(model, g1.DEFAULT_JOINT_POS[g1.JOINT_NAMES.index("left_shoulder_roll_joint")])
    assert any(0 in (model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2]) for c in data.contact[: data.ncon])
    assert self_contacts(model, data) == {}


def test_an_arm_rolled_into_the_torso_pushes_on_it_harder_the_deeper_it_goes(model):
    """The left shoulder roll past zero brings the upper arm into the torso (the policies hold it at
    about -0.1 rad): a contact of that pair with a positive normal force, growing with the depth."""
    forces = [self_contacts(model, _stand_with_left_roll(model, roll)).get(PAIR, 0.0) for roll in (-0.15, -0.25, -0.35)]
    assert forces[0] > 0 and forces[0] < forces[1] < forces[2], forces
    assert is_arm_geom(PAIR[0]) and not is_arm_geom(PAIR[1])


def test_measure_counts_one_sample_per_robot_and_policy_step_after_the_settle():
    if not (PAPER / "checkpoint.pt").is_file():
        pytest.skip(f"no {PAPER}/checkpoint.pt")
    import torch

    torch.set_num_threads(1)
    (row,) = measure(PAPER, PAPER / "checkpoint.pt", [0.5], robots=2, seconds=2.0, settle_s=1.0)
    assert row.samples == 2 * 50   # (2.0 - 1.0) s at 50 Hz, two robots standing throughout
    assert 0.0 <= row.arm_contact_share <= 1.0 and row.arm_force_mean_n >= 0.0
    assert all(v >= 0 for v in row.pairs.values()) and list(row.pairs.values()) == sorted(row.pairs.values(), reverse=True)


@pytest.mark.parametrize("extra, message", [
    (["--commands", "a,b"], "--commands: 'a,b' is not a comma-separated list"),
    (["--robots", "0"], "--robots: 0 must be >= 1"),
    (["--settle", "6", "--seconds", "6"], "--settle: 6.0 must be >= 0 and below --seconds"),
    (["--checkpoint", "/nonexistent.pt"], "--checkpoint: /nonexistent.pt not found"),
])
def test_bad_arguments_exit_2_naming_them(extra, message):
    out = subprocess.run([sys.executable, str(TOOL), str(ROOT / "policies" / "g1_unified"), *extra],
                         capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert out.returncode == 2 and message in out.stderr, out.stderr
