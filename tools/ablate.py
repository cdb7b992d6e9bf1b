"""The ablations of issues 8 and 30: the same training recipe, seed and budget, one change per arm.

    python tools/ablate.py --out runs/ablation [--iterations 300] [--seed 1] [--preset full|paper|smoke]
                           [--start POLICY_DIR] [--set KEY=VALUE ...]
                           [--arms gated66,global,gated37,loco_no_vhat] [--threads 2] [--eval-suite quick]
                           [--report FILE.md] [--archive DIR] [--baseline ARM_DIR]

Without ``--start`` every arm trains from scratch with ``--preset``; with it, every arm starts
from that one checkpoint (issue 30: "same start checkpoint"), with fresh discriminators
(``run.py --resume START --out OUT/<arm> --reset-discriminators``), its recipe, and
``--iterations`` more iterations. ``--set`` goes to every arm, before the arm's own change. When
every arm asked for is in ``--archive`` with the suite's evaluation, a ``--start`` that no longer
exists is taken at the iteration the archive records (its histories' first record); one that
exists must be at that iteration (exit 2 otherwise).

Arms (each a ``run.py --preset P --seed S --max-iterations K`` with ``--set`` changes):
- ``gated66``: the paper's two gated discriminators, gate |g_z + 1| > 0.6 (66.4 deg), the
  baseline; identical to the ``paper`` preset's recipe.
- ``global``: one discriminator on all three clips (``amp.discriminators=global``).
- ``gated37``: the gate at a tilt of 37 deg, |g_z + 1| > 1 - cos(37 deg) = 0.2014 (the paper's
  text says "about 37 deg"; its equation says 0.6). Only the AMP gate moves: the env's
  fallen criterion (``rewards.fallen_gate_threshold``) stays at 0.6, so the task reward is the
  same in every arm.
- ``loco_no_vhat``: D_loco without the condition v_hat, its expert rows from the walk and the run
  clip half the time each (``amp.loco_condition=false``): the walk and run clips mixed.

Each arm is trained into OUT/<arm>, exported, and evaluated with ``tools/evaluate.py --backend
python --suite <eval-suite>`` (nominal): the quick suite with ``--kinds tracking,recovery`` into
OUT/<arm>/eval, the full suite with every kind (sequences and pushes too) into OUT/<arm>/eval_full.
Then, once per arm, ``PROBES``: ``tools/self_contact.py`` (the arms' force on the body) and
``tools/style_probe.py`` (its own discriminators' scores of clip, policy, arms held in, random
motion and standing still). A finished arm (bundle and that suite's metrics present) is not redone; a half-trained one resumes
from its checkpoints; a trained arm run again with the other suite is only evaluated. With
``--archive DIR`` each finished arm's history (from the start's iteration on), evaluation and
recipe are also written to DIR/<arm> (``ARCHIVE_FILES``, a few hundred kB; the full suite's
evaluation as ``metrics_full.json.xz`` and ``eval_report_full.md``), and an arm found there with
the suite's evaluation is taken from there: the table survives the loss of the ignored ``runs/``.
``--baseline ARM_DIR`` puts a finished arm of another ablation from the same start (archived, e.g.
a replicate's other seed) into the table as its first column, ``baseline``, and pairs every arm's
get-up times against it. The table (training statistics averaged over the last 10 % of
iterations, the evaluation metrics, and every release target the evaluation measures, as ``sdamp.eval.targets`` reads it) goes to
OUT/ablations.json and the --report file (default OUT/ablations.md; with the full suite
OUT/ablations_full.json and OUT/ablations_full.md). Exit status 2 on bad arguments, 1 when a
training or evaluation fails or an archived arm lacks the suite's evaluation and its run is gone.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

import training_curves
from sdamp.eval.report import conditions_of
from sdamp.eval.targets import TARGETS, cell
from sdamp.robot.gate import GATE_THRESHOLD

GATE_37 = 1.0 - math.cos(math.radians(37.0))
ARMS = {
    "gated66": {},
    "global": {"amp.discriminators": "global"},
    "gated37": {"amp.gate_threshold": GATE_37},
    "loco_no_vhat": {"amp.loco_condition": False},
}
STYLE_FIGURES = ("cadence_spm", "stride_length_m", "double_support_fraction", "flight_fraction", "pelvis_height_mean_m")
"""Gait figures of each style regime put beside the clip's in the table (``metrics.json`` style.<regime>.figures)."""
BAND_WINDOW = 500
"""Iterations in issue 28's prior band (its "last 500 trained iterations")."""
BAND_LABEL = ("prior band over the last {window} iterations (accuracies of the arm's discriminators {lo}-{hi}, "
              "style share >= {share}) holds")
