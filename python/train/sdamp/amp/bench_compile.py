"""The learner's two network phases eager against ``torch.compile``, interleaved in one process on
one rollout (issue 29: "check whether torch.compile helps on CPU here").

    python -m sdamp.amp.bench_compile [--preset full] [--envs 256] [--threads 2] [--reps 8]

Collects one training iteration's rollout, then times, with the eager networks and with the actor
and critic compiled by rsl-rl-lib's own ``PPO.compile(mode)`` (``torch.compile``; ``--mode``, default
inductor's ``default``), alternately:

- ``act``: the rollout's act phase, ``alg.act`` once per stored step on that step's observations
  (actor and critic forward, sampling; the storage is not written);
- ``update``: rsl-rl-lib's ``PPO.update`` (the PPO epochs and mini-batches; the storage keeps its
  rollout, each update moves the weights, alike for both). The discriminator updates, which run
  only every ``amp.disc_update_interval`` calls of ``AmpPPO.update`` and are not compiled, are left
  out: with them in, an interleaved comparison hands every discriminator round to one variant.

The compile itself (the first call of each compiled network) happens before the timed repetitions
and is printed apart. Prints the median, min and max of each (the first repetition dropped) and,
as its last line, ``act_ratio=<compiled/eager> update_ratio=<compiled/eager>``: below 1, compiled is
faster. The compiled networks wrap the same modules, so both variants train the same weights.
"""

from __future__ import annotations

import argparse
import sys
import time

from sdamp.config.train_cfg import COMPILE_MODES  # no torch import: set_openmp_env runs first


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m sdamp.amp.bench_compile", description=__doc__.split("\n\n")[0])
    p.add_argument("--preset", choices=("smoke", "full", "paper"), default="full")
    p.add_argument("--envs", type=int, default=256)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--reps", type=int, default=8)
    p.add_argument("--mode", choices=[m for m in COMPILE_MODES if m is not None], default="default",
                   help="torch.compile mode (runner.torch_compile_mode's values; rsl-rl-lib refuses the CUDA-graph modes)")
    args = p.parse_args(argv)
    if args.envs < 1 or args.threads < 1 or args.reps < 2:
        print("bench_compile: --envs and --threads must be >= 1, --reps >= 2", file=sys.stderr)
        return 2
    from sdamp.config.openmp import set_openmp_env

    set_openmp_env()
    import torch
    from rsl_rl.algorithms import PPO

    from sdamp.amp.bench_mirror import collected
    from sdamp.config.train_cfg import PRESETS

    cfg = PRESETS[args.preset]()
    cfg.runner.num_envs, cfg.runner.threads = args.envs, args.threads
    env, runner = collected(cfg)  # one rollout in the storage
    alg = runner.alg
    storage = alg.storage
    eager = (alg._raw_actor, alg._raw_critic)
    t0 = time.perf_counter()
    alg.compile(args.mode)
    compiled = (alg.actor, alg.critic)
    PPO.update(alg)  # compiles forward and backward
    with torch.inference_mode():
        alg.act(storage.observations[0])  # compiles the inference graph
    compile_s = time.perf_counter() - t0
    alg.transition.clear()

    def act_phase() -> None:
        with torch.inference_mode():
            for i in range(storage.num_transitions_per_env):
                alg.act(storage.observations[i])
        alg.transition.clear()

    phases = {"act": act_phase, "update": lambda: PPO.update(alg)}
    variants = {"eager": eager, "compiled": compiled}
    times = {(ph, v): [] for ph in phases for v in variants}
    for _ in range(args.reps):
        for ph, fn in phases.items():
            for v, (actor, critic) in variants.items():
                alg.actor, alg.critic = actor, critic
                t = time.perf_counter()
                fn()
                times[ph, v].append(time.perf_counter() - t)
    env.close()
    print(f"preset {args.preset}: {env.num_envs} robots x {cfg.runner.num_steps_per_env} steps, "
          f"{cfg.ppo.num_learning_epochs} epochs x {cfg.ppo.num_mini_batches} mini-batches, "
          f"{cfg.runner.torch_threads} torch thread(s), torch {torch.__version__}; compile (mode {args.mode}) {compile_s:.1f} s; "
          f"{args.reps - 1} repetitions each, interleaved")
    med = {}
    for (ph, v), t in times.items():
        t = sorted(t[1:])
        med[ph, v] = t[len(t) // 2]
        print(f"  {ph:7s} {v:9s} median {med[ph, v]:.6f} s  min {t[0]:.6f}  max {t[-1]:.6f}")
    print(" ".join(f"{ph}_ratio={med[ph, 'compiled'] / med[ph, 'eager']:.3f}" for ph in phases))
    return 0


if __name__ == "__main__":
    sys.exit(main())
