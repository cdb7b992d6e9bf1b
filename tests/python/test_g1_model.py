"""The generated G1 MJCF (assets/g1/) against the official URDF, MuJoCo's own compile of that URDF,
and the robot facts in sdamp.robot.g1.

Oracles: the URDF's numbers parsed here independently of the generator; body poses from MuJoCo's
URDF import at 100 random joint configurations; hand-derived physics (the foot touch sensors carry
the robot's weight while it stands); the committed files equal the generator's output.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest

import make_g1_mjcf
from sdamp.robot import g1

ROOT = Path(__file__).resolve().parents[2]
SCENE = ROOT / "assets" / "g1" / "scene.xml"
ROBOT = ROOT / "assets" / "g1" / "g1_29dof.xml"
URDF = make_g1_mjcf.default_urdf()

needs_urdf = pytest.mark.skipif(not URDF.is_file(), reason=f"official URDF not found at {URDF} (SDAMP_G1_URDF)")


def _floats(text: str | None, n: int) -> np.ndarray:
    return np.zeros(n) if text is None else np.array([float(v) for v in text.split()])


def _urdf_facts() -> tuple[dict, dict]:
    """Links {name: (mass, com xyz, 3x3 inertia)} and joints {name: (type, axis, lower, upper)}."""
    root = ET.parse(URDF).getroot()
    links = {}
    for link in root.findall("link"):
        ie = link.find("inertial")
        if ie is None:
            continue
        i = ie.find("inertia").attrib
        g = {k: float(v) for k, v in i.items()}
        tensor = np.array([[g["ixx"], g["ixy"], g["ixz"]],
                           [g["ixy"], g["iyy"], g["iyz"]],
                           [g["ixz"], g["iyz"], g["izz"]]])
        origin = ie.find("origin")
        assert origin is None or not np.any(_floats(origin.get("rpy"), 3)), link.get("name")
        links[link.get("name")] = (float(ie.find("mass").get("value")),
                                   _floats(origin.get("xyz") if origin is not None else None, 3), tensor)
    joints = {}
    for j in root.findall("joint"):
        limit = j.find("limit")
        axis = j.find("axis")
        joints[j.get("name")] = (j.get("type"), _floats(axis.get("xyz") if axis is not None else None, 3),
                                 float(limit.get("lower")) if limit is not None and limit.get("lower") else None,
                                 float(limit.get("upper")) if limit is not None and limit.get("upper") else None)
    return links, joints


def _urdf_model(fusestatic: bool) -> mujoco.MjModel:
    """MuJoCo's own compile of the URDF (fixed base), with the README's meshdir fix."""
    text = URDF.read_text()
    mesh_dir = URDF.parent / "meshes"
    fixed = text.replace('<compiler meshdir="meshes"',
                         f'<compiler meshdir="{mesh_dir}" fusestatic="{str(fusestatic).lower()}"')
    assert fixed != text, "the URDF's <compiler meshdir=...> changed; update this test"
    return mujoco.MjModel.from_xml_string(fixed)


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(SCENE))


def _name(m, obj, i) -> str:
    return mujoco.mj_id2name(m, obj, i)


def _joint_qpos(m: mujoco.MjModel, name: str) -> int:
    return m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)]


@needs_urdf
def test_committed_mjcf_equals_generator_output():
    files = make_g1_mjcf.generate(URDF)
    assert set(files) == {"g1_29dof.xml", "scene.xml"}
    assert make_g1_mjcf.check(files, ROBOT.parent) == []


@needs_urdf
def test_check_flags_a_hand_edited_file_and_bad_input_exits_2(tmp_path, capsys):
    files = make_g1_mjcf.generate(URDF)
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    assert make_g1_mjcf.main(["--check", "--out", str(tmp_path)]) == 0
    (tmp_path / "g1_29dof.xml").write_text(files["g1_29dof.xml"].replace('armature="0.025102"', 'armature="0.03"', 1))
    assert make_g1_mjcf.main(["--check", "--out", str(tmp_path)]) == 1
    assert "g1_29dof.xml: differs from the generator output (-1 +1 lines)" in capsys.readouterr().err
    assert make_g1_mjcf.main(["--urdf", str(tmp_path / "missing.urdf"), "--out", str(tmp_path)]) == 2
    assert "missing.urdf" in capsys.readouterr().err
    broken = tmp_path / "broken.urdf"
    broken.write_text(URDF.read_text().replace('<mass value="1.932"/>', '<mass value="heavy"/>', 1))
    assert make_g1_mjcf.main(["--urdf", str(broken), "--out", str(tmp_path)]) == 2
    assert "left_knee_link mass" in capsys.readouterr().err


def test_sizes_names_and_order(model):
    assert (model.nq, model.nv, model.nu) == (36, 35, 29)
    assert _name(model, mujoco.mjtObj.mjOBJ_JOINT, 0) == "floating_base_joint"
    assert model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert _name(model, mujoco.mjtObj.mjOBJ_BODY, model.jnt_bodyid[0]) == g1.BASE_BODY
    hinges = [_name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(1, model.njnt)]
    assert hinges == list(g1.JOINT_NAMES)
    assert all(model.jnt_type[1:] == mujoco.mjtJoint.mjJNT_HINGE)
    assert model.opt.timestep == 0.005
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER


def test_actuators_and_joint_properties_match_g1(model):
    names = [_name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(model.nu)]
    assert names == list(g1.JOINT_NAMES)
    np.testing.assert_array_equal(model.actuator_trnid[:, 0], np.arange(1, 30))
    np.testing.assert_array_equal(model.actuator_ctrllimited, 1)
    np.testing.assert_array_equal(model.actuator_ctrlrange, np.stack([-g1.EFFORT_LIMIT, g1.EFFORT_LIMIT], 1))
    np.testing.assert_array_equal(model.actuator_gear[:, 0], 1.0)
    np.testing.assert_array_equal(model.actuator_biastype, mujoco.mjtBias.mjBIAS_NONE)
    np.testing.assert_array_equal(model.dof_armature[6:], g1.ARMATURE)
    np.testing.assert_array_equal(model.dof_damping[6:], g1.JOINT_DAMPING)
    np.testing.assert_array_equal(model.dof_frictionloss[6:], g1.JOINT_FRICTIONLOSS)
    np.testing.assert_array_equal(model.dof_armature[:6], 0.0)
    np.testing.assert_array_equal(model.jnt_limited[1:], 1)


def test_sensors_exist_on_their_sites(model):
    expected = {
        "imu_quat": (mujoco.mjtSensor.mjSENS_FRAMEQUAT, 4, g1.IMU_SITE),
        "imu_gyro": (mujoco.mjtSensor.mjSENS_GYRO, 3, g1.IMU_SITE),
        "imu_acc": (mujoco.mjtSensor.mjSENS_ACCELEROMETER, 3, g1.IMU_SITE),
        "left_foot_touch": (mujoco.mjtSensor.mjSENS_TOUCH, 1, "left_foot"),
        "right_foot_touch": (mujoco.mjtSensor.mjSENS_TOUCH, 1, "right_foot"),
    }
    for name, (kind, dim, site) in expected.items():
        s = model.sensor(name)
        assert (s.type[0], s.dim[0], s.objtype[0]) == (kind, dim, mujoco.mjtObj.mjOBJ_SITE), name
        assert _name(model, mujoco.mjtObj.mjOBJ_SITE, s.objid[0]) == site, name
    pelvis = model.body(g1.BASE_BODY).id
    assert model.site(g1.IMU_SITE).bodyid[0] == pelvis
    for side, foot in zip(("left", "right"), g1.FEET_BODIES):
        assert model.site(f"{side}_foot").bodyid[0] == model.body(foot).id


@needs_urdf
def test_every_body_has_the_urdf_mass_and_inertia(model):
    links, _ = _urdf_facts()
    bodies = {_name(model, mujoco.mjtObj.mjOBJ_BODY, b): b for b in range(1, model.nbody)}
    assert set(bodies) == set(links), "bodies are exactly the URDF links that have an inertial"
    for name, (mass, com, tensor) in links.items():
        b = bodies[name]
        assert model.body_mass[b] == mass, name
        np.testing.assert_allclose(model.body_ipos[b], com, rtol=0, atol=1e-12, err_msg=name)
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, model.body_iquat[b])
        rot = rot.reshape(3, 3)
        rebuilt = rot @ np.diag(model.body_inertia[b]) @ rot.T
        np.testing.assert_allclose(rebuilt, tensor, rtol=0, atol=1e-15, err_msg=name)
    total = sum(m for m, _, _ in links.values())
    assert math.isclose(model.body_subtreemass[model.body(g1.BASE_BODY).id], total, rel_tol=1e-12)
    assert math.isclose(total, 33.34114202, rel_tol=1e-9)


@needs_urdf
def test_every_joint_has_the_urdf_axis_and_range(model):
    _, joints = _urdf_facts()
    for name in g1.JOINT_NAMES:
        kind, axis, lower, upper = joints[name]
        assert kind == "revolute", name
        j = model.joint(name).id
        np.testing.assert_array_equal(model.jnt_axis[j], axis / np.linalg.norm(axis), err_msg=name)
        assert tuple(model.jnt_range[j]) == (lower, upper), name


@needs_urdf
def test_forward_kinematics_matches_mujocos_urdf_import(model):
    ref_fused, ref_all = _urdf_model(True), _urdf_model(False)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    pelvis = model.body(g1.BASE_BODY).id
    compared_bodies = compared_sites = 0
    refs = [(r, mujoco.MjData(r)) for r in (ref_fused, ref_all)]
    for _ in range(100):
        lo, hi = model.jnt_range[1:, 0], model.jnt_range[1:, 1]
        q = rng.uniform(lo, hi)
        base_quat = rng.normal(size=4)
        data.qpos[:3] = rng.uniform(-1.0, 1.0, 3)
        data.qpos[3:7] = base_quat / np.linalg.norm(base_quat)
        data.qpos[7:] = q
        mujoco.mj_kinematics(model, data)
        r_pelvis = data.xmat[pelvis].reshape(3, 3)

        def in_pelvis(x_w: np.ndarray) -> np.ndarray:
            return r_pelvis.T @ (x_w - data.xpos[pelvis])

        for ref, rd in refs:
            for i, name in enumerate(g1.JOINT_NAMES):
                rd.qpos[_joint_qpos(ref, name)] = q[i]
            mujoco.mj_kinematics(ref, rd)
            ref_origin = rd.xpos[ref.body(g1.BASE_BODY).id] if ref is ref_all else np.zeros(3)
            for b in range(1, ref.nbody):
                name = _name(ref, mujoco.mjtObj.mjOBJ_BODY, b)
                if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) >= 0:
                    mine = in_pelvis(data.xpos[model.body(name).id])
                    compared_bodies += 1
                elif mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name) >= 0:
                    mine = in_pelvis(data.site_xpos[model.site(name).id])
                    compared_sites += 1
                else:
                    pytest.fail(f"URDF link {name} is neither a body nor a site of the MJCF")
                np.testing.assert_allclose(mine, rd.xpos[b] - ref_origin, rtol=0, atol=1e-6, err_msg=name)
    assert compared_bodies == 100 * (29 + 35)
    assert compared_sites == 100 * 4


def _lowest_foot_point(model, data) -> float:
    lowest = math.inf
    for foot in g1.FEET_BODIES:
        for gid in np.flatnonzero(model.geom_bodyid == model.body(foot).id):
            assert model.geom_type[gid] == mujoco.mjtGeom.mjGEOM_CAPSULE
            axis_z = data.geom_xmat[gid].reshape(3, 3)[2, 2]
            radius, half = model.geom_size[gid][:2]
            lowest = min(lowest, data.geom_xpos[gid][2] - abs(axis_z) * half - radius)
    return lowest


def test_stand_keyframe_is_the_default_pose_on_the_floor(model):
    key = model.key("stand")
    np.testing.assert_array_equal(key.qpos[7:], g1.DEFAULT_JOINT_POS)
    np.testing.assert_array_equal(key.qpos[3:7], [1.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(key.qpos[:2], [0.0, 0.0])
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, key.id)
    mujoco.mj_forward(model, data)
    assert abs(_lowest_foot_point(model, data)) < 1e-12
    assert 0.70 < key.qpos[2] < 0.80
    robot_contacts = [c for c in data.contact[: data.ncon]
                      if 0 not in (model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2])]
    assert robot_contacts == [], "no self-contact in the default pose"


def _stand(model, kp: np.ndarray, kd: np.ndarray, seconds: float) -> tuple[mujoco.MjData, float]:
    """PD at the default pose from the stand keyframe: tau = clamp(kp (q0 - q) - kd dq, +-effort)
    every 0.005 s substep. Returns the data and the lowest pelvis height seen (m)."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("stand").id)
    lowest = data.qpos[2]
    for _ in range(round(seconds / model.opt.timestep)):
        tau = kp * (g1.DEFAULT_JOINT_POS - data.qpos[7:]) - kd * data.qvel[6:]
        data.ctrl[:] = np.clip(tau, -g1.EFFORT_LIMIT, g1.EFFORT_LIMIT)
        mujoco.mj_step(model, data)
        lowest = min(lowest, data.qpos[2])
    return data, lowest


