"""The PPO update with rsl-rl-lib's mirror loss against ``sdamp.amp.mirror_loss.MirrorLoss``,
interleaved in one process on one rollout (issue 29, change 6).

    python -m sdamp.amp.bench_mirror [--preset paper] [--envs 256] [--threads 2] [--reps 8]

Collects one training iteration's rollout, then times ``alg.update()`` ``--reps`` times with each
implementation in turn (the storage keeps its rollout; each update moves the weights, alike for
both). Prints the median, min and max of each (the first repetition dropped) and, as its last
line, ``symmetry_s=<a> mirror_loss_s=<b> ratio=<b/a>``. The preset must have the mirror loss on
(``ppo.mirror_loss_coeff`` > 0: the ``paper`` preset; ``full`` and ``smoke`` have it off).
"""

from __future__ import annotations

import argparse
import sys
import time


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m sdamp.amp.bench_mirror", description=__doc__.split("\n\n")[0])
    p.add_argument("--preset", choices=("smoke", "full", "paper"), default="paper")
    p.add_argument("--envs", type=int, default=256)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--reps", type=int, default=8)
    args = p.parse_args(argv)
    if args.envs < 1 or args.threads < 1 or args.reps < 2:
        print("bench_mirror: --envs and --threads must be >= 1, --reps >= 2", file=sys.stderr)
        return 2
    from sdamp.config.openmp import set_openmp_env

    set_openmp_env()
    from rsl_rl.extensions import Symmetry

    from sdamp.amp.mirror_loss import MirrorLoss
    from sdamp.config.train_cfg import PRESETS

    cfg = PRESETS[args.preset]()
    if not cfg.ppo.mirror_loss_coeff > 0:
        print(f"bench_mirror: preset {args.preset!r} has ppo.mirror_loss_coeff {cfg.ppo.mirror_loss_coeff}: "
              "no mirror loss to time (use --preset paper)", file=sys.stderr)
        return 2
    cfg.runner.num_envs, cfg.runner.threads = args.envs, args.threads
    env, runner = collected(cfg)
    alg = runner.alg
    sym = alg.symmetry
    kwargs = dict(env=sym.env, data_augmentation_func=sym.data_augmentation_func, use_mirror_loss=True,
                  mirror_loss_coeff=sym.mirror_loss_coeff)
    impls = {"symmetry": Symmetry(**kwargs), "mirror_loss": MirrorLoss(**kwargs)}
    times: dict[str, list[float]] = {k: [] for k in impls}
    for _ in range(args.reps):
        for name, impl in impls.items():
            alg.symmetry = impl
            t0 = time.perf_counter()
            alg.update()
            times[name].append(time.perf_counter() - t0)
    env.close()
    med = {}
    print(f"preset {args.preset}: {env.num_envs} robots x {cfg.runner.num_steps_per_env} steps, "
          f"{cfg.ppo.num_learning_epochs} epochs x {cfg.ppo.num_mini_batches} mini-batches, "
          f"{cfg.runner.torch_threads} torch thread(s); PPO update, {args.reps - 1} repetitions each, interleaved")
    for name, t in times.items():
        t = sorted(t[1:])
        med[name] = t[len(t) // 2]
        print(f"  {name:12s} median {med[name]:.4f} s  min {t[0]:.4f}  max {t[-1]:.4f}")
    print(f"symmetry_s={med['symmetry']:.4f} mirror_loss_s={med['mirror_loss']:.4f} "
          f"ratio={med['mirror_loss'] / med['symmetry']:.3f}")
    return 0


def collected(cfg):
    """(env, runner) of train config ``cfg`` with one training iteration's rollout in the storage:
    the start of the one-process learner benchmarks (this one and ``sdamp.amp.bench_compile``).
    Call after ``sdamp.config.openmp.set_openmp_env``."""
    import torch

    from sdamp.amp.glue import build_env, seed_everything
    from sdamp.amp.runner import AmpRunner
    from sdamp.config.train_cfg import to_rsl_rl_dict

    torch.set_num_threads(cfg.runner.torch_threads)
    seed_everything(0)
    env, iface, _ = build_env(cfg)
    runner = AmpRunner(env, to_rsl_rl_dict(cfg), iface, printer=lambda s: None)
    runner.learn(1)
    return env, runner


if __name__ == "__main__":
    sys.exit(main())
