"""Learning curves and the per-segment table of a training run, for the training log.

    python tools/training_curves.py RUN_DIR [--out DIR] [--window 50]

Reads RUN_DIR/progress.jsonl or progress.jsonl.xz (one record per iteration, written by run.py) and
RUN_DIR/config_changes.jsonl (one record per ``--resume ... --set``, written by run.py; absent
when the recipe never changed). A segment is the stretch of iterations between two such
changes. Writes DIR/learning_curves.png (default: RUN_DIR) with the segment boundaries marked,
and prints a markdown table: per segment, its iterations, env steps, training wall time, mean
throughput, and the means over its last ``--window`` iterations of the fallen share, the
normal-mode forward tracking error, task and style reward and the D accuracies on policy samples.
Exit status 2 when RUN_DIR has no progress.jsonl.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


CURVES = (
    ("env/Env/fallen_frac", "fallen share"),
    ("env/Env/track_err_xy_normal", "forward tracking error, normal (m/s)"),
    ("task_reward", "task reward per step"),
    ("style_reward", "style reward per step (unscaled)"),
    ("loss/loco/acc_policy", "D_loco accuracy on policy samples"),
    ("env/Env/episode_length_s", "episode length at reset (s)"),
)


def load(run_dir: Path) -> tuple[list[dict], list[dict]]:
    from sdamp.amp.runner import SHIPPED_PROGRESS, read_shipped_progress

    progress = run_dir / "progress.jsonl"
    if progress.is_file():
        text = progress.read_text()
    elif (run_dir / SHIPPED_PROGRESS).is_file():  # a shipped policy folder
        text = read_shipped_progress(run_dir / SHIPPED_PROGRESS)
    else:
        raise FileNotFoundError(f"{progress} (or {SHIPPED_PROGRESS}) not found (is {run_dir} a run directory?)")
    records = [json.loads(ln) for ln in text.splitlines() if ln.strip()]
    changes_path = run_dir / "config_changes.jsonl"
    changes = [json.loads(ln) for ln in changes_path.read_text().splitlines() if ln.strip()] if changes_path.is_file() else []
    return records, changes


def segments(records: list[dict], changes: list[dict]) -> list[tuple[int, int, dict]]:
    """(first, last iteration, the --set of its start) per segment. A change that no kept record
    trained under is folded into the next one: a later change at the same iteration, or at an
    earlier one (a resume from an older checkpoint after the newer ones were moved away, which
    also cut progress.jsonl back). Folded sets stay in the next one's, under its own: every
    ``--set`` persists in the run's train_cfg.json, so the union is the recipe that trained."""
    from sdamp.amp.runner import change_iteration

    bounds = [(0, {})]
    for c in changes:
        it = change_iteration(c)
        folded = {}
        while bounds and bounds[-1][0] >= it:
            folded = {**bounds.pop()[1], **folded}
        bounds.append((it, {**folded, **c["set"]}))
    last_it = records[-1]["iteration"]
    out = []
    for i, (start, sets) in enumerate(bounds):
        end = bounds[i + 1][0] if i + 1 < len(bounds) else last_it
        if end > start:
            out.append((start + 1, end, sets))
    return out


def has_value(record: dict, key: str) -> bool:
    """Whether ``record`` holds a value of ``key``: a discriminator statistic (``loss/<D>/...``)
    counts only in the iterations that trained that discriminator (``loss/<D>/trained``)."""
    return key in record and (not key.startswith("loss/") or bool(record.get(key.rsplit("/", 1)[0] + "/trained")))


def mean_of(rows: list[dict], key: str):
    """Mean of ``key`` over the rows that have a value of it (``has_value``); None when none do."""
    vals = [r[key] for r in rows if has_value(r, key)]
    return sum(vals) / len(vals) if vals else None


def table(records: list[dict], segs, window: int) -> str:
    by_it = {r["iteration"]: r for r in records}
    head = ("| segment | iterations | env steps | wall (min) | steps/s | fallen share | track err (m/s) | task | style "
            "| D_loco acc (policy) | D_rec acc (policy) | --set at its start |")
    lines = [head, "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"]

    def f(v, spec=".3f"):
        return "n/a" if v is None else format(v, spec)

    for n, (a, b, sets) in enumerate(segs, 1):
        rows = [by_it[i] for i in range(a, b + 1) if i in by_it]
        if not rows:
            continue
        prev = by_it.get(a - 1)
        steps = rows[-1]["total_steps"] - (prev["total_steps"] if prev else 0)
        wall = rows[-1]["wall_s"] - (prev["wall_s"] if prev else 0.0)
        tail = rows[-window:]
        sets_text = ", ".join(f"`{k}={json.dumps(v)}`" for k, v in sets.items()) or "(run start)"
        lines.append(
            f"| {n} | {a}–{b} | {steps} | {wall / 60:.1f} | {steps / max(wall, 1e-9):.0f} "
            f"| {f(mean_of(tail, 'env/Env/fallen_frac'))} | {f(mean_of(tail, 'env/Env/track_err_xy_normal'))} "
            f"| {f(mean_of(tail, 'task_reward'))} | {f(mean_of(tail, 'style_reward'))} "
            f"| {f(mean_of(tail, 'loss/loco/acc_policy'))} | {f(mean_of(tail, 'loss/rec/acc_policy'))} | {sets_text} |")
    return "\n".join(lines)


def plot(records: list[dict], segs, out: Path, window: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(len(CURVES), 1, figsize=(9, 2.2 * len(CURVES)), sharex=True)
    steps = np.array([r["total_steps"] for r in records], dtype=float) / 1e6
    by_it = {r["iteration"]: r for r in records}
    for ax, (key, label) in zip(axes, CURVES):
        pts = [(s, r[key]) for s, r in zip(steps, records) if has_value(r, key)]
        if pts:
            x, y = np.array(pts).T
            ax.plot(x, y, lw=0.4, alpha=0.35, color="tab:blue")
            if len(y) >= window:
                k = np.ones(window) / window
                ax.plot(x[window - 1:], np.convolve(y, k, mode="valid"), lw=1.4, color="tab:blue")
        for a, _, _ in segs[1:]:
            if a - 1 in by_it:
                ax.axvline(by_it[a - 1]["total_steps"] / 1e6, color="k", ls=":", lw=0.8)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("env steps (millions); dotted: a --set change of the recipe")
    fig.suptitle(f"training curves ({len(records)} iterations; thick: {window}-iteration mean)", fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR")
    p.add_argument("--out", type=Path, default=None, help="folder of learning_curves.png (default RUN_DIR)")
    p.add_argument("--window", type=int, default=50, help="iterations averaged per table cell and curve point")
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    if args.window < 1:
        p.error(f"--window: {args.window} must be >= 1")
    try:
        records, changes = load(args.run_dir)
    except FileNotFoundError as e:
        print(f"training_curves: {e}", file=sys.stderr)
        return 2
    if not records:
        print(f"training_curves: {args.run_dir / 'progress.jsonl'} is empty", file=sys.stderr)
        return 2
    segs = segments(records, changes)
    out = (args.out or args.run_dir) / "learning_curves.png"
    plot(records, segs, out, args.window)
    print(table(records, segs, args.window))
    print(f"\nwrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
