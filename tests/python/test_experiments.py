"""experiments/: tools/arm_summary.py still recomputes each arm comparison's README tables from its files."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
TOOL = ROOT / "tools" / "arm_summary.py"


def summary_tables(name: str) -> tuple[list[str], str]:
    here = ROOT / "experiments" / name
    out = subprocess.run([sys.executable, str(TOOL), str(here)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return [ln for ln in out.stdout.splitlines() if ln.startswith("|")], (here / "README.md").read_text()


def test_issue28_summary_is_the_readme_s():
    tables, readme = summary_tables("issue28_fine_tune")
    assert len(tables) > 20 and all(ln in readme for ln in tables)
    band = {ln.split("|")[1].strip(): ln.split("|")[6].strip() for ln in tables if "| 17611-18110 |" in ln}
    assert band == {"current": "False", "capped": "True", "lr5e5_t04": "True", "lr5e5_t06": "True"}


def test_arm_summary_names_a_bad_arms_file(tmp_path):
    def run():
        return subprocess.run([sys.executable, str(TOOL), str(tmp_path)], capture_output=True, text=True, timeout=60)

    out = run()
    assert out.returncode == 2 and "arms.json: no such file" in out.stderr
    (tmp_path / "arms.json").write_text(json.dumps({"arms": ["start", "a"], "start_iteration": -1}))
    out = run()
    assert out.returncode == 2 and "'start_iteration' must be an integer >= 0" in out.stderr
    (tmp_path / "arms.json").write_text(json.dumps({"arms": ["start", "a"], "start_iteration": 0}))
    out = run()
    assert out.returncode == 2 and "no folder for arm(s) start, a" in out.stderr


def test_issue28_paper_recipe_summary_is_the_readme_s():
    tables, readme = summary_tables("issue28_paper_recipe")
    assert len(tables) > 12 and all(ln in readme for ln in tables)
    acc = {ln.split("|")[1].strip(): float(ln.split("|")[3].split()[0]) for ln in tables if "| 1-350 |" in ln}
    assert acc["current"] > 0.85 and 0.55 <= acc["fixed"] <= 0.85  # the shipped D detects the policy; the capped one holds the band
    assert 0.55 <= acc["cap85"] <= 0.85


def test_issue28_cap80_summary_is_the_readme_s():
    tables, readme = summary_tables("issue28_cap80")
    assert len(tables) > 15 and all(ln in readme for ln in tables)
    band = {ln.split("|")[1].strip(): (ln.split("|")[2].strip(), ln.split("|")[6].strip()) for ln in tables
            if ln.count("|") == 7 and "updates)" in ln}
    assert band == {"current": ("1-350", "False"), "cap80": ("1-500", "True")}


ABLATIONS = ROOT / "experiments" / "issue30_ablations"
START_2783 = ROOT / "runs" / "g1_paper_2783"
"""The arms' start as the README's command names it: iteration 2783 of the paper run, shipped as a
candidate into the ignored runs/ (gone in a fresh clone: then the archive gives its iteration)."""


def ablate(out: Path, start: Path, archive: Path, arms: list[str], *extra: str, seed: int = 4):
    """The README's tools/ablate.py command (full suite) on ``arms`` of ``archive``."""
    return subprocess.run([sys.executable, str(ROOT / "tools" / "ablate.py"), "--out", str(out), "--start", str(start),
                           "--iterations", "916", "--seed", str(seed), "--set", "runner.save_interval=100", "--threads",
                           "2", "--eval-suite", "full", "--archive", str(archive), "--arms", ",".join(arms), *extra],
                          capture_output=True, text=True, timeout=300, cwd=ROOT)


def test_issue30_ablations_table_is_the_readme_s(tmp_path):
    """tools/ablate.py recomputes issue 30's full-suite table from the archive alone (nothing is
    trained or evaluated: every arm asked for is archived with its full-suite evaluation), and
    the README holds every row of it."""
    here = ABLATIONS
    arms = [a for a in ("gated66", "global", "gated37", "loco_no_vhat") if (here / a / "metrics_full.json.xz").is_file()]
    assert arms[:3] == ["gated66", "global", "gated37"]
    out = ablate(tmp_path, START_2783, here, arms)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "train:" not in out.stdout.split("# Ablations")[0] and "evaluate:" not in out.stdout.split("# Ablations")[0]
    rows = [ln for ln in (tmp_path / "ablations_full.md").read_text().splitlines() if ln.startswith("|")]
    readme = (here / "README.md").read_text()
    assert len(rows) > 60 and [ln for ln in rows if ln not in readme] == []
    band = next(ln for ln in rows if "prior band over the last 500 iterations" in ln)
    assert band.count("| yes") == len(arms)