def test_stands_5s_with_the_stand_gains_and_the_feet_carry_the_weight(model):
    z0 = model.key("stand").qpos[2]
    data, lowest = _stand(model, g1.STAND_KP, g1.STAND_KD, 5.0)
    assert z0 - lowest < 0.02
    assert z0 - data.qpos[2] < 0.02
    gravity_b = np.zeros(3)
    quat_conj = np.zeros(4)
    mujoco.mju_negQuat(quat_conj, data.qpos[3:7])
    mujoco.mju_rotVecQuat(gravity_b, np.array([0.0, 0.0, -1.0]), quat_conj)
    assert gravity_b[2] < -0.99, "pelvis stays upright"
    weight = model.body_subtreemass[model.body(g1.BASE_BODY).id] * 9.81
    touch = data.sensor("left_foot_touch").data[0] + data.sensor("right_foot_touch").data[0]
    assert abs(touch - weight) < 0.05 * weight, (touch, weight)


def test_policy_gains_alone_do_not_hold_the_stand(model):
    # Why STAND_KP has stiffer ankles (g1.py): with KP the ankles give 2 * 28.5 N m/rad, less than
    # m g h ~ 226 N m/rad of the robot as an inverted pendulum on its ankles, so it tips over.
    _, lowest = _stand(model, g1.KP, g1.KD, 3.0)
    assert model.key("stand").qpos[2] - lowest > 0.2