TRAIN_KEYS = {
    "fallen share": "env/Env/fallen_frac",
    "forward tracking error, normal (m/s)": "env/Env/track_err_xy_normal",
    "task reward per step": "task_reward",
    "style reward per step": "style_reward",
    "transitions routed to the rec slot": "gate_rec_fraction",
    "D_rec accuracy, policy samples": "loss/rec/acc_policy",
    "D_loco accuracy, policy samples": "loss/loco/acc_policy",
    "style share of the per-step reward": "style_share",
    "episode length (s)": "env/Env/episode_length_s",
}


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, required=True, help="folder of the arms' run directories")
    p.add_argument("--iterations", type=int, default=300, help="PPO iterations per arm (default 300)")
    p.add_argument("--seed", type=int, default=1, help="training seed of every arm (default 1)")
    p.add_argument("--preset", choices=("smoke", "full", "paper"), default="full")
    p.add_argument("--start", type=Path, default=None, metavar="POLICY_DIR",
                   help="start every arm from this policy folder (checkpoint.pt + train_cfg.json), fresh discriminators")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                   help="a train config change for every arm, as run.py's --set (repeatable)")
    p.add_argument("--arms", default=",".join(ARMS), help="comma-separated subset of " + ",".join(ARMS))
    p.add_argument("--threads", type=int, default=2, help="physics threads per run")
    p.add_argument("--eval-suite", choices=("quick", "full"), default="quick")
    p.add_argument("--eval-seed", type=int, default=None,
                   help="evaluation seed (default: the first dev seed, tools/evaluate.py --seeds dev)")
    p.add_argument("--report", type=Path, default=None, help="markdown table (default OUT/ablations.md)")
    p.add_argument("--baseline", type=Path, default=None, metavar="ARM_DIR",
                   help="a finished arm of another ablation from the same start (an --archive folder, e.g. "
                        "experiments/issue30_ablations/gated66), shown as the first column `baseline` and the arm "
                        "every other is paired against (a replicate with another --seed)")
    p.add_argument("--archive", type=Path, default=None, metavar="DIR",
                   help="keep each finished arm's history, evaluation and recipe in DIR/<arm> (e.g. under "
                        "experiments/, committed); an arm found there is not trained or evaluated again")
    args = p.parse_args(argv)
    arms = [a for a in args.arms.split(",") if a]
    bad = [a for a in arms if a not in ARMS]
    if bad or not arms:
        p.error(f"--arms: unknown arm(s) {bad}; known: {', '.join(ARMS)}")
    if args.iterations < 1:
        p.error(f"--iterations: {args.iterations} must be >= 1")
    if args.threads < 1:
        p.error(f"--threads: {args.threads} must be >= 1")
    bad = [o for o in args.overrides if "=" not in o]
    if bad:
        p.error(f"--set: {bad[0]!r} is not KEY=VALUE")
    args.arm_list = arms
    if args.baseline is not None:
        need = ("progress.jsonl.xz", suite_files(args.eval_suite)[0])
        missing = [f for f in need if not (args.baseline / f).is_file()]
        if missing:
            p.error(f"--baseline: {args.baseline} is not an archived arm with the {args.eval_suite} suite's "
                    f"evaluation (no {', '.join(missing)})")
    from sdamp.robot.seeds import EVAL_SEED_SETS, seed_set

    if args.eval_seed is None:
        args.eval_seed = EVAL_SEED_SETS["dev"].start  # arms are compared, never shipped: the dev seeds
    elif seed_set(args.eval_seed) is None:
        p.error(f"--eval-seed: {args.eval_seed} is not an evaluation seed (dev or release, sdamp.robot.seeds)")
    args.start_iteration = 0
    if args.start is not None:
        # Every arm asked for archived with the suite's evaluation: the start is only needed for its
        # iteration, which the archive records (a start folder of the ignored runs/ may be gone).
        try:
            from_archive = archived_start(arms, args) if all(archived(a, args) is not None for a in arms) else None
        except ValueError as e:
            p.error(f"--archive: {e}")
        if from_archive is not None and not args.start.exists():
            args.start_iteration = from_archive[0]
        else:
            try:
                args.start_iteration = start_iteration(args.start)
            except (FileNotFoundError, RuntimeError) as e:  # sdamp.amp.runner.CheckpointError is a RuntimeError
                p.error(f"--start: {e}")
        if from_archive is not None and from_archive[0] != args.start_iteration:
            p.error(f"--start: {args.start} is at iteration {args.start_iteration}, but the archived arms started at "
                    f"iteration {from_archive[0]} ({from_archive[1]}'s first record): give the start they were "
                    f"trained from")
    if args.baseline is not None:
        first = first_iteration(args.baseline / "progress.jsonl.xz")
        if first != args.start_iteration:
            p.error(f"--baseline: {args.baseline} started at iteration {first} (its progress.jsonl.xz's first record), "
                    f"the arms at {args.start_iteration}: a baseline must come from the same start")
    return args