def test_an_archived_table_from_a_start_at_another_iteration_exits_2_naming_both(tmp_path):
    """The archive records the iteration its arms started from (each history's first record, 2783);
    a --start that exists and is elsewhere (the shipped policies/g1_paper moved on to 3699) is
    refused, not summarized with the wrong iterations."""
    import torch

    start = tmp_path / "start"
    start.mkdir()
    (start / "train_cfg.json").write_text((ABLATIONS / "gated66" / "train_cfg.json").read_text())
    torch.save({"iter": 3699, "total_steps": 1}, start / "checkpoint.pt")
    out = ablate(tmp_path / "out", start, ABLATIONS, ["gated66", "gated37"])
    assert out.returncode == 2, out.stderr[-2000:]
    assert "is at iteration 3699" in out.stderr and "started at iteration 2783" in out.stderr, out.stderr


def test_a_baseline_from_another_ablation_is_paired_like_an_arm_of_the_same_table(tmp_path):
    """--baseline ARM_DIR (a replicate's comparison): gated37 paired against the archived gated66
    given as --baseline gives the same row as in the four-arm table, where gated66 is an arm."""
    out = ablate(tmp_path, START_2783, ABLATIONS, ["gated37"], "--baseline", str(ABLATIONS / "gated66"))
    assert out.returncode == 0, out.stderr[-2000:]
    rows = (tmp_path / "ablations_full.md").read_text().splitlines()
    assert next(r for r in rows if r.startswith("| | ")) == "| | `baseline` | `gated37` |"
    paired = next(r for r in rows if r.startswith("| `gated37` | 140 |"))
    assert paired in (ABLATIONS / "README.md").read_text()
    bad = ablate(tmp_path, START_2783, ABLATIONS, ["gated37"], "--baseline", str(ABLATIONS))
    assert bad.returncode == 2 and f"--baseline: {ABLATIONS} is not an archived arm" in bad.stderr, bad.stderr


def test_issue30_replicate_table_is_the_readme_s(tmp_path):
    """The recipe's arm and the arm without v_hat trained again with seed 5
    (experiments/issue30_ablations/seed5), tabled against seed 4's recipe arm as --baseline:
    recomputed from the three archives alone, every row is in the README."""
    out = ablate(tmp_path, START_2783, ABLATIONS / "seed5", ["gated66", "loco_no_vhat"], "--baseline",
                 str(ABLATIONS / "gated66"), seed=5)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "train:" not in out.stdout.split("# Ablations")[0]
    rows = [ln for ln in (tmp_path / "ablations_full.md").read_text().splitlines() if ln.startswith("|")]
    readme = (ABLATIONS / "README.md").read_text()
    assert len(rows) > 60 and [ln for ln in rows if ln not in readme] == []
    assert next(r for r in rows if r.startswith("| | ")) == "| | `baseline` | `gated66` | `loco_no_vhat` |"


def test_issue30_same_seed_pairing_of_the_replicates_is_the_readme_s(tmp_path):
    """Seed 5's arm without v_hat paired against seed 5's recipe arm: the README's figures."""
    out = ablate(tmp_path, START_2783, ABLATIONS / "seed5", ["loco_no_vhat"], "--baseline",
                 str(ABLATIONS / "seed5" / "gated66"), seed=5)
    assert out.returncode == 0, out.stderr[-2000:]
    paired = next(r for r in (tmp_path / "ablations_full.md").read_text().splitlines()
                  if r.startswith("| `loco_no_vhat` | 140 |"))
    assert paired == "| `loco_no_vhat` | 140 | 138 | +0.000 [-0.040, +0.030] | 64 / 65 / 9 | 1 | 1 / 1 |"
    readme = (ABLATIONS / "README.md").read_text()
    assert "+0.000 [-0.040, +0.030] (64 / 65 / 9, p = 1.0," in " ".join(readme.split())


