"""tools/ablate.py: the arms' run.py command lines and its argument errors (the training itself is
run.py's, tested elsewhere)."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parents[2]
TOOL = ROOT / "tools" / "ablate.py"
sys.path.insert(0, str(TOOL.parent))
_spec = importlib.util.spec_from_file_location("ablate", TOOL)
ablate = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ablate)


def _sets(cmd: list[str]) -> list[str]:
    return [cmd[i + 1] for i, a in enumerate(cmd) if a == "--set"]


def _flag(cmd: list[str], name: str) -> str:
    return cmd[cmd.index(name) + 1]


def test_arms_from_one_start_resume_it_with_fresh_discriminators_and_one_change_each(tmp_path):
    start = tmp_path / "student"
    start.mkdir()
    torch.save({"iter": 120, "total_steps": 5}, start / "checkpoint.pt")
    (start / "train_cfg.json").write_text("{}")
    args = ablate.parse_args(["--out", str(tmp_path / "abl"), "--start", str(start), "--iterations", "916",
                              "--seed", "4", "--set", "amp.disc.gp_weight=40"])
    assert args.start_iteration == 120 and args.arm_list == ["gated66", "global", "gated37", "loco_no_vhat"]
    for arm, own in (("gated66", []), ("global", ['amp.discriminators="global"']),
                     ("gated37", [f"amp.gate_threshold={ablate.GATE_37!r}"]), ("loco_no_vhat", ["amp.loco_condition=false"])):
        cmd = ablate.train_command(arm, args)
        assert _flag(cmd, "--resume") == str(start) and _flag(cmd, "--out") == str(tmp_path / "abl" / arm)
        assert "--reset-discriminators" in cmd and "--preset" not in cmd
        assert _flag(cmd, "--max-iterations") == "1036" and _flag(cmd, "--seed") == "4"  # 120 + 916
        assert _sets(cmd) == ["amp.disc.gp_weight=40", *own]
    # An arm that has checkpoints of its own resumes itself, with the recipe it saved.
    (tmp_path / "abl" / "global" / "checkpoints").mkdir(parents=True)
    cmd = ablate.train_command("global", args)
    assert _flag(cmd, "--resume") == str(tmp_path / "abl" / "global") and not _sets(cmd) and "--out" not in cmd


def test_the_arms_are_evaluated_on_the_first_dev_seed_by_default(tmp_path):
    from sdamp.robot.seeds import EVAL_SEED_SETS

    args = ablate.parse_args(["--out", str(tmp_path)])
    assert args.eval_seed == EVAL_SEED_SETS["dev"].start


def test_arms_from_scratch_take_the_preset(tmp_path):
    args = ablate.parse_args(["--out", str(tmp_path), "--preset", "paper", "--arms", "loco_no_vhat", "--iterations", "7"])
    cmd = ablate.train_command("loco_no_vhat", args)
    assert _flag(cmd, "--preset") == "paper" and _flag(cmd, "--max-iterations") == "7" and "--resume" not in cmd
    assert _sets(cmd) == ["amp.loco_condition=false"]


@pytest.mark.parametrize("extra, message", [
    (["--arms", "gated66,nope"], "unknown arm(s) ['nope']"),
    (["--set", "no_equals"], "--set: 'no_equals' is not KEY=VALUE"),
    (["--start", "/nonexistent/folder"], "--start: /nonexistent/folder is not a policy folder (checkpoint.pt + train_cfg.json)"),
    (["--start", "tests"], "--start: tests is not a policy folder"),
    (["--iterations", "0"], "--iterations: 0 must be >= 1"),
    (["--eval-seed", "0"], "--eval-seed: 0 is not an evaluation seed"),   # tools/evaluate.py would refuse it after the training
])
def test_bad_arguments_exit_2_naming_them(extra, message, tmp_path):
    out = subprocess.run([sys.executable, str(TOOL), "--out", str(tmp_path), *extra],
                         capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert out.returncode == 2 and message in out.stderr, out.stderr


def test_a_run_directory_as_start_is_refused_with_the_way_to_make_a_policy_folder(tmp_path):
    """run.py resumes a run only into itself, so the arms need a policy folder to start from."""
    (tmp_path / "run" / "checkpoints").mkdir(parents=True)
    out = subprocess.run([sys.executable, str(TOOL), "--out", str(tmp_path / "abl"), "--start", str(tmp_path / "run")],
                         capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert out.returncode == 2 and "is a run directory" in out.stderr and "tools/ship_policy.py" in out.stderr, out.stderr


def test_an_arms_summary_counts_only_its_own_iterations_and_reads_the_release_targets(tmp_path):
    """A run resumed from a policy folder carries the folder's history: the summary's iterations,
    steps, wall time, means and prior band come from the arm's own records only, and the
    evaluation rows hold the release targets' cells (sdamp.eval.targets) with the misses marked."""
    import json

    run = tmp_path / "arm"
    (run / "eval").mkdir(parents=True)
    rows = []
    for it in range(1, 21):
        own = it > 10   # parent: accuracy 1.0 and share 0; the arm: 0.7 / 0.8 and 0.4
        rows.append({"iteration": it, "total_steps": 100 * it, "wall_s": 2.0 * it, "style_share": 0.4 if own else 0.0,
                     "loss/loco/acc_policy": 0.7 if own else 1.0, "loss/rec/acc_policy": 0.8 if own else 1.0,
                     "env/Env/fallen_frac": 0.1 if own else 0.9})
    (run / "progress.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    tracking = [{"mode": "normal", "cmd_vx": v, "cmd_vy": 0.0, "cmd_wz": 0.0, "survived": True, "err_mps": e,
                 "yaw_drift_rps": 0.01, "lateral_drift_mps": 0.02, "mean_wz_rps": 0.0} for v, e in ((0.5, 0.04), (1.0, 0.12))]
    metrics = {"tracking": tracking,
               "tracking_summary": {"normal": {"per_command": [{"cmd_vx": 0.5, "err_vx_worst_mps": 0.04},
                                                               {"cmd_vx": 1.0, "err_vx_worst_mps": 0.12}]}},
               "recovery": {"all": {"success_rate": 0.97, "ci95": [0.93, 0.99], "median_time_s": 2.0}}}
    (run / "eval" / "metrics.json").write_text(json.dumps(metrics))
    s = ablate.summarize(run, after=10)
    assert (s["iterations"], s["env_steps"], s["wall_s"]) == (10, 1000, 20.0)
    assert s["train"]["fallen share"] == pytest.approx(0.1)
    assert s["train"]["last 10 iterations: D_loco accuracy, policy samples"] == pytest.approx(0.7)
    assert s["train"]["last 10 iterations: style share"] == pytest.approx(0.4)
    from sdamp.amp.diagnose import ACC_POLICY_BAND, MIN_STYLE_SHARE

    band = ablate.BAND_LABEL.format(window=ablate.BAND_WINDOW, lo=ACC_POLICY_BAND[0], hi=ACC_POLICY_BAND[1], share=MIN_STYLE_SHARE)
    assert s["train"][band] == "no"   # 10 of the 500 iterations it needs
    # An arm without D_loco (global): the band over the discriminator it has.
    for r in rows:
        r["loss/loco/acc_policy"] = float("nan")
    rows += [dict(rows[-1], iteration=it, total_steps=100 * it, wall_s=2.0 * it) for it in range(21, 521)]
    (run / "progress.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert ablate.summarize(run, after=10)["train"][band] == "yes"   # 510 own iterations, D_rec 0.8, share 0.4
    ev = s["eval"]
    assert ev["forward tracking error, normal (m/s)"] == pytest.approx(0.08) and ev["forward trials survived (normal)"] == "2/2"
    normal = next(k for k in ev if k.startswith("forward, normal mode") and k.endswith("(nominal)"))
    assert ev[normal] == "0.120 (missed)"
    getup = next(k for k in ev if k.startswith("getting up from the held-out bank") and k.endswith("(nominal)"))
    assert ev[getup] == "0.970 [0.930, 0.990]"


def test_an_archived_arm_gives_the_same_summary_and_is_not_trained_again(tmp_path):
    """--archive keeps a finished arm's own history (and the start's record), evaluation and recipe;
    the summary from the archive equals the one from the run dir, and run_arm takes the archive
    without training or evaluating (nothing to run here: the run dir does not even exist)."""
    import json

    run = tmp_path / "runs" / "gated66"
    (run / "eval").mkdir(parents=True)
    rows = [{"iteration": it, "total_steps": 100 * it, "wall_s": 2.0 * it, "style_share": 0.4,
             "loss/loco/acc_policy": 0.7, "loss/rec/acc_policy": 0.8} for it in range(1, 21)]
    (run / "progress.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (run / "eval" / "metrics.json").write_text(json.dumps({"tracking": [], "recovery": {}}))
    (run / "eval" / "report.md").write_text("# report\n")
    (run / "train_cfg.json").write_text("{}")
    ablate.archive_arm(run, tmp_path / "archive" / "gated66", after=10)
    assert sorted(p.name for p in (tmp_path / "archive" / "gated66").iterdir()) == sorted(ablate.ARCHIVE_FILES)
    assert ablate.summarize(tmp_path / "archive" / "gated66", after=10) == ablate.summarize(run, after=10)
    args = ablate.parse_args(["--out", str(tmp_path / "elsewhere"), "--archive", str(tmp_path / "archive")])
    assert ablate.run_arm("gated66", args) == tmp_path / "archive" / "gated66"
    assert ablate.archived("global", args) is None


def test_the_full_suite_has_its_own_folder_and_archive_names_and_every_kind(tmp_path, monkeypatch, capsys):
    """--eval-suite full evaluates a trained arm into eval_full (every kind: sequences and pushes
    too) and archives it beside the quick suite's evaluation; an archived arm without that
    evaluation and without its run is an error naming the missing file, exit 1, nothing run."""
    import json

    run = tmp_path / "runs" / "global"
    for d in ("eval", "eval_full", "bundle"):
        (run / d).mkdir(parents=True)
    (run / "bundle" / "bundle.json").write_text("{}")
    rows = [{"iteration": it, "total_steps": 100 * it, "wall_s": 2.0 * it, "style_share": 0.4,
             "loss/loco/acc_policy": 0.7, "loss/rec/acc_policy": 0.8} for it in range(1, 21)]
    (run / "progress.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    quick = {"tracking": [], "recovery": {"all": {"success_rate": 1.0, "ci95": [0.78, 1.0], "median_time_s": 1.4}}}
    full = {"tracking": [], "recovery": {"all": {"success_rate": 0.96, "ci95": [0.91, 0.98], "median_time_s": 1.5}}}
    (run / "eval" / "metrics.json").write_text(json.dumps(quick))
    (run / "eval_full" / "metrics.json").write_text(json.dumps(full))
    for d in ("eval", "eval_full"):
        (run / d / "report.md").write_text(f"# {d}\n")
    (run / "train_cfg.json").write_text("{}")
    archive = tmp_path / "archive"
    ablate.archive_arm(run, archive / "global", after=10)
    ablate.archive_arm(run, archive / "global", after=10, suite="full")
    assert sorted(p.name for p in (archive / "global").iterdir()) == sorted(
        ablate.ARCHIVE_FILES + ablate.suite_files("full"))
    assert (archive / "global" / "eval_report_full.md").read_text() == "# eval_full\n"
    for suite, rate in (("quick", 1.0), ("full", 0.96)):
        s = ablate.summarize(archive / "global", after=10, suite=suite)
        assert s == ablate.summarize(run, after=10, suite=suite)
        assert s["eval"]["get-up success, all"] == rate
    # The evaluation command of each suite.
    calls = []
    monkeypatch.setattr(ablate.subprocess, "run", lambda cmd, **kw: calls.append(cmd))
    (run / "eval_full" / "metrics.json").unlink()
    args = ablate.parse_args(["--out", str(tmp_path / "runs"), "--eval-suite", "full"])
    ablate.run_arm("global", args)
    evals = [c for c in calls if c[1].endswith("evaluate.py")]
    assert len(evals) == 1 and _flag(evals[0], "--suite") == "full" and "--kinds" not in evals[0]
    assert _flag(evals[0], "--out") == str(run / "eval_full") and _flag(evals[0], "--conditions") == "nominal"
    # The probes, once each, into the arm's folder (none of their files there yet).
    probes = {Path(c[1]).name: c for c in calls if c not in evals}
    assert sorted(probes) == ["self_contact.py", "style_probe.py"]
    assert _flag(probes["style_probe.py"], "--json") == str(run / "style_probe.json") and probes["style_probe.py"][2] == str(run)
    # Archived with the quick suite only, its run gone: no training, no evaluation, a named error.
    calls.clear()
    only_quick = tmp_path / "archive2"
    ablate.archive_arm(run, only_quick / "global", after=10)
    code = ablate.main(["--out", str(tmp_path / "gone"), "--arms", "global", "--eval-suite", "full",
                        "--archive", str(only_quick)])
    assert code == 1 and not calls
    assert "metrics_full.json.xz" in capsys.readouterr().err


def test_the_report_pairs_each_arms_get_up_times_with_the_baselines_on_the_same_poses():
    base = {f"recovery_flat_prone_{i:03d}": 1.0 + 0.1 * i for i in range(10)}
    arm = {k: v + 0.5 for k, v in base.items()}
    arm["recovery_flat_prone_000"] = None                  # one pose only the arm failed
    summaries = {"gated66": {"getup_times": base}, "global": {"getup_times": arm}, "gated37": {"getup_times": {}}}
    lines = ablate.paired_lines(summaries)
    rows = [ln for ln in lines if ln.startswith("| `")]
    assert len(rows) == 1 and rows[0].startswith("| `global` | 10 | 9 | +0.500 [+0.500, +0.500] | 0 / 9 / 0 |")
    assert rows[0].endswith("| 0.003906 | 0 / 1 |")           # 2 / 2^9
    assert ablate.paired_lines({"global": {"getup_times": arm}}) == []   # no baseline, no pairing


def test_the_table_puts_each_walking_regimes_gait_figures_beside_the_clips(tmp_path):
    import json

    run = tmp_path / "arm"
    (run / "eval").mkdir(parents=True)
    (run / "progress.jsonl").write_text(json.dumps({"iteration": 1, "total_steps": 10, "wall_s": 1.0}) + "\n")
    pol = {"cadence_spm": 280.0, "stride_length_m": 0.2, "arm_swing_left_rad": 0.1, "arm_swing_right_rad": 0.3}
    clip = {"cadence_spm": 73.5, "stride_length_m": 0.75, "arm_swing_left_rad": 0.5, "arm_swing_right_rad": 0.7}
    style = {"walk": {"cmd_vx_mps": 0.5, "clip_distance": 1.1, "figures": {"policy": pol, "clip": clip}},
             "getup": {"clip_distance": 1.3, "figures": {"policy": pol, "clip": clip}}}
    (run / "eval" / "metrics.json").write_text(json.dumps({"tracking": [], "recovery": {}, "style": style,
                                                           "gate": {"threshold": 0.6, "share_rec": 0.04}}))
    ev = ablate.summarize(run)["eval"]
    assert ev["gate: share of the evaluation's transitions on rec (|g_z + 1| > 0.6)"] == 0.04
    assert ev["walk at 0.5 m/s: cadence_spm (clip 73.5)"] == 280.0
    assert ev["walk at 0.5 m/s: arm swing, mean of left and right (rad) (clip 0.6)"] == pytest.approx(0.2)
    assert not any(k.startswith("getup at") for k in ev) and ev["clip distance, getup"] == 1.3


def test_the_probes_files_give_the_arm_force_and_the_style_probes_order(tmp_path):
    import json

    (tmp_path / "self_contact.json").write_text(json.dumps({"commands": [
        {"cmd_vx": 0.0, "arm_force_mean_n": 3.25}, {"cmd_vx": 0.5, "arm_force_mean_n": 8.5}]}))
    scores = [{"regime": "walk", "source": src, "score": v} for src, v in
              (("clip", 0.9), ("policy", 0.7), ("arms_frozen", 0.6), ("random", 0.5), ("still", 0.75))]
    (tmp_path / "style_probe.json").write_text(json.dumps({"ranked": {"walk": True}, "scores": scores}))
    rows = ablate.probe_rows(tmp_path)
    assert rows["self-contact: arm force on the body at 0.5 m/s (N)"] == 8.5
    assert rows["style probe, walk: clip / policy / arms_frozen / random / still (ranked?)"] == "0.9 / 0.7 / 0.6 / 0.5 / 0.75 (yes)"
    assert ablate.probe_rows(tmp_path / "none") == {}