def _collides(model, g1_id: int, g2_id: int) -> bool:
    return bool(model.geom_contype[g1_id] & model.geom_conaffinity[g2_id]
                or model.geom_contype[g2_id] & model.geom_conaffinity[g1_id])


def test_self_collision_only_between_the_pairs_that_matter(model):
    floor = model.geom("floor").id
    collision = [g for g in range(model.ngeom) if g != floor and (model.geom_contype[g] or model.geom_conaffinity[g])]
    assert all(_collides(model, g, floor) for g in collision), "everything collides with the floor"
    for g in collision:
        assert model.geom_type[g] in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_SPHERE,
                                      mujoco.mjtGeom.mjGEOM_BOX)

    def g(name):
        return model.geom(name).id

    expected_yes = [("left_shin_collision", "right_shin_collision"),
                    ("left_foot_toe_collision", "right_foot_heel_collision"),
                    ("left_thigh_collision", "right_hip_collision"), ("left_hand_collision", "torso_collision"),
                    ("right_forearm_collision", "pelvis_collision"), ("left_hand_collision", "head_collision"),
                    ("right_hand_collision", "left_thigh_collision"), ("left_upper_arm_collision", "torso_collision")]
    expected_no = [("left_shin_collision", "left_thigh_collision"), ("left_hand_collision", "right_hand_collision"),
                   ("torso_collision", "left_thigh_collision"), ("pelvis_collision", "left_hip_collision"),
                   ("left_hand_collision", "left_shin_collision"), ("left_shoulder_collision", "torso_collision"),
                   ("head_collision", "torso_collision")]
    for a, b in expected_yes:
        assert _collides(model, g(a), g(b)), (a, b)
    for a, b in expected_no:
        assert not _collides(model, g(a), g(b)), (a, b)
    covered = {_name(model, mujoco.mjtObj.mjOBJ_BODY, model.geom_bodyid[c]) for c in collision}
    for body in ("pelvis", "torso_link", "head_link", "left_shoulder_yaw_link", "left_elbow_link", "left_rubber_hand",
                 "right_shoulder_yaw_link", "right_elbow_link", "right_rubber_hand", "left_hip_yaw_link",
                 "right_hip_yaw_link", "left_knee_link", "right_knee_link", *g1.FEET_BODIES):
        assert body in covered, body