def rendered_metrics(path: Path) -> str:
    """What tools/readme_status.py renders (target table, style line) from an archived python-backend
    metrics.json.xz."""
    import lzma
    sys.path.insert(0, str(ROOT / "tools"))
    import readme_status
    metrics = {"python": json.loads(lzma.open(path, "rt").read())}
    return readme_status.render(metrics, path.parent, path.name)


def test_issue30_mirror_tables_are_the_readme_s():
    """experiments/issue30_mirror: the release-target tables of the three dev-seed evaluations,
    rendered from the archived metrics, are the README's rows."""
    folder = ROOT / "experiments" / "issue30_mirror"
    readme = (folder / "README.md").read_text()
    for f in ("g1_paper_dev_metrics.json.xz", "mirror1_4100_metrics.json.xz", "mirror1_4631_metrics.json.xz"):
        rows = [ln for ln in rendered_metrics(folder / f).splitlines() if ln.startswith("| ")]
        assert len(rows) >= 14 and [r for r in rows if r not in readme] == [], f


STILL_WINDOWS = ((4032, 4131), (4132, 4231), (4232, 4331), (4332, 4431), (4432, 4531), (4532, 4631))
STILL_KEYS = ("env/Env/rew_stand_still", "task_reward", "env/Env/track_err_xy_normal", "env/Env/track_err_wz_normal",
              "env/Env/fallen_frac", "loss/loco/acc_policy", "loss/rec/acc_policy", "style_share")


def still_training_table(folder: Path) -> list[str]:
    """experiments/issue30_still's training table: per window of iterations, the mean of each of
    STILL_KEYS over the iterations that log it ("-" where none does, e.g. the start's stand_still)."""
    import lzma
    rows = [json.loads(ln) for ln in lzma.open(folder / "progress.jsonl.xz", "rt")]
    out = []
    for a, b in STILL_WINDOWS:
        w = [r for r in rows if a <= r["iteration"] <= b]
        cells = []
        for k in STILL_KEYS:
            v = [r[k] for r in w if r.get(k) is not None]
            cells.append(f"{sum(v) / len(v):.4f}" if v else "-")
        out.append(f"| {a}-{b} | " + " | ".join(cells) + " |")
    return out


def test_issue30_still_tables_are_the_readme_s():
    """experiments/issue30_still: the training table recomputed from the archived history, and the
    release-target tables of both arms' dev-seed evaluations rendered from the archived metrics,
    are the README's rows."""
    folder = ROOT / "experiments" / "issue30_still"
    readme = (folder / "README.md").read_text()
    table = still_training_table(folder)
    assert len(table) == len(STILL_WINDOWS) and [r for r in table if r not in readme] == []
    for f in ("still1_4631_metrics.json.xz", "still0_4099_metrics.json.xz"):
        rows = [ln for ln in rendered_metrics(folder / f).splitlines() if ln.startswith("| ")]
        assert len(rows) >= 14 and [r for r in rows if r not in readme] == [], f


def test_issue30_still_pair_table_reads_both_evaluations():
    """experiments/issue30_still's pair table against its control: every number in the arm's column
    is in the text readme_status renders from the arm's archived metrics, every number in the
    control's column in that of experiments/issue30_mirror's iteration 4631."""
    import re

    def numbers(path: Path) -> set[str]:
        return set(re.findall(r"\d+\.\d+", rendered_metrics(path)))

    arm = numbers(ROOT / "experiments" / "issue30_still" / "still1_4631_metrics.json.xz")
    control = numbers(ROOT / "experiments" / "issue30_mirror" / "mirror1_4631_metrics.json.xz")
    readme = (ROOT / "experiments" / "issue30_still" / "README.md").read_text()
    block = readme[readme.index("| target | `stand_still` -0.05 | control (no term) |"):].split("\n\n")[0]
    rows = [ln for ln in block.splitlines()[2:] if ln.startswith("| ")]
    assert len(rows) == 9
    for ln in rows:
        _, a, c = [x.strip() for x in ln.strip("|").split("|")]
        assert set(re.findall(r"\d+\.\d+", a)) <= arm, ln
        assert set(re.findall(r"\d+\.\d+", c)) <= control, ln
