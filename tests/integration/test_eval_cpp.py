"""The evaluation's cpp backend end to end: g1_sim --lockstep + g1_fsm --sync on a fixture bundle,
a few seconds of simulated time. Runs inside scripts/netns.sh (make test-integration)."""

import json
import os
from dataclasses import replace

import numpy as np
import pytest

from sdamp.cmake_build import build_dir
from sdamp.eval.backend_cpp import CppBackend, missing_binaries
from sdamp.robot import deploy

BUILD = build_dir()
MISSING = missing_binaries(BUILD)
pytestmark = [
    pytest.mark.skipif(bool(MISSING), reason="not built: " + ", ".join(MISSING)),
    pytest.mark.skipif(os.environ.get("SDAMP_IN_NETNS") != "1", reason="LCM tests run only inside scripts/netns.sh"),
]


@pytest.fixture(scope="module")
def bundle(fixture_bundle_dir):
    from sdamp.eval.policy import load_bundle_json
    return fixture_bundle_dir, load_bundle_json(fixture_bundle_dir)


@pytest.fixture(scope="module")
def backend(bundle, tmp_path_factory):
    d, b = bundle
    be = CppBackend(d, b, build_dir=BUILD, log_dir=tmp_path_factory.mktemp("logs"), port_offset=10)
    yield be
    be.close()


def short(b, name, seconds):
    from sdamp.eval.suites import build_suite
    s = [s for s in build_suite("quick", 0, b["commands"]["normal"], b["commands"]["fast"]) if s.name == name][0]
    return replace(s, duration_s=seconds)


def test_standing_start_runs_in_policy_from_the_keyframe_height(bundle, backend):
    _, b = bundle
    r = backend.run(short(b, "track_fast_vx+2.0_vy+0.0_wz+0.0", 1.5))
    assert len(r.t_s) == 75 and r.t_s[1] == pytest.approx(0.02)
    assert r.fsm_state[0] == 3                        # POLICY from t = 0
    assert 4 in r.fsm_state                           # fast mode entered as the scenario asks
    stand_z = backend.fk_model.key("stand").qpos[2]   # the model g1_sim runs: its stand keyframe
    assert abs(r.base_pos_w[0, 2] - stand_z) < 0.03   # stood at the keyframe height when POLICY began
    assert r.foot_contact[0].all()
    # The foot sites by forward kinematics are under the hips, near the floor.
    assert np.all(np.abs(r.foot_pos_w[0, :, 2]) < 0.06)


def test_the_same_trial_twice_is_bit_identical(bundle, backend):
    _, b = bundle
    s = short(b, "recovery_supine_000", 1.0)
    r1, r2 = backend.run(s), backend.run(s)
    for k in ("base_pos_w", "base_quat_wxyz", "base_lin_vel_w", "foot_contact", "cmd"):
        np.testing.assert_array_equal(getattr(r1, k), getattr(r2, k))


@pytest.mark.parametrize("start,seed", [("random", 1234567), ("side", 0), ("side", 1)])
def test_g1_sim_start_pose_is_the_python_backends(bundle, backend, start, seed):
    # g1_sim's RESET_FALLEN(seed) / RESET_SIDE(seed) and sdamp.envs.startpose draw the same pose.
    import mujoco

    from sdamp import ASSETS_DIR
    from sdamp.envs.startpose import set_start_pose
    backend._to_passive()
    backend._tick({}, [(backend.reset_action[start], (0.0, 0.0, 0.0), seed)])
    m = mujoco.MjModel.from_xml_path(str(ASSETS_DIR / "scene.xml"))
    d = mujoco.MjData(m)
    set_start_pose(m, d, start, seed, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "stand"))
    # One control period (20 ms) of limp falling separates the two: agreement to a few mrad.
    q_cpp = np.array(backend.truth.base_quat_wxyz)
    assert abs(abs(float(np.dot(q_cpp, d.qpos[3:7]))) - 1.0) < 1e-3
    np.testing.assert_allclose(np.array(backend.state.q), d.qpos[7:], atol=0.03)
    if start == "side":
        # R[2][1], the world z of the body's left (+y) axis: up on the right flank (even seed).
        w, x, y, z = q_cpp
        assert 2 * (y * z + w * x) == pytest.approx(1.0 if seed % 2 == 0 else -1.0, abs=0.02)


def test_cpp_evaluation_writes_metrics_and_the_difference_table(bundle, tmp_path):
    d, b = bundle
    from sdamp.eval.backend_python import PythonBackend
    from sdamp.eval.runner import evaluate_backend
    sc = [short(b, "track_normal_vx+1.0_vy+0.0_wz+0.0", 3.0), short(b, "recovery_prone_000", 3.0)]
    py = evaluate_backend(PythonBackend(d, b), d, b, "quick", 0, tmp_path / "py", progress=False, scenarios=sc)
    with CppBackend(d, b, build_dir=BUILD, log_dir=tmp_path, port_offset=20) as be:
        cpp = evaluate_backend(be, d, b, "quick", 0, tmp_path / "cpp", progress=False, scenarios=sc, compare=py)
    j = json.loads((tmp_path / "cpp" / "metrics.json").read_text())
    assert j["backend"] == "cpp" and j == json.loads(json.dumps(cpp))
    assert j["tracking"][0]["cmd_vx"] == 1.0 and j["recovery"]["prone"]["trials"] == 1
    text = (tmp_path / "cpp" / "report.md").read_text()
    assert "## Python versus C++" in text and "| recovery prone success_rate |" in text