@pytest.mark.parametrize("pose", ["back", "front", "left_side", "right_side"])
def test_lying_robot_rests_on_its_collision_primitives(model, pose):
    # Dropped from 0.3 m lying down, with joint damping only (kp = 0), the robot settles on its
    # primitives (the torso box on the back or front; shoulder and hip on a side), no contact
    # penetrates more than 5 mm (MuJoCo's soft contacts settle at < 1 mm here), the state stays finite.
    axis, angle = {"back": ((0, 1, 0), -math.pi / 2), "front": ((0, 1, 0), math.pi / 2),
                   "left_side": ((1, 0, 0), -math.pi / 2), "right_side": ((1, 0, 0), math.pi / 2)}[pose]
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("stand").id)
    data.qpos[2] = 0.3
    mujoco.mju_axisAngle2Quat(data.qpos[3:7], np.array(axis, dtype=float), angle)
    for _ in range(400):
        data.ctrl[:] = np.clip(-g1.KD * data.qvel[6:], -g1.EFFORT_LIMIT, g1.EFFORT_LIMIT)
        mujoco.mj_step(model, data)
    assert np.all(np.isfinite(data.qpos))
    assert np.abs(data.qvel).max() < 1.0, "settled"
    mujoco.mj_forward(model, data)
    floor = model.geom("floor").id
    touching = set()
    for c in data.contact[: data.ncon]:
        other = c.geom2 if c.geom1 == floor else c.geom1
        touching.add(_name(model, mujoco.mjtObj.mjOBJ_GEOM, other))
        assert c.dist > -0.005, (pose, touching)
    if pose in ("back", "front"):
        assert "torso_collision" in touching, sorted(touching)
    else:
        side = pose.split("_")[0]
        assert touching & {f"{side}_shoulder_collision", f"{side}_upper_arm_collision"}, sorted(touching)
        assert touching & {f"{side}_hip_collision", f"{side}_thigh_collision"}, sorted(touching)


