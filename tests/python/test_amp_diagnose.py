"""sdamp.amp.diagnose: the per-feature separability measures against hand-derived values."""

import numpy as np
import pytest

from sdamp.amp.diagnose import Transitions, feature_table, ks_accuracy, logistic_accuracy, smd, velocity_consistency


def test_ks_accuracy_of_identical_disjoint_and_shifted_samples():
    rng = np.random.default_rng(0)
    a = rng.normal(size=4000)
    assert ks_accuracy(a, a) == pytest.approx(0.5)
    assert ks_accuracy(a, a + 100.0) == pytest.approx(1.0)
    # Two unit normals one std apart: KS = 2 Phi(0.5) - 1 = 0.3829, so (1 + KS) / 2 = 0.691
    assert ks_accuracy(a, rng.normal(size=4000) + 1.0) == pytest.approx(0.691, abs=0.02)


def test_standardized_mean_difference():
    a, b = np.array([1.0, 3.0]), np.array([0.0, 2.0])  # means 2 and 1, variances 1 and 1
    assert smd(a, b) == pytest.approx(1.0)
    assert smd(np.ones(3), np.ones(3)) == 0.0


def test_velocity_consistency_is_zero_for_velocities_that_are_the_positions_rate():
    from sdamp.motions.features import FEATURE_DIM, FEATURE_LAYOUT

    dt = 0.02
    rng = np.random.default_rng(1)
    s = rng.normal(size=(10, FEATURE_DIM))
    qd = rng.normal(size=(10, 29))
    s_next = s.copy()
    s[:, FEATURE_LAYOUT["joint_vel"]] = qd
    s_next[:, FEATURE_LAYOUT["joint_vel"]] = qd
    s_next[:, FEATURE_LAYOUT["joint_pos"]] = s[:, FEATURE_LAYOUT["joint_pos"]] + dt * qd
    res = velocity_consistency(Transitions(s, s_next, np.zeros(10)), dt)
    assert np.allclose(res, 0.0, atol=1e-12)


def test_feature_table_and_logistic_accuracy_find_the_one_column_that_differs():
    rng = np.random.default_rng(2)
    n, f = 2000, 6
    pol = Transitions(rng.normal(size=(n, f)), rng.normal(size=(n, f)), np.zeros(n))
    exp = Transitions(rng.normal(size=(n, f)), rng.normal(size=(n, f)), np.zeros(n))
    exp.s[:, 3] += 5.0
    exp.s_next[:, 3] += 5.0
    rows = feature_table(pol, exp, [f"c{i}" for i in range(f)], 0.02)
    assert rows[0]["feature"] == "c3" and rows[0]["acc_1d"] > 0.99 and rows[0]["smd"] < -4
    assert all(r["acc_1d"] < 0.6 for r in rows[1:])
    assert logistic_accuracy(np.c_[pol.s[:, 3], pol.s_next[:, 3]], np.c_[exp.s[:, 3], exp.s_next[:, 3]]) > 0.99
    assert logistic_accuracy(pol.s[:, :3], exp.s[:, :3]) < 0.56


@pytest.mark.parametrize("tool", ["amp_diagnose.py", "style_probe.py", "disc_offline.py"])
def test_tools_exit_2_naming_a_missing_run_or_checkpoint(tool, tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "tools" / tool
    out = subprocess.run([sys.executable, str(script), str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "RUN_OR_POLICY_DIR" in out.stderr and "train_cfg.json" in out.stderr
    (tmp_path / "train_cfg.json").write_text("{}")
    out = subprocess.run([sys.executable, str(script), str(tmp_path), "--checkpoint", str(tmp_path / "no.pt")],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "--checkpoint" in out.stderr and "no.pt" in out.stderr


def _band_records(n_parent=5, n=10):
    """Hand-made progress: a parent history (saturated D, no style), then a fine-tune whose even
    iterations train the discriminators (loco 0.6/0.8 alternating -> mean 0.7; rec 0.9) and
    whose style share is 0.4 throughout."""
    out = [{"iteration": i, "loss/loco/acc_policy": 1.0, "loss/rec/acc_policy": 1.0, "style_share": 0.01}
           for i in range(1, n_parent + 1)]
    for j in range(n):
        r = {"iteration": n_parent + 1 + j, "style_share": 0.4}
        if j % 2 == 0:
            r["loss/loco/acc_policy"] = 0.6 if j % 4 == 0 else 0.8
            r["loss/rec/acc_policy"] = 0.9
        else:
            r["loss/loco/acc_policy"] = float("nan")
        out.append(r)
    return out


def test_prior_band_means_over_the_trained_iterations_of_the_window():
    from sdamp.amp.diagnose import prior_band

    out = prior_band(_band_records(), last=10, after=5)
    assert (out["first"], out["last"], out["iterations"]) == (6, 15, 10)
    assert out["loco_updates"] == 5 and out["loco_acc_policy"] == pytest.approx((0.6 * 3 + 0.8 * 2) / 5)
    assert out["rec_acc_policy"] == pytest.approx(0.9) and out["style_share"] == pytest.approx(0.4)
    assert not out["passes"]  # D_rec at 0.9 is above the band
    whole = prior_band(_band_records(), last=15)  # the parent's saturated history mixed in
    assert whole["loco_acc_policy"] > out["loco_acc_policy"]
    with pytest.raises(ValueError, match="no progress record after iteration 99"):
        prior_band(_band_records(), after=99)


def test_prior_band_tool_exit_status_follows_the_verdict(tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path

    from sdamp.amp.runner import write_shipped_progress

    recs = _band_records()
    for r in recs[5:]:
        if "loss/rec/acc_policy" in r:
            r["loss/rec/acc_policy"] = 0.7
    write_shipped_progress(tmp_path / "progress.jsonl.xz", "".join(json.dumps(r) + "\n" for r in recs))
    script = Path(__file__).resolve().parents[2] / "tools" / "prior_band.py"
    run = lambda *a: subprocess.run([sys.executable, str(script), *a], capture_output=True, text=True, timeout=60)
    ok = run(str(tmp_path / "progress.jsonl.xz"), "--last", "10", "--after", "5")
    assert ok.returncode == 0 and "passes" in ok.stdout
    short = run(str(tmp_path), "--last", "500", "--after", "5")  # fewer iterations than the window
    assert short.returncode == 1 and "fewer than --last 500" in short.stdout
    missing = run(str(tmp_path / "nothing"))
    assert missing.returncode == 2 and "no progress history" in missing.stderr
