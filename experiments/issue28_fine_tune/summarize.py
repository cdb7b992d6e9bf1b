"""The tables of this experiment's README, recomputed from the files beside it.

    python experiments/issue28_fine_tune/summarize.py

For each arm folder here (its progress.jsonl.xz: the arm's own iterations, 17501 on; its
evaluation's metrics.json.xz; its style_probe.json): the motion-prior band over the last 500
iterations (``sdamp.amp.diagnose.prior_band``), the style probe, and, from the evaluation (quick
suite, dev seed, python backend, both conditions), the clip distance per regime, arm swing, the
highest mean joint load while walking, tracking and get-up. ``start/`` holds the start policy's
evaluation with the same settings.
"""

from __future__ import annotations

import json
import lzma
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1] / "python" / "train"))

START_ITERATION = 17500
ARMS = ("start", "current", "capped", "lr5e5_t04", "lr5e5_t06")


def _json_xz(path: Path):
    return json.loads(lzma.decompress(path.read_bytes()).decode())


def band_rows() -> list[str]:
    from sdamp.amp.diagnose import prior_band

    out = ["| arm | iterations | D_loco policy acc | D_rec policy acc | style share | passes |", "|---|---|---|---|---|---|"]
    for arm in ARMS[1:]:
        text = lzma.decompress((HERE / arm / "progress.jsonl.xz").read_bytes()).decode()
        b = prior_band([json.loads(ln) for ln in text.splitlines() if ln.strip()], 500, START_ITERATION)
        out.append(f"| {arm} | {b['first']}-{b['last']} | {b['loco_acc_policy']:.4f} ({b['loco_updates']} updates) | "
                   f"{b['rec_acc_policy']:.4f} ({b['rec_updates']}) | {b['style_share']:.4f} | {b['passes']} |")
    return out


def probe_rows() -> list[str]:
    out = ["| arm | regime | clip | policy | arms held in | random | ranked |", "|---|---|---|---|---|---|---|"]
    for arm in ARMS[1:]:
        p = json.loads((HERE / arm / "style_probe.json").read_text())
        for regime in ("walk", "run", "recovery"):
            s = {r["source"]: r["score"] for r in p["scores"] if r["regime"] == regime}
            out.append(f"| {arm} | {regime} | {s['clip']:.4f} | {s['policy']:.4f} | {s['arms_frozen']:.4f} | "
                       f"{s['random']:.4f} | {p['ranked'][regime]} |")
    return out


def _err(c: dict, mode: str) -> str:
    """Mean |mean vx - cmd| over the mode's forward commands, and the worst command's."""
    t = c["tracking_summary"][mode]
    w = t["worst_command"]
    return f"{t['mean_err_vx_mps']:.3f} / {w['err_vx_worst_mps']:.3f} at {w['cmd_vx']:+.1f}"


def eval_rows() -> list[str]:
    head = ("| arm | condition | clip distance walk / run / get-up | arm swing L / R at 0.5 m/s (rad) | "
            "highest walking load | normal err, mean / worst (m/s) | fast err, mean / worst (m/s) | get-up | median s | peak joint speed median (rad/s) |")
    out = [head, "|---|---|---|---|---|---|---|---|---|---|"]
    for arm in ARMS:
        m = _json_xz(HERE / arm / "metrics.json.xz")
        for cond in m["conditions"]:
            c = m if cond == "nominal" else m[cond]
            st = c.get("style") or m.get("style")
            dist = " / ".join(f"{st[r]['clip_distance']:.3f}" for r in ("walk", "run", "getup"))
            fig = st["walk"]["figures"]["policy"]
            load = max(((j, v["walk_mean"]) for j, v in c["load"].items()), key=lambda kv: kv[1])
            rec = c["recovery"]["all"]
            lo = rec["ci95"][0]
            out.append(
                f"| {arm} | {cond} | {dist} | {fig['arm_swing_left_rad']:.3f} / {fig['arm_swing_right_rad']:.3f} | "
                f"{load[0]} {load[1]:.3f} | {_err(c, 'normal')} | {_err(c, 'fast')} | {rec['successes']}/{rec['trials']} "
                f"(Wilson low {lo:.3f}) | {rec['median_time_s']:.2f} | "
                f"{rec['gentleness']['peak_joint_speed_rps_median']:.1f} |")
    return out


def group_rows() -> list[str]:
    """The walk regime's clip distance per feature group, nominal condition."""
    ms = {arm: _json_xz(HERE / arm / "metrics.json.xz")["style"]["walk"]["per_group"] for arm in ARMS}
    groups = list(ms[ARMS[0]])
    out = ["| arm | " + " | ".join(groups) + " |", "|---|" + "---|" * len(groups)]
    for arm in ARMS:
        out.append(f"| {arm} | " + " | ".join(f"{ms[arm][g]:.3f}" for g in groups) + " |")
    return out


def main() -> int:
    clip = _json_xz(HERE / "start" / "metrics.json.xz")["style"]["walk"]["figures"]["clip"]
    print("Motion-prior band, last 500 iterations:\n")
    print("\n".join(band_rows()))
    print("\nStyle probe (mean style reward by the arm's own final discriminators):\n")
    print("\n".join(probe_rows()))
    print(f"\nEvaluation (walk clip's arm swing: {clip['arm_swing_left_rad']:.3f} / {clip['arm_swing_right_rad']:.3f} rad):\n")
    print("\n".join(eval_rows()))
    print("\nWalk (0.5 m/s), nominal: clip distance per feature group:\n")
    print("\n".join(group_rows()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