def first_iteration(history: Path) -> int:
    """The iteration of an archived ``progress.jsonl.xz``'s first record: its start's (``archive_arm``)."""
    import lzma

    with lzma.open(history, "rt") as fh:
        return int(json.loads(fh.readline())["iteration"])


def archived_start(arms: list[str], args) -> tuple[int, Path] | None:
    """(the iteration the archived arms started from, the history that says so; ``first_iteration``);
    None for no arm. ValueError, naming them, when the arms started from different iterations."""
    starts = {}
    for arm in arms:
        f = args.archive / arm / "progress.jsonl.xz"
        starts[arm] = (first_iteration(f), f)
    if len({it for it, _ in starts.values()}) > 1:
        raise ValueError("the archived arms started from different iterations: "
                         + ", ".join(f"{a} {it} ({f})" for a, (it, f) in starts.items()))
    return next(iter(starts.values()), None)


def start_iteration(start: Path) -> int:
    """The iteration of the checkpoint ``run.py --resume START --out ...`` loads: a policy folder's
    checkpoint.pt. A run directory is refused (run.py resumes a run only into itself): ship a
    candidate of it first."""
    from sdamp.amp.runner import load_checkpoint

    if not (start / "checkpoint.pt").is_file() or not (start / "train_cfg.json").is_file():
        what = "a run directory" if (start / "checkpoints").is_dir() else "not a policy folder"
        raise FileNotFoundError(f"{start} is {what} (checkpoint.pt + train_cfg.json); make one from a run's checkpoint "
                                "with tools/ship_policy.py RUN --checkpoint RUN/checkpoints/model_<N>.pt --out runs/<name>")
    return int(load_checkpoint(start / "checkpoint.pt")["iter"])


def train_command(arm: str, args) -> list[str]:
    """The run.py command line that trains (or resumes) arm ``arm`` into OUT/<arm>."""
    run_dir = args.out / arm
    cmd = [sys.executable, str(ROOT / "python/train/run.py"), "--seed", str(args.seed),
           "--max-iterations", str(args.start_iteration + args.iterations), "--threads", str(args.threads)]
    if (run_dir / "checkpoints").is_dir():
        return cmd + ["--resume", str(run_dir)]  # its own recipe, changes included
    if args.start is not None:
        cmd += ["--resume", str(args.start), "--out", str(run_dir), "--reset-discriminators"]
    else:
        cmd += ["--preset", args.preset, "--out", str(run_dir)]
    for override in args.overrides:
        cmd += ["--set", override]
    for key, value in ARMS[arm].items():
        cmd += ["--set", f"{key}={json.dumps(value)}"]
    return cmd