@needs_urdf
def test_visual_variant_adds_meshes_without_changing_the_physics(tmp_path):
    mesh_dir = URDF.parent / "meshes"
    assert make_g1_mjcf.main(["--meshes", str(mesh_dir), "--out", str(tmp_path)]) == 0
    written = {p.name for p in tmp_path.iterdir()}
    assert written == {"g1_29dof.xml", "scene.xml", "g1_29dof_visual.xml", "scene_visual.xml"}
    vis = mujoco.MjModel.from_xml_path(str(tmp_path / "scene_visual.xml"))
    prim = mujoco.MjModel.from_xml_path(str(tmp_path / "scene.xml"))
    meshes = np.flatnonzero(vis.geom_type == mujoco.mjtGeom.mjGEOM_MESH)
    assert len(meshes) == 35
    assert np.all(vis.geom_contype[meshes] == 0) and np.all(vis.geom_conaffinity[meshes] == 0)
    assert np.all(vis.geom_group[meshes] == 1)
    np.testing.assert_array_equal(vis.body_mass, prim.body_mass)
    np.testing.assert_array_equal(vis.body_inertia, prim.body_inertia)
    np.testing.assert_array_equal(vis.key_qpos, prim.key_qpos)
    assert vis.ngeom - len(meshes) == prim.ngeom


def test_check_tolerates_only_last_digit_differences_in_numbers():
    """The committed MJCF is compared with the generator's output exactly, except that numbers
    may differ in their last bits (LAPACK's eigendecomposition differs across CPUs)."""
    a = '<inertial mass="1.35" diaginertia="0.0011621179514989645 0.001534216928073759" quat="1 0 0 0" />'
    ulp = '<inertial mass="1.35" diaginertia="0.001162117951498965 0.0015342169280737595" quat="1 0 0 0" />'
    assert make_g1_mjcf.same_up_to_rounding(a, ulp)
    assert not make_g1_mjcf.same_up_to_rounding(a, a.replace("1.35", "1.3500001"))    # 7e-8 relative
    assert not make_g1_mjcf.same_up_to_rounding(a, a.replace("quat", "axisangle"))
    assert not make_g1_mjcf.same_up_to_rounding(a, a.replace('quat="1 0 0 0"', 'quat="1 0 0"'))
