"""Score motion of known quality with a checkpoint's trained discriminators: is the style reward a
style signal, not a constant? (``sdamp.eval.style_probe``)

    python tools/style_probe.py RUN_OR_POLICY_DIR [--checkpoint FILE] [--robots 16] [--seconds 6]
                                [--seed 0] [--json OUT.json] [--check]

Per regime (walk, run, recovery) it prints the mean style reward of the clip's held-back segment,
the policy, the policy with its arms held against the torso, and random actions. A style
signal ranks them clip > policy > arms_frozen > random; ``--check`` exits 1 when a regime does not.
The last column, ``still`` (zero actions: the default pose held, no stepping), is a diagnosis and
is not ranked. Then, per regime, what its discriminator separates the policy from the clip by:
the clip-minus-policy gap of the mean output, the part of it each feature block accounts for, and
the R^2 of a linear fit of the output on the input (1: a linear discriminator, which pays for
feature means only).
Exit status 2 on a bad argument.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="style_probe.py", description=__doc__.split("\n\n")[0])
    p.add_argument("source", type=Path, metavar="RUN_OR_POLICY_DIR")
    p.add_argument("--checkpoint", type=Path, default=None, help="checkpoint (default: checkpoint.pt / the newest)")
    p.add_argument("--robots", type=int, default=16, help="robots per rollout (default 16)")
    p.add_argument("--seconds", type=float, default=6.0, help="rollout length, s (default 6)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", type=Path, default=None, help="write the scores here")
    p.add_argument("--check", action="store_true", help="exit 1 unless every regime ranks clip > policy > arms_frozen > random")
    args = p.parse_args(argv)
    if args.robots < 1:
        p.error(f"--robots: {args.robots} must be >= 1")
    if not args.seconds > 0:
        p.error(f"--seconds: {args.seconds} must be > 0")
    from sdamp.eval.probe import run_or_policy_checkpoint

    ckpt = run_or_policy_checkpoint(p, args.source, args.checkpoint)
    import torch

    from sdamp.eval.style_probe import DIAGNOSTIC_SOURCES, REGIMES, SOURCES, probe, ranked

    torch.set_num_threads(1)
    separations = []
    results, held_back = probe(args.source, ckpt, args.robots, args.seconds, args.seed, separations)
    order = ranked(results)
    print(f"{ckpt}: mean style reward of each source, by the discriminator of its regime")
    if not held_back:
        print("  note: amp.expert_holdout_fraction is 0, so 'clip' is scored on transitions the discriminators trained on")
    shown = SOURCES + DIAGNOSTIC_SOURCES
    print(f"  {'regime':9s} " + " ".join(f"{s:>14s}" for s in SOURCES) + "  ranked" + "".join(f" {s:>14s}" for s in DIAGNOSTIC_SOURCES))
    for regime in REGIMES:
        row = {r.source: r for r in results if r.regime == regime}
        cell = {s: f"{row[s].score:8.4f} ({row[s].transitions:>4d})" for s in shown}
        print(f"  {regime:9s} " + " ".join(cell[s] for s in SOURCES) + f"  {'yes' if order[regime] else 'NO ':>6s}"
              + "".join(f" {cell[s]}" for s in DIAGNOSTIC_SOURCES))
    print("  what separates the policy from the clip: output gap clip - policy; each block's part of it "
          "(the policy with that block set to the clip's); linear fit R^2")
    for sep in separations:
        parts = sorted(sep.block_shift.items(), key=lambda kv: -abs(kv[1]))
        print(f"  {sep.regime:9s} gap {sep.gap:+.4f}  R^2 {sep.linear_r2:.3f}  "
              + "  ".join(f"{block} {v:+.4f}" for block, v in parts))
        top = sorted(sep.joint_shift.items(), key=lambda kv: -abs(kv[1]))[:5]
        print(f"  {'':9s} joint_pos by joint: " + "  ".join(f"{j.removesuffix('_joint')} {v:+.4f}" for j, v in top))
        print(f"  {'':9s} mean posture's distance from the clip's (rad): "
              + "  ".join(f"{src} {d:.3f}" for src, d in sep.posture_distance.items() if src != "clip"))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"checkpoint": str(ckpt), "held_back": held_back, "ranked": order,
                                         "scores": [r.__dict__ for r in results],
                                         "separation": [sep.__dict__ for sep in separations]}, indent=1))
    return 1 if args.check and not all(order.values()) else 0


if __name__ == "__main__":
    sys.exit(main())