ARCHIVE_FILES = ("progress.jsonl.xz", "metrics.json.xz", "eval_report.md", "train_cfg.json", "config_changes.jsonl")
"""What ``--archive`` keeps of a finished arm: enough to recompute its row of the table (the quick
suite's evaluation; a full-suite one adds ``suite_files("full")``)."""


PROBES = {
    "self_contact.json": ("tools/self_contact.py",),
    "style_probe.json": ("tools/style_probe.py", "--robots", "8", "--seconds", "4"),
}
"""Per arm, once, after its evaluation: the arms-on-body force (docs/eval.md, "Self-contact") and
the style probe of its own discriminators (issue 28), each tool's ``--json`` in the arm's folder
and in the archive."""


def eval_dir_name(suite: str) -> str:
    """An arm's evaluation folder in its run directory: ``eval`` (quick), ``eval_full`` (full)."""
    return "eval" if suite == "quick" else f"eval_{suite}"


def suite_files(suite: str) -> tuple[str, str]:
    """The archive's (metrics, report) file names of an evaluation suite."""
    return ("metrics.json.xz", "eval_report.md") if suite == "quick" else (f"metrics_{suite}.json.xz",
                                                                           f"eval_report_{suite}.md")


def archived(arm: str, args) -> Path | None:
    """The arm's folder in ``--archive`` when it holds a finished arm with the suite's evaluation, else None."""
    if args.archive is None:
        return None
    d = args.archive / arm
    return d if all((d / f).is_file() for f in ("progress.jsonl.xz", suite_files(args.eval_suite)[0])) else None


def archive_arm(run_dir: Path, dst: Path, after: int, suite: str = "quick") -> None:
    """Write a finished arm's history from the start's iteration on (its own, and the start's
    record for the differences), its evaluation of ``suite`` and its recipe into ``dst``
    (``ARCHIVE_FILES``, the suite's evaluation under ``suite_files(suite)``)."""
    import lzma
    import shutil

    dst.mkdir(parents=True, exist_ok=True)
    lines = [ln for ln in (run_dir / "progress.jsonl").read_text().splitlines() if ln.strip()]
    kept = [ln for ln in lines if json.loads(ln)["iteration"] >= after]
    (dst / "progress.jsonl.xz").write_bytes(lzma.compress(("\n".join(kept) + "\n").encode()))
    metrics, report = suite_files(suite)
    eval_dir = run_dir / eval_dir_name(suite)
    (dst / metrics).write_bytes(lzma.compress((eval_dir / "metrics.json").read_bytes()))
    shutil.copy2(eval_dir / "report.md", dst / report)
    shutil.copy2(run_dir / "train_cfg.json", dst / "train_cfg.json")
    changes = run_dir / "config_changes.jsonl"
    (dst / "config_changes.jsonl").write_text(changes.read_text() if changes.is_file() else "")
    for name in PROBES:
        if (run_dir / name).is_file():
            shutil.copy2(run_dir / name, dst / name)


