"""Learning curves of runs side by side, on a common axis of env steps: the fixed-budget check of
a change that alters the algorithm (fewer PPO epochs, another discriminator setting).

    python tools/compare_runs.py RUN_DIR [RUN_DIR ...] [--every 1000000] [--after ITERATION]

Each RUN_DIR's progress (progress.jsonl or progress.jsonl.xz) is cut into windows of ``--every``
env steps counted from its first record after ``--after`` (a fine-tune's start iteration; default:
every record), and a markdown table gives per window and run the means of: the task reward per
step, the style reward per step (unscaled), the normal-mode forward tracking error, the fallen
share, and the policy accuracy of both discriminators (over the iterations that trained them).
Runs meant to be compared start from one checkpoint with one seed; the table says nothing about
runs that did not. Exit status 2 on a missing run or a bad argument.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python" / "train"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

COLUMNS = (
    ("task_reward", "task"),
    ("style_reward", "style"),
    ("env/Env/track_err_xy_normal", "track err"),
    ("env/Env/fallen_frac", "fallen"),
    ("loss/loco/acc_policy", "D_loco acc"),
    ("loss/rec/acc_policy", "D_rec acc"),
)


def windows(records: list[dict], every: int, after: int | None) -> list[list[dict]]:
    """The records after ``after``, grouped by env steps since the first of them: window k holds
    the records whose steps since the start lie in (k * every, (k + 1) * every]."""
    rows = [r for r in records if after is None or r["iteration"] > after]
    if not rows:
        return []
    prev = [r for r in records if r["iteration"] == rows[0]["iteration"] - 1]
    # Steps at the start: the record before the first, else the first less one iteration's steps.
    if prev:
        base = prev[0]["total_steps"]
    elif len(rows) > 1:
        base = 2 * rows[0]["total_steps"] - rows[1]["total_steps"]
    else:
        base = 0
    out: list[list[dict]] = []
    for r in rows:
        k = max(0, (r["total_steps"] - base - 1) // every)
        while len(out) <= k:
            out.append([])
        out[k].append(r)
    return out


def table(runs: dict[str, list[dict]], every: int, after: int | None) -> str:
    from training_curves import mean_of

    cut = {name: windows(recs, every, after) for name, recs in runs.items()}
    n = max(len(w) for w in cut.values())
    head = "| env steps | " + " | ".join(f"{name}: {label}" for name in runs for _, label in COLUMNS) + " |"
    lines = [head, "|---|" + "---:|" * (len(runs) * len(COLUMNS))]
    for k in range(n):
        cells = []
        for name in runs:
            rows = cut[name][k] if k < len(cut[name]) else []
            for key, _ in COLUMNS:
                v = mean_of(rows, key) if rows else None
                cells.append("n/a" if v is None else f"{v:.3f}")
        lines.append(f"| {k * every / 1e6:g}-{(k + 1) * every / 1e6:g} M | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", type=Path, nargs="+", metavar="RUN_DIR")
    p.add_argument("--every", type=int, default=1_000_000, help="env steps per window (default 1000000)")
    p.add_argument("--after", type=int, default=None, help="count only iterations above this one")
    args = p.parse_args(argv)
    if args.every < 1:
        p.error(f"--every: {args.every} must be >= 1")
    from training_curves import load

    runs = {}
    for d in args.runs:
        try:
            runs[d.name if d.name not in runs else str(d)] = load(d)[0]
        except FileNotFoundError as e:
            print(f"compare_runs: {e}", file=sys.stderr)
            return 2
    if not any(windows(r, args.every, args.after) for r in runs.values()):
        print(f"compare_runs: no progress record after iteration {args.after}", file=sys.stderr)
        return 2
    print(table(runs, args.every, args.after))
    return 0


if __name__ == "__main__":
    sys.exit(main())
