"""Train a fresh discriminator offline on one regime's clip against a checkpoint's own rollouts and
score the style probe's sources with it (``sdamp.eval.disc_offline``): can any discriminator of
these settings rank clip > policy > arms_frozen > random for this policy?

    python tools/disc_offline.py RUN_OR_POLICY_DIR [--checkpoint FILE] [--regime walk]
                                 [--steps 2000] [--gp G] [--lr LR] [--noise STD] [--norm mix|expert]
                                 [--robots 32] [--seconds 8] [--seed 0] [--json OUT.json]

--gp, --lr, --noise replace the run's amp.disc values; the rest of amp.disc (objective, layers)
is the run's. Prints the test accuracies, each source's mean style reward, whether they rank, and
what the discriminator separates the policy from the clip by (sdamp.eval.style_probe.separation).
Exit status 2 on a bad argument.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="disc_offline.py", description=__doc__.split("\n\n")[0])
    p.add_argument("source", type=Path, metavar="RUN_OR_POLICY_DIR")
    p.add_argument("--checkpoint", type=Path, default=None, help="checkpoint (default: checkpoint.pt / the newest)")
    p.add_argument("--regime", choices=("walk", "run", "recovery"), default="walk")
    p.add_argument("--steps", type=int, default=2000, help="discriminator steps (default 2000)")
    p.add_argument("--gp", type=float, default=None, help="gradient penalty weight (default: the run's)")
    p.add_argument("--lr", type=float, default=None, help="learning rate (default: the run's)")
    p.add_argument("--noise", type=float, default=None, help="instance noise std (default: the run's)")
    p.add_argument("--norm", choices=("mix", "expert"), default="mix", help="what the normalizer is fitted on")
    p.add_argument("--robots", type=int, default=32, help="robots per training rollout (default 32)")
    p.add_argument("--seconds", type=float, default=8.0, help="training rollout length, s (default 8)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", type=Path, default=None, help="write the result here")
    args = p.parse_args(argv)
    if args.steps < 1:
        p.error(f"--steps: {args.steps} must be >= 1")
    if args.robots < 1:
        p.error(f"--robots: {args.robots} must be >= 1")
    if not args.seconds > 0:
        p.error(f"--seconds: {args.seconds} must be > 0")
    for name in ("gp", "lr", "noise"):
        v = getattr(args, name)
        if v is not None and not v >= 0:
            p.error(f"--{name}: {v} must be >= 0")
    if args.lr is not None and args.lr == 0:
        p.error("--lr: must be > 0")
    from sdamp.eval.probe import run_or_policy_checkpoint

    ckpt = run_or_policy_checkpoint(p, args.source, args.checkpoint)
    import torch

    from sdamp.eval.disc_offline import offline
    from sdamp.eval.style_probe import DIAGNOSTIC_SOURCES, SOURCES

    torch.set_num_threads(1)
    t0 = time.time()
    print(f"{ckpt}: collecting rollouts, then {args.steps} discriminator steps ...", flush=True)
    r = offline(args.source, ckpt, args.regime, args.steps, gp_weight=args.gp, learning_rate=args.lr,
                instance_noise_std=args.noise, norm=args.norm, robots=args.robots, seconds=args.seconds, seed=args.seed)
    print(f"  {args.regime}, {args.steps} steps, gp {args.gp if args.gp is not None else 'run'}, "
          f"lr {args.lr if args.lr is not None else 'run'}, noise {args.noise if args.noise is not None else 'run'}, "
          f"normalizer {args.norm} ({time.time() - t0:.0f} s)")
    print(f"  test accuracy: expert {r.acc_expert:.4f}, policy {r.acc_policy:.4f}")
    print("  mean style reward: " + ", ".join(f"{s} {r.scores[s]:.4f}" for s in SOURCES + DIAGNOSTIC_SOURCES)
          + f"; ranked {'yes' if r.ranked else 'NO'}")
    sep = r.separation
    parts = sorted(sep.block_shift.items(), key=lambda kv: -abs(kv[1]))
    print(f"  separation: gap {sep.gap:+.4f}, linear fit R^2 {sep.linear_r2:.3f}; "
          + ", ".join(f"{b} {v:+.4f}" for b, v in parts))
    top = sorted(sep.joint_shift.items(), key=lambda kv: -abs(kv[1]))[:5]
    print("  joint_pos by joint: " + ", ".join(f"{j.removesuffix('_joint')} {v:+.4f}" for j, v in top))
    print("  mean posture's distance from the clip's (rad): "
          + ", ".join(f"{src} {d:.3f}" for src, d in sep.posture_distance.items() if src != "clip"))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"checkpoint": str(ckpt), "args": {k: (str(v) if isinstance(v, Path) else v)
                                                                             for k, v in vars(args).items()},
                                         "acc_expert": r.acc_expert, "acc_policy": r.acc_policy, "scores": r.scores,
                                         "ranked": r.ranked, "separation": sep.__dict__}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