def run_arm(arm: str, args) -> Path:
    done = archived(arm, args)
    if done is not None:
        print(f"[{arm}] finished: {done}", flush=True)
        return done
    run_dir = args.out / arm
    bundle = run_dir / "bundle"
    if not (bundle / "bundle.json").is_file():
        if args.archive is not None and (args.archive / arm / "progress.jsonl.xz").is_file():
            raise ArmMissing(f"{arm}: {args.archive / arm} has the trained arm but no {args.eval_suite}-suite "
                             f"evaluation ({suite_files(args.eval_suite)[0]}), and its bundle {bundle} is gone; "
                             "evaluate it from a copy of its run or train it again without --archive")
        cmd = train_command(arm, args)
        print(f"[{arm}] train: {' '.join(cmd)}", flush=True)
        subprocess.run(cmd, check=True, cwd=ROOT)
    eval_dir = run_dir / eval_dir_name(args.eval_suite)
    if not (eval_dir / "metrics.json").is_file():
        cmd = [sys.executable, str(ROOT / "tools/evaluate.py"), "--bundle", str(bundle), "--backend", "python",
               "--suite", args.eval_suite, "--seed", str(args.eval_seed), "--conditions", "nominal",
               *(["--kinds", "tracking,recovery"] if args.eval_suite == "quick" else []),
               "--out", str(eval_dir), "--no-progress"]
        print(f"[{arm}] evaluate: {' '.join(cmd)}", flush=True)
        subprocess.run(cmd, check=True, cwd=ROOT)
    for name, (tool, *extra) in PROBES.items():
        if not (run_dir / name).is_file():
            cmd = [sys.executable, str(ROOT / tool), str(run_dir), *extra, "--json", str(run_dir / name)]
            print(f"[{arm}] probe: {' '.join(cmd)}", flush=True)
            subprocess.run(cmd, check=True, cwd=ROOT)
    if args.archive is not None:
        archive_arm(run_dir, args.archive / arm, args.start_iteration, args.eval_suite)
        print(f"[{arm}] archived in {args.archive / arm}", flush=True)
    return run_dir


class ArmMissing(RuntimeError):
    """An arm that can be neither taken from the archive nor evaluated (its run is gone)."""


