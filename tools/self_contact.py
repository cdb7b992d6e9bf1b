"""Where a policy's robot touches itself, and how hard: the arms against the torso
(``sdamp.eval.self_contact``).

    python tools/self_contact.py RUN_OR_POLICY_DIR [--checkpoint FILE] [--commands 0,0.5,1.0]
                                 [--robots 4] [--seconds 6] [--settle 1.5] [--seed 0] [--top 5] [--json OUT.json]

Per forward command (normal mode, held): the mean summed normal force of the contacts between an
arm geom and the rest of the robot, the share of samples with such a contact, and the pairs of
geoms that carry the most force. Samples start after ``--settle`` seconds; one per policy step and
robot. The checkpoint runs in its own training env recipe (``sdamp.eval.probe.probe_env_cfg``).
Exit status 2 on a bad argument.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="self_contact.py", description=__doc__.split("\n\n")[0])
    p.add_argument("source", type=Path, metavar="RUN_OR_POLICY_DIR")
    p.add_argument("--checkpoint", type=Path, default=None, help="checkpoint (default: checkpoint.pt / the newest)")
    p.add_argument("--commands", default="0,0.5,1.0", help="forward commands, m/s, comma-separated (default 0,0.5,1.0)")
    p.add_argument("--robots", type=int, default=4, help="robots per command (default 4)")
    p.add_argument("--seconds", type=float, default=6.0, help="rollout length per command, s (default 6)")
    p.add_argument("--settle", type=float, default=1.5, help="seconds left out at the start (default 1.5)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--top", type=int, default=5, help="pairs shown per command (default 5)")
    p.add_argument("--json", type=Path, default=None, help="write the figures here")
    args = p.parse_args(argv)
    try:
        commands = [float(c) for c in args.commands.split(",") if c.strip()]
    except ValueError:
        p.error(f"--commands: {args.commands!r} is not a comma-separated list of numbers")
    if not commands:
        p.error("--commands: no command given")
    if args.robots < 1:
        p.error(f"--robots: {args.robots} must be >= 1")
    if not args.seconds > 0:
        p.error(f"--seconds: {args.seconds} must be > 0")
    if not 0 <= args.settle < args.seconds:
        p.error(f"--settle: {args.settle} must be >= 0 and below --seconds ({args.seconds})")
    from sdamp.eval.probe import run_or_policy_checkpoint

    ckpt = run_or_policy_checkpoint(p, args.source, args.checkpoint)
    import torch

    from sdamp.eval.self_contact import measure

    torch.set_num_threads(1)
    rows = measure(args.source, ckpt, commands, args.robots, args.seconds, args.settle, args.seed)
    print(f"{ckpt}: self-contacts, {args.robots} robots x {args.seconds - args.settle:g} s per command after {args.settle:g} s")
    print(f"  {'cmd vx':>7s} {'samples':>8s} {'arm force (N)':>14s} {'in contact':>11s}  largest pairs (mean N)")
    for r in rows:
        top = "; ".join(f"{k} {v:.1f}" for k, v in list(r.pairs.items())[:args.top])
        print(f"  {r.cmd_vx:+7.2f} {r.samples:8d} {r.arm_force_mean_n:14.2f} {r.arm_contact_share:11.3f}  {top}")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"checkpoint": str(ckpt), "robots": args.robots, "seconds": args.seconds,
                                         "settle_s": args.settle, "seed": args.seed,
                                         "commands": [r.__dict__ for r in rows]}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
