"""The tables of an arm comparison's README under experiments/, recomputed from its files.

    python tools/arm_summary.py EXPERIMENT_DIR

EXPERIMENT_DIR/arms.json names the arms in table order, the first being the start policy (an
evaluation only), and the start checkpoint's iteration: ``{"arms": ["start", "current", ...],
"start_iteration": 17500}``. For each other arm folder (its progress.jsonl.xz: the arm's own
iterations, after the start's; its evaluation's metrics.json.xz; its style_probe.json): the
motion-prior band over the last 500 iterations (``sdamp.amp.diagnose.prior_band``), the style
probe, and, from the evaluation (python backend, every condition it ran), the clip distance per
regime, arm swing, the highest mean joint load while walking, tracking and get-up. Exit status 2
when a file is missing or arms.json is malformed.
"""

from __future__ import annotations

import json
import lzma
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python" / "train"))


def _json_xz(path: Path):
    return json.loads(lzma.decompress(path.read_bytes()).decode())


def band_rows(here: Path, arms: list[str], start_iteration: int) -> list[str]:
    from sdamp.amp.diagnose import prior_band

    out = ["| arm | iterations | D_loco policy acc | D_rec policy acc | style share | passes |", "|---|---|---|---|---|---|"]
    for arm in arms[1:]:
        text = lzma.decompress((here / arm / "progress.jsonl.xz").read_bytes()).decode()
        b = prior_band([json.loads(ln) for ln in text.splitlines() if ln.strip()], 500, start_iteration)
        out.append(f"| {arm} | {b['first']}-{b['last']} | {b['loco_acc_policy']:.4f} ({b['loco_updates']} updates) | "
                   f"{b['rec_acc_policy']:.4f} ({b['rec_updates']}) | {b['style_share']:.4f} | {b['passes']} |")
    return out


def probe_rows(here: Path, arms: list[str]) -> list[str]:
    """The probe's ranked sources per arm and regime; the unranked ``still`` column only when some
    arm's probe scored it (probes written before it existed did not)."""
    probes = {arm: json.loads((here / arm / "style_probe.json").read_text()) for arm in arms[1:]}
    still = any(r["source"] == "still" for p in probes.values() for r in p["scores"])
    head = "| arm | regime | clip | policy | arms held in | random | ranked |" + (" still (not ranked) |" if still else "")
    out = [head, "|---|---|---|---|---|---|---|" + ("---|" if still else "")]
    for arm, p in probes.items():
        for regime in ("walk", "run", "recovery"):
            s = {r["source"]: r["score"] for r in p["scores"] if r["regime"] == regime}
            row = (f"| {arm} | {regime} | {s['clip']:.4f} | {s['policy']:.4f} | {s['arms_frozen']:.4f} | "
                   f"{s['random']:.4f} | {p['ranked'][regime]} |")
            if still:
                row += f" {s['still']:.4f} |" if "still" in s else " - |"
            out.append(row)
    return out


def _err(c: dict, mode: str) -> str:
    """Mean |mean vx - cmd| over the mode's forward commands, and the worst command's."""
    t = c["tracking_summary"][mode]
    w = t["worst_command"]
    return f"{t['mean_err_vx_mps']:.3f} / {w['err_vx_worst_mps']:.3f} at {w['cmd_vx']:+.1f}"


def eval_rows(here: Path, arms: list[str]) -> list[str]:
    head = ("| arm | condition | clip distance walk / run / get-up | arm swing L / R at 0.5 m/s (rad) | "
            "highest walking load | normal err, mean / worst (m/s) | fast err, mean / worst (m/s) | get-up | median s | peak joint speed median (rad/s) |")
    out = [head, "|---|---|---|---|---|---|---|---|---|---|"]
    for arm in arms:
        m = _json_xz(here / arm / "metrics.json.xz")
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


def group_rows(here: Path, arms: list[str]) -> list[str]:
    """The walk regime's clip distance per feature group, nominal condition."""
    ms = {arm: _json_xz(here / arm / "metrics.json.xz")["style"]["walk"]["per_group"] for arm in arms}
    groups = list(ms[arms[0]])
    out = ["| arm | " + " | ".join(groups) + " |", "|---|" + "---|" * len(groups)]
    for arm in arms:
        out.append(f"| {arm} | " + " | ".join(f"{ms[arm][g]:.3f}" for g in groups) + " |")
    return out


def read_arms(here: Path) -> tuple[list[str], int]:
    """arms.json's arm names and start iteration; ValueError naming the file and field when malformed
    or when an arm's folder is missing."""
    path = here / "arms.json"
    if not path.is_file():
        raise ValueError(f"{path}: no such file (it names the arms and the start iteration)")
    try:
        spec = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not JSON ({e})") from None
    arms, start = spec.get("arms"), spec.get("start_iteration")
    if not (isinstance(arms, list) and len(arms) >= 2 and all(isinstance(a, str) and a for a in arms)):
        raise ValueError(f"{path}: 'arms' must be a list of at least two folder names (the start first), got {arms!r}")
    if not (isinstance(start, int) and not isinstance(start, bool) and start >= 0):
        raise ValueError(f"{path}: 'start_iteration' must be an integer >= 0, got {start!r}")
    missing = [a for a in arms if not (here / a).is_dir()]
    if missing:
        raise ValueError(f"{path}: no folder for arm(s) {', '.join(missing)} in {here}")
    return arms, start


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python tools/arm_summary.py EXPERIMENT_DIR", file=sys.stderr)
        return 2
    here = Path(argv[0])
    try:
        arms, start = read_arms(here)
        clip = _json_xz(here / arms[0] / "metrics.json.xz")["style"]["walk"]["figures"]["clip"]
        tables = [("Motion-prior band, last 500 iterations:", band_rows(here, arms, start)),
                  ("Style probe (mean style reward by the arm's own final discriminators):", probe_rows(here, arms)),
                  (f"Evaluation (walk clip's arm swing: {clip['arm_swing_left_rad']:.3f} / "
                   f"{clip['arm_swing_right_rad']:.3f} rad):", eval_rows(here, arms)),
                  ("Walk (0.5 m/s), nominal: clip distance per feature group:", group_rows(here, arms))]
    except (ValueError, FileNotFoundError) as e:
        print(f"arm_summary: {e}", file=sys.stderr)
        return 2
    print("\n\n".join(f"{title}\n\n" + "\n".join(rows) for title, rows in tables))
    return 0


if __name__ == "__main__":
    sys.exit(main())
