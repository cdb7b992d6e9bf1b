"""The python backend end to end: a seeded evaluation is deterministic, metrics.json holds exact
floats with the documented keys, and the CLIs refuse bad input with exit status 2."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sdamp.eval import metrics as M
from sdamp.eval.backend_python import PythonBackend
from sdamp.eval.runner import evaluate_backend
from sdamp.eval.suites import build_suite

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable


@pytest.fixture(scope="module")
def bundle(fixture_bundle):
    return fixture_bundle


def small_suite(b, seed=0):
    sc = build_suite("quick", seed, b["commands"]["normal"], b["commands"]["fast"])
    names = {"track_normal_vx+1.0_vy+0.0_wz+0.0", "recovery_random_000", "push_20Ns_90deg"}
    return [s for s in sc if s.name in names]


def test_seeded_evaluation_is_deterministic(bundle, tmp_path):
    d, b = bundle
    outs = []
    for k in range(2):
        evaluate_backend(PythonBackend(d, b), d, b, "quick", 0, tmp_path / str(k), progress=False,
                         scenarios=small_suite(b))
        outs.append((tmp_path / str(k) / "metrics.json").read_bytes())
    assert outs[0] == outs[1]
    with np.load(tmp_path / "0" / "rollouts.npz") as z0, np.load(tmp_path / "1" / "rollouts.npz") as z1:
        for k in z0.files:
            np.testing.assert_array_equal(z0[k], z1[k])


def test_another_seed_gives_other_trials(bundle):
    d, b = bundle
    be = PythonBackend(d, b)
    s0 = [s for s in small_suite(b, 0) if s.kind == "recovery"][0]
    s1 = [s for s in small_suite(b, 1) if s.kind == "recovery"][0]
    assert s0.seed != s1.seed
    assert not np.array_equal(be.run(s0).base_pos_w, be.run(s1).base_pos_w)


def test_metrics_json_has_the_keys_and_exact_floats(bundle, tmp_path):
    d, b = bundle
    m = evaluate_backend(PythonBackend(d, b), d, b, "quick", 5, tmp_path, progress=False, scenarios=small_suite(b))
    j = json.loads((tmp_path / "metrics.json").read_text())
    for k in ("tracking", "recovery", "sequences", "push", "gait", "gate", "bundle", "backend", "suite", "seed"):
        assert k in j
    assert j["backend"] == "python" and j["suite"] == "quick" and j["seed"] == 5
    t = j["tracking"][0]
    assert set(("cmd_vx", "cmd_vy", "cmd_wz", "mode", "err_mps", "survived")) <= set(t)
    r = j["recovery"]["random"]
    assert set(("trials", "success_rate", "median_time_s", "p90_time_s", "host_success_rate")) <= set(r)
    assert set(("trials", "success_rate")) <= set(j["sequences"])
    # Recomputed from the saved rollout, the error is the same double: nothing was rounded.
    sc = [s for s in small_suite(b) if s.kind == "tracking"][0]
    with np.load(tmp_path / "rollouts.npz") as z:
        t_s = z[f"{sc.name}/t_s"]
        vb = M.quat_rotate_inverse(z[f"{sc.name}/base_quat_wxyz"], z[f"{sc.name}/base_lin_vel_w"])
        w = sc.windows[0]
        e = M.window_tracking_error(t_s, vb, z[f"{sc.name}/base_ang_vel_b"], np.array(w.target), w.t0_s, w.t1_s, 1.5)
    assert t["err_mps"] == e["err_mps"]
    assert (t["mean_vy_mps"], t["mean_wz_rps"]) == (e["mean_vy_mps"], e["mean_wz_rps"])
    assert t["err_mps"] == m["tracking"][0]["err_mps"]
    for png in ("tracking.png", "time_to_stand.png", "gait.png", "gate_hist.png", "push.png"):
        assert (tmp_path / png).stat().st_size > 1000
    assert "## Getting up" in (tmp_path / "report.md").read_text()


def test_the_recording_starts_at_the_policy_start_after_the_stand_hold(bundle):
    # The standing start holds the default pose with the stand gains for settle_s: the robot is
    # then on both feet at the keyframe height, and that state is the rollout's first sample.
    d, b = bundle
    be = PythonBackend(d, b)
    sc = [s for s in small_suite(b) if s.kind == "tracking"][0]
    be.reset(sc)
    h0 = be.data.qpos[2]
    key_h = be.model.key_qpos[be.key_stand][2]
    assert abs(h0 - key_h) < 0.02
    assert all(be.data.sensordata[a] > 0 for a in be.s_touch)
    from dataclasses import replace
    r = be.run(replace(sc, duration_s=0.5))
    assert len(r.t_s) == 25 and r.t_s[0] == 0.0 and r.t_s[1] == pytest.approx(0.02)
    assert r.base_pos_w[0, 2] == h0
    assert r.foot_contact[0].all()


def run(tool, *args):
    return subprocess.run([PY, str(ROOT / "tools" / tool), *args], capture_output=True, text=True, cwd=ROOT)


def test_evaluate_refuses_bad_input_with_status_2(bundle, tmp_path):
    d, _ = bundle
    r = run("evaluate.py", "--bundle", str(tmp_path / "nope"), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "not a directory" in r.stderr
    r = run("evaluate.py", "--bundle", str(d), "--out", str(tmp_path / "o"), "--kinds", "tracking,dancing")
    assert r.returncode == 2 and "dancing" in r.stderr
    r = run("evaluate.py", "--bundle", str(d), "--out", str(tmp_path / "o"), "--seed", "-3")
    assert r.returncode == 2 and "--seed" in r.stderr
    r = run("evaluate.py", "--bundle", str(d), "--out", str(tmp_path / "o"), "--suite", "huge")
    assert r.returncode == 2 and "--suite" in r.stderr
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "bundle.json").write_text("{}")
    r = run("evaluate.py", "--bundle", str(broken), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "bundle.json" in r.stderr
    r = run("evaluate.py", "--bundle", str(d), "--out", str(tmp_path / "o"), "--backend", "cpp",
            "--build-dir", str(tmp_path / "no_build"))
    assert r.returncode == 2 and "g1_sim" in r.stderr
    r = run("evaluate.py", "--bundle", str(d), "--out", str(tmp_path / "o"), "--sim-dt", "0.005")
    assert r.returncode == 2 and "--sim-dt" in r.stderr and "--backend cpp" in r.stderr
    r = run("evaluate.py", "--bundle", str(d), "--out", str(tmp_path / "o"), "--backend", "cpp", "--sim-dt", "-1")
    assert r.returncode == 2 and "--sim-dt: -1.0 must be" in r.stderr
    r = run("evaluate.py", "--bundle", str(d), "--out", str(tmp_path / "o"), "--backend", "cpp", "--sim-dt", "0.003")
    assert r.returncode == 2 and "does not divide" in r.stderr and "timing.policy_dt_s" in r.stderr
    r = run("evaluate.py", "--bundle", str(d), "--out", str(tmp_path / "o"), "--seed", "0")
    assert r.returncode == 2 and "--seed: 0 is not an evaluation seed" in r.stderr and "release" in r.stderr
    r = run("evaluate.py", "--bundle", str(d), "--out", str(tmp_path / "o"), "--seeds", "final")
    assert r.returncode == 2 and "--seeds" in r.stderr
    for bad in ("nominal,windy", "", "nominal,nominal"):
        r = run("evaluate.py", "--bundle", str(d), "--out", str(tmp_path / "o"), "--conditions", bad)
        assert r.returncode == 2 and "--conditions" in r.stderr, bad
    (tmp_path / "bank.json").write_text("{not json")
    r = run("evaluate.py", "--bundle", str(d), "--out", str(tmp_path / "o"), "--bank", str(tmp_path / "bank.json"))
    assert r.returncode == 2 and "--bank" in r.stderr and "bank.json" in r.stderr


def test_conditions_and_bank_give_the_documented_sections(bundle, tmp_path):
    """Both conditions over a few trials from bank poses: the randomized sections sit under their
    name with the same keys; rates carry Wilson intervals; the style, load and per-axis keys of
    the metrics.json contract (docs/eval.md) are present; trial records name their condition."""
    from sdamp.eval.posebank import make_bank
    from sdamp.robot.seeds import EVAL_SEED_SETS

    d, b = bundle
    seed = EVAL_SEED_SETS["dev"].start
    bank = make_bank(seed, 1, families=("flat_supine", "sitting"))
    keep = {"track_normal_vx+0.5_vy+0.0_wz+0.0", "recovery_flat_supine_000", "recovery_sitting_000"}
    be = PythonBackend(d, b)
    full = [s for s in build_suite("quick", seed, b["commands"]["normal"], b["commands"]["fast"], "randomized", bank,
                                   be.model.nbody) if s.name in keep]
    assert {s.plant.name for s in full} == {"randomized"} and len({s.plant.friction for s in full}) == 3
    # the whole quick suite is too slow for a unit test: the kept trials of each condition
    from sdamp.eval.runner import run_condition
    from sdamp.robot.standing import CriteriaCfg
    nominal = [s for s in build_suite("quick", seed, b["commands"]["normal"], b["commands"]["fast"], "nominal", bank,
                                      be.model.nbody) if s.name in keep]
    sec = {c: run_condition(be, sc, CriteriaCfg(), 300.0, None, False, c)[0] for c, sc in
           (("nominal", nominal), ("randomized", full))}
    for c, m in sec.items():
        assert set(m) >= {"tracking", "tracking_summary", "recovery", "sequences", "push", "gait", "gate", "load", "trials"}
        assert set(m["recovery"]) == {"flat_supine", "sitting", "all"}
        r = m["recovery"]["all"]
        assert r["trials"] == 2 and r["ci95"] == M.wilson_ci95(r["successes"], 2)
        t = m["tracking"][0]
        assert {"err_vx_mps", "yaw_drift_rps", "lateral_drift_mps", "heading_change_rad"} <= set(t)
        assert t["err_vx_mps"] == pytest.approx(abs(t["mean_vx_mps"] - 0.5))
        if t["survived"]:  # the fixture's random net may fall: a fallen walk carries no load
            assert set(m["load"]["left_knee_joint"]) >= {"walk_0p5_mean", "walk_mean", "walk_p95", "walk_at_limit"}
        else:
            assert m["load"] == {}
        assert {x["condition"] for x in m["trials"]} == {c}
        assert "gentleness" in m["recovery"]["all"]
    assert sec["nominal"]["tracking"][0]["err_mps"] != sec["randomized"]["tracking"][0]["err_mps"]


def test_render_refuses_bad_input_with_status_2(bundle, tmp_path):
    d, _ = bundle
    r = run("render.py", "--bundle", str(d), "--scenario", "moonwalk", "--out", str(tmp_path / "v.mp4"))
    assert r.returncode == 2 and "moonwalk" in r.stderr
    r = run("render.py", "--bundle", str(d), "--scenario", "demo_supine", "--out", str(tmp_path / "v.avi"))
    assert r.returncode == 2 and ".mp4" in r.stderr
    r = run("render.py", "--bundle", str(d), "--scenario", "demo_supine", "--out", str(tmp_path / "v.mp4"),
            "--meshes", str(tmp_path / "no_meshes"))
    assert r.returncode == 2 and "--meshes" in r.stderr


def test_render_writes_an_mp4_with_the_frames(bundle, tmp_path):
    d, _ = bundle
    out = tmp_path / "v.mp4"
    r = run("render.py", "--bundle", str(d), "--scenario", "track_normal_vx+0.0_vy+0.0_wz+0.0", "--out", str(out),
            "--fps", "5", "--width", "160", "--height", "120")
    assert r.returncode == 0, r.stderr
    import imageio.v2 as imageio
    rd = imageio.get_reader(str(out))
    n = sum(1 for _ in rd)
    # 6 s scenario (1 s lead + 0 ramp + 5 s window) at 5 fps.
    assert n == 30
    assert rd.get_meta_data()["size"] == (160, 120)


def test_the_python_child_of_a_both_run_gets_this_runs_arguments():
    import evaluate

    argv = ["--bundle", "b", "--backend", "both", "--suite=full", "--seeds", "release", "--jobs", "2",
            "--conditions", "nominal,randomized", "--out", "o", "--build-dir", "x", "--sim-dt=0.005", "--kinds",
            "tracking"]
    assert evaluate.python_backend_argv(argv, Path("o/python")) == [
        "--bundle", "b", "--suite=full", "--seeds", "release", "--conditions", "nominal,randomized", "--kinds",
        "tracking", "--backend", "python", "--out", "o/python", "--no-progress"]