def summarize(run_dir: Path, after: int = 0, suite: str = "quick") -> dict:
    """Training statistics of one arm's own iterations (those above ``after``, the start's: a run
    resumed from a policy folder carries the folder's history): means over the last 10 % of them
    and issue 28's prior band over the last 500 (``sdamp.amp.diagnose.prior_band``); and its
    evaluation metrics."""
    from sdamp.amp.diagnose import ACC_POLICY_BAND, MIN_STYLE_SHARE, prior_band

    import lzma

    text = ((run_dir / "progress.jsonl").read_text() if (run_dir / "progress.jsonl").is_file()
            else lzma.decompress((run_dir / "progress.jsonl.xz").read_bytes()).decode())
    every = [json.loads(ln) for ln in text.splitlines() if ln.strip()]
    records = [r for r in every if r["iteration"] > after]
    before = [r for r in every if r["iteration"] <= after]
    base = before[-1] if before else {"total_steps": 0, "wall_s": 0.0}
    tail = records[-max(1, len(records) // 10):]
    train = {label: training_curves.mean_of(tail, key) for label, key in TRAIN_KEYS.items()}
    band = prior_band(records, last=BAND_WINDOW)
    train[f"last {band['iterations']} iterations: D_loco accuracy, policy samples"] = band["loco_acc_policy"]
    train[f"last {band['iterations']} iterations: D_rec accuracy, policy samples"] = band["rec_acc_policy"]
    train[f"last {band['iterations']} iterations: style share"] = band["style_share"]
    # Over the discriminators the arm has (``global`` trains no D_loco: its accuracy is NaN).
    accs = [band[f"{k}_acc_policy"] for k in ("loco", "rec") if math.isfinite(band[f"{k}_acc_policy"])]
    holds = (band["iterations"] >= BAND_WINDOW and bool(accs) and band["style_share"] >= MIN_STYLE_SHARE
             and all(ACC_POLICY_BAND[0] <= a <= ACC_POLICY_BAND[1] for a in accs))
    train[BAND_LABEL.format(window=BAND_WINDOW, lo=ACC_POLICY_BAND[0], hi=ACC_POLICY_BAND[1], share=MIN_STYLE_SHARE)] = (
        "yes" if holds else "no")
    live = run_dir / eval_dir_name(suite) / "metrics.json"
    m = json.loads(live.read_text() if live.is_file()
                   else lzma.decompress((run_dir / suite_files(suite)[0]).read_bytes()).decode())
    normal = [t for t in m["tracking"] if t["mode"] == "normal" and t["cmd_vy"] == 0 and t["cmd_wz"] == 0]
    errs = [t["err_mps"] for t in normal if t["err_mps"] is not None]
    evaluation = {
        "forward trials survived (normal)": f"{sum(t['survived'] for t in normal)}/{len(normal)}",
        "forward tracking error, normal (m/s)": sum(errs) / len(errs) if errs else None,
        **{f"get-up success, {pose}": v["success_rate"] for pose, v in m["recovery"].items()},
        **{f"clip distance, {regime}": st.get("clip_distance") for regime, st in m.get("style", {}).items()},
    }
    gate = m.get("gate") or {}
    if gate.get("share_rec") is not None:
        evaluation[f"gate: share of the evaluation's transitions on rec (|g_z + 1| > {fmt(gate.get('threshold'))})"] = (
            gate["share_rec"])
    for regime, st in m.get("style", {}).items():  # the gait figures against the clip's (sdamp.eval.style)
        if st.get("cmd_vx_mps") is None:
            continue  # the get-up regime: no gait to compare
        fig = st.get("figures") or {}
        pol, clip = fig.get("policy") or {}, fig.get("clip") or {}
        for key in STYLE_FIGURES:
            if key in pol or key in clip:
                evaluation[f"{regime} at {fmt(st.get('cmd_vx_mps'))} m/s: {key} (clip {fmt(clip.get(key))})"] = pol.get(key)
        if "arm_swing_left_rad" in pol:
            evaluation[f"{regime} at {fmt(st.get('cmd_vx_mps'))} m/s: arm swing, mean of left and right (rad) "
                       f"(clip {fmt((clip['arm_swing_left_rad'] + clip['arm_swing_right_rad']) / 2)})"] = (
                (pol["arm_swing_left_rad"] + pol["arm_swing_right_rad"]) / 2)
    for cond, sections in conditions_of(m).items():  # the release targets' own cells (sdamp.eval.targets)
        for t in TARGETS:
            if cond in t.conditions:
                text, ok = cell(t, sections)
                if ok is not None:
                    evaluation[f"{t.label} [goal {t.goal}] ({cond})"] = text + ("" if ok else " (missed)")
    last = records[-1]
    evaluation.update(probe_rows(run_dir))
    getup = {t["name"]: t["time_to_stand_s"] for t in m.get("trials", [])
             if t.get("kind") == "recovery" and t.get("condition") == "nominal"}
    return {"iterations": last["iteration"] - after, "env_steps": last["total_steps"] - base["total_steps"],
            "wall_s": last["wall_s"] - base["wall_s"], "train": train, "eval": evaluation, "getup_times": getup}


def probe_rows(run_dir: Path) -> dict:
    """The table's rows from the arm's ``PROBES`` files, where present: the arms' mean force on
    the rest of the robot per forward command, and per regime the style probe's scores and order."""
    rows = {}
    contact = run_dir / "self_contact.json"
    if contact.is_file():
        for c in json.loads(contact.read_text())["commands"]:
            rows[f"self-contact: arm force on the body at {fmt(c['cmd_vx'])} m/s (N)"] = c["arm_force_mean_n"]
    probe = run_dir / "style_probe.json"
    if probe.is_file():
        from sdamp.eval.style_probe import DIAGNOSTIC_SOURCES, SOURCES

        p = json.loads(probe.read_text())
        order = SOURCES + DIAGNOSTIC_SOURCES
        for regime, ok in p["ranked"].items():
            score = {s["source"]: s["score"] for s in p["scores"] if s["regime"] == regime}
            rows[f"style probe, {regime}: {' / '.join(order)} (ranked?)"] = (
                " / ".join(fmt(score.get(src)) for src in order) + (" (yes)" if ok else " (no)"))
    return rows


def fmt(v) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def write_report(summaries: dict, args, path: Path) -> None:
    arms = list(summaries)
    lines = [
        "# Ablations",
        "",
        (f"Same start ({args.start}, iteration {args.start_iteration}, its recipe, fresh discriminators)"
         if args.start is not None else f"Same recipe (`--preset {args.preset}`)")
        + f", seed {args.seed} and budget ({args.iterations} iterations) per arm; `python tools/ablate.py "
        + " ".join(args.argv) + "`. "
        f"Training statistics: mean over the last 10 % of iterations. Evaluation: `tools/evaluate.py --backend python "
        f"--suite {args.eval_suite} --seed {args.eval_seed} --conditions nominal"
        + (" --kinds tracking,recovery`." if args.eval_suite == "quick" else "` (every kind)."),
        "",
        f"Arms: `gated66` = two gated discriminators, gate {GATE_THRESHOLD} (66.4 deg); `global` = one discriminator "
        f"on all three clips; `gated37` = gate {GATE_37!r} (37 deg); `loco_no_vhat` = D_loco without v_hat, walk and "
        f"run clips mixed. In `global` every transition goes to the rec slot."
        + (f" `baseline` = the finished arm archived in {args.baseline}, from the same start (its own seed and recipe: "
           f"its train_cfg.json); the arms are paired against it." if args.baseline is not None else ""),
        "",
        "| | " + " | ".join(f"`{a}`" for a in arms) + " |",
        "|---|" + "---:|" * len(arms),
    ]
    for label in ("iterations", "env_steps", "wall_s"):
        lines.append(f"| {label} | " + " | ".join(fmt(summaries[a][label]) for a in arms) + " |")
    for section in ("train", "eval"):
        labels = list(dict.fromkeys(k for a in arms for k in summaries[a][section]))
        for label in labels:
            lines.append(f"| {section}: {label} | " + " | ".join(fmt(summaries[a][section].get(label)) for a in arms) + " |")
    lines += paired_lines(summaries, "baseline" if args.baseline is not None else BASELINE)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


BASELINE = "gated66"
"""The arm the others are paired against: the recipe itself."""


def paired_lines(summaries: dict, baseline: str = BASELINE) -> list[str]:
    """Each arm's get-up times against the baseline's (the arm named ``baseline``) on the same
    held-out poses (the evaluation seed fixes the bank; ``sdamp.eval.metrics.paired_times``), nominal."""
    from sdamp.eval.metrics import paired_times

    base = summaries.get(baseline, {}).get("getup_times")
    others = [a for a in summaries if a != baseline and summaries[a].get("getup_times")]
    if not base or not others:
        return []
    lines = ["", f"Getting up, paired against `{baseline}` on the same held-out poses (nominal): the arm's time minus "
             f"`{baseline}`'s on each pose both got up from, its median with a 95 % bootstrap interval over the poses, "
             "the poses the arm was faster / slower / equal on with the sign test's two-sided p, and the poses only "
             "one of the two failed.", "",
             f"| arm | poses | both up | median difference (s) [95 % CI] | faster / slower / equal | sign test p | "
             f"failed only `{baseline}` / only the arm |", "|---|---:|---:|---|---|---:|---|"]
    for arm in others:
        r = paired_times(base, summaries[arm]["getup_times"])
        ci = r["median_diff_ci95"]
        med = "n/a" if r["median_diff_s"] is None else f"{r['median_diff_s']:+.3f} [{ci[0]:+.3f}, {ci[1]:+.3f}]"
        lines.append(f"| `{arm}` | {r['pairs']} | {r['both_succeeded']} | {med} | {r['faster']} / {r['slower']} / "
                     f"{r['equal']} | {fmt(r['sign_test_p'])} | {r['failed_only_base']} / {r['failed_only_other']} |")
    return lines


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = parse_args(argv)
    args.argv = list(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    summaries = {}
    if args.baseline is not None:
        summaries["baseline"] = summarize(args.baseline, after=args.start_iteration, suite=args.eval_suite)
    try:
        for arm in args.arm_list:
            summaries[arm] = summarize(run_arm(arm, args), after=args.start_iteration, suite=args.eval_suite)
    except subprocess.CalledProcessError as e:
        print(f"ablate: {e.cmd[1]} failed with status {e.returncode}", file=sys.stderr)
        return 1
    except ArmMissing as e:
        print(f"ablate: {e}", file=sys.stderr)
        return 1
    stem = "ablations" if args.eval_suite == "quick" else f"ablations_{args.eval_suite}"
    (args.out / f"{stem}.json").write_text(json.dumps({"gate_37": GATE_37, "arms": summaries}, indent=1))
    report = args.report or args.out / f"{stem}.md"
    write_report(summaries, args, report)
    print(report.read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
