"""Regenerate the env's cache of fallen states (prone, supine, on the side).

    python tools/make_fallen_states.py [--count 512] [--flat-fraction 0.5] [--out motions/data/fallen_states.npz] [--seed 0]

Lays a share of the robots down flat (prone, supine or on a flank, limbs near the default pose)
and drops the others from uniformly random orientations with a random pose, the PD holding the
pose; lets them settle, keeps the states that are fallen and at rest, and writes an npz keyed by
the scene file's hash and the flat share (``sdamp.envs.resets``). The env generates a small cache
itself when the file is missing, was made from another scene or has another flat share than
``resets.fallen_cache_flat_fraction``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from sdamp.config.env_cfg import ResetCfg, SimCfg
from sdamp.envs import resets
from sdamp.envs.sim import ModelLayoutError, load_training_model
from sdamp.robot.seeds import check_training_seed


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--count", type=int, default=512, help="number of states (default 512)")
    p.add_argument("--out", default=ResetCfg().fallen_cache_path, help="output npz (default %(default)s)")
    p.add_argument("--scene", default=SimCfg().scene_path, help="scene MJCF (default %(default)s)")
    p.add_argument("--flat-fraction", type=float, default=ResetCfg().fallen_cache_flat_fraction,
                   help="share laid down flat (default %(default)s, the env's resets.fallen_cache_flat_fraction)")
    p.add_argument("--seed", type=int, default=0, help="a training seed (sdamp.robot.seeds.TRAINING_SEEDS)")
    p.add_argument("--settle-s", type=float, default=3.0, help="settling time after the drop, s")
    p.add_argument("--threads", type=int, default=2)
    args = p.parse_args(argv)
    try:
        check_training_seed(args.seed, "--seed")
    except ValueError as e:
        print(f"make_fallen_states: {e}", file=sys.stderr)
        return 2
    if args.count < 1:
        print(f"make_fallen_states: --count {args.count} must be >= 1", file=sys.stderr)
        return 2
    if not 0.0 <= args.flat_fraction <= 1.0:
        print(f"make_fallen_states: --flat-fraction {args.flat_fraction} must be in [0, 1]", file=sys.stderr)
        return 2
    if args.settle_s <= 0:
        print(f"make_fallen_states: --settle-s {args.settle_s} must be > 0", file=sys.stderr)
        return 2
    if not Path(args.scene).is_file():
        print(f"make_fallen_states: --scene {args.scene}: no such file", file=sys.stderr)
        return 2
    try:
        model, layout = load_training_model(args.scene)
    except (ModelLayoutError, ValueError) as e:
        print(f"make_fallen_states: {args.scene}: {e}", file=sys.stderr)
        return 2
    states = resets.generate_fallen_states(model, layout, args.count, np.random.default_rng(args.seed),
                                           flat_fraction=args.flat_fraction, settle_s=args.settle_s, nthread=args.threads)
    resets.save_fallen_states(args.out, states, resets.scene_sha256(args.scene))
    h = states["qpos"][:, 2]
    print(f"make_fallen_states: wrote {args.out}: {args.count} states ({int(states['flat'].sum())} laid flat), "
          f"prone {states['prone']}, supine {states['supine']}, side {states['side']}, "
          f"pelvis height {h.min():.3f}..{h.max():.3f} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