def test_sim_dt_sets_g1_sims_step_and_is_noted(bundle, tmp_path):
    """CppBackend(sim_dt_s=the bundle's timing.sim_dt_s) runs g1_sim at the training sim's step:
    each policy-period sample then covers timing.decimation physics steps in
    sim_truth_t.support_substeps, and the evaluation notes the non-default step in metrics.json."""
    d, b = bundle
    from sdamp.eval.runner import evaluate_backend
    sim_dt, decimation = b["timing"]["sim_dt_s"], b["timing"]["decimation"]
    assert sim_dt != deploy.SIM_DT_S  # not g1_sim's own step
    sc = [short(b, "track_normal_vx+1.0_vy+0.0_wz+0.0", 1.0)]
    with CppBackend(d, b, build_dir=BUILD, log_dir=tmp_path, port_offset=30, sim_dt_s=sim_dt) as be:
        cmd = be.cmd_line["g1_sim"]
        assert cmd[cmd.index("--dt") + 1] == repr(sim_dt)
        r = be.run(sc[0])
        m = evaluate_backend(be, d, b, "quick", 0, tmp_path / "cpp", progress=False, scenarios=sc)
    assert (r.support_substeps[1:, 0] == decimation).all()
    assert f"g1_sim ran with --dt {sim_dt!r} s, not its default" in m["notes"]


def test_a_trial_that_faults_at_any_point_is_rerun_and_reported(bundle, backend):
    """Issue 32, item 6: g1_fsm --sync measures staleness in the plant's time; a plant silent for
    longer than the wall-clock bound (FSM_SYNC_WALL_LIMIT_US) still damps. Whether that lands
    mid-trial or on the POLICY request, the trial is re-run and ``reruns`` says which and why.
    The bridge (this process) stalls the plant by sleeping: no low state reaches g1_fsm."""
    import time

    _, b = bundle
    stall_s = deploy.FSM_SYNC_WALL_LIMIT_US / 1e6 + 1.5
    s = short(b, "track_normal_vx+0.5_vy+0.0_wz+0.0", 0.6)
    stalled = []

    def stall_once(_data, info):
        if info["t_s"] >= 0.3 and not stalled:
            stalled.append(info["t_s"])
            time.sleep(stall_s)

    n0 = backend.retries
    r = backend.run(s, on_step=stall_once)
    assert len(r.t_s) == 30 and (r.fsm_state == 3).all()  # the kept attempt ran in POLICY throughout
    assert backend.retries == n0 + 1
    rerun = backend.reruns[-1]
    assert rerun["trial"] == s.name and rerun["attempt"] == 1 and rerun["phase"] == "trial"
    assert rerun["faults"] == ["STALE_STATE"] and rerun["t_s"] > stalled[0]

    # The stall lands between the start's preparation and the POLICY request.
    prepare = backend._prepare
    calls = []

    def prepare_then_stall(scenario):
        ok = prepare(scenario)
        if not calls:
            calls.append(1)
            time.sleep(stall_s)
        return ok

    backend._prepare = prepare_then_stall
    try:
        r = backend.run(s)
    finally:
        backend._prepare = prepare
    assert len(r.t_s) == 30 and backend.retries == n0 + 2
    assert backend.reruns[-1]["phase"] == "policy request" and backend.reruns[-1]["faults"] == ["STALE_STATE"]


def test_a_foreign_bundles_standing_start_is_its_own_default_pose(bundle, tmp_path, monkeypatch):
    """Issue 32, item 8: a bundle whose joints.default_pos is not the project's keyframe (the
    legs of unitree_rl_lab's G1 velocity policy: hip pitch -0.1, knee 0.3, ankle pitch -0.2
    rad) starts its standing trials in that pose on the floor, in both backends. Measured two
    control periods after the reset (the stand hold shortened to 40 ms): the joints are at
    default_pos and the base is still, where a reset to the keyframe had STAND snap the legs
    0.18 rad (the base moving at 0.4 m/s: the lurch)."""
    import shutil

    import sdamp.eval.suites as suites
    from sdamp.eval.backend_python import PythonBackend
    from sdamp.eval.policy import load_bundle_json
    from sdamp.eval.standing_start import default_pos_motor_order, standing_start_pose

    d, b = bundle
    foreign = tmp_path / "foreign"
    shutil.copytree(d, foreign)
    doc = json.loads((foreign / "bundle.json").read_text())
    legs = {"hip_pitch": -0.1, "knee": 0.3, "ankle_pitch": -0.2}
    for i, name in enumerate(doc["joint_names"]):
        for part, q in legs.items():
            if part in name:
                doc["joints"]["default_pos"][i] = q
    (foreign / "bundle.json").write_text(json.dumps(doc))
    fb = load_bundle_json(foreign)
    q = default_pos_motor_order(fb)
    monkeypatch.setattr(suites, "STAND_HOLD_S", 2 * fb["timing"]["policy_dt_s"])
    s = short(fb, "track_normal_vx+0.5_vy+0.0_wz+0.0", fb["timing"]["policy_dt_s"])
    py = PythonBackend(foreign, fb).run(s)
    with CppBackend(foreign, fb, build_dir=BUILD, log_dir=tmp_path, port_offset=40) as be:
        pose = be.stand_pose
        assert pose is not None and standing_start_pose(be.fk_model, b) is None  # ours: the keyframe
        cpp = be.run(s)
    for r in (py, cpp):
        assert np.abs(r.joint_pos[0] - q).max() < 0.03
        assert np.linalg.norm(r.base_pos_w[0, :2] - pose[0][:2]) < 1e-3
        assert abs(r.base_pos_w[0, 2] - pose[0][2]) < 5e-3
        assert np.linalg.norm(r.base_lin_vel_w[0]) < 0.1
    assert np.abs(py.base_pos_w[0] - cpp.base_pos_w[0]).max() < 1e-3
