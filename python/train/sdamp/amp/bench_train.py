"""End-to-end training throughput against the env alone, measured side by side in one process.

    python -m sdamp.amp.bench_train [--preset full] [--envs 128] [--threads 2] [--seconds 20] [--iterations 3]
                                    [--warmup 1] [--profile] [--set KEY=VALUE ...]

Prints, as its last line,
``train_steps_per_s=<x> collect_steps_per_s=<c> env_steps_per_s=<y> ratio=<x/y>``: env steps (policy
steps x robots) per second of (a) the env stepped with random actions for ``--seconds``, and
(b) ``--iterations`` full AMP-PPO iterations (rollout with policy + style reward, PPO update,
discriminator updates) and their rollout part alone, timed after ``--warmup`` untimed ones (default
1: the first iteration's allocations and, with ``runner.torch_compile_mode`` set, the compiling).

``--profile`` also prints, over the ``--iterations`` iterations, where the time goes, per phase:
the env step (physics, observations, rewards), the policy's act (actor and critic forward,
sampling), the AMP step bookkeeping with the style reward (``process_env_step``), the returns,
the PPO update (epochs x mini-batches, mirror loss included) and the discriminator updates, each
as seconds per iteration and share of the iteration.

``--set`` changes a train config field by dotted path as run.py's does (values parsed as JSON),
e.g. ``--set ppo.num_learning_epochs=2``: to measure a change before training with it.
"""

from __future__ import annotations

import argparse
import os
import sys
import time


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m sdamp.amp.bench_train", description=__doc__.split("\n\n")[0])
    p.add_argument("--preset", choices=("smoke", "full", "paper"), default="full")
    p.add_argument("--envs", type=int, default=128)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--iterations", type=int, default=3)
    p.add_argument("--warmup", type=int, default=1,
                   help="untimed iterations first (default 1: the first allocations and torch.compile's compiling)")
    p.add_argument("--profile", action="store_true", help="print the time per phase of the iterations")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                   help="change a train config field, e.g. ppo.num_learning_epochs=2 (repeatable)")
    args = p.parse_args(argv)
    if args.envs < 1 or args.threads < 1 or args.seconds <= 0 or args.iterations < 1 or args.warmup < 0:
        print("bench_train: --envs, --threads, --iterations must be >= 1, --warmup >= 0 and --seconds > 0", file=sys.stderr)
        return 2
    from sdamp.config.openmp import set_openmp_env

    spin = set_openmp_env()
    import torch

    from sdamp.amp.glue import build_env, seed_everything
    from sdamp.amp.runner import AmpRunner
    from sdamp.config.train_cfg import PRESETS, parse_overrides, set_value, to_rsl_rl_dict

    cfg = PRESETS[args.preset]()
    cfg.runner.num_envs, cfg.runner.threads = args.envs, args.threads
    try:
        for key, value in parse_overrides(args.overrides).items():
            set_value(cfg, key, value)
    except ValueError as e:
        print(f"bench_train: --set: {e}", file=sys.stderr)
        return 2
    try:
        rsl_cfg = to_rsl_rl_dict(cfg)
    except ValueError as e:
        print(f"bench_train: {e}", file=sys.stderr)
        return 2
    torch.set_num_threads(cfg.runner.torch_threads)
    seed_everything(0)
    env, iface, _ = build_env(cfg)
    n = env.num_envs
    steps, t0 = 0, time.time()
    with torch.inference_mode():
        while time.time() - t0 < args.seconds:
            env.step(torch.randn(n, env.num_actions))
            steps += n
    env_sps = steps / (time.time() - t0)
    runner = AmpRunner(env, rsl_cfg, iface, printer=lambda s: None)
    phases = instrument(runner) if args.profile else None
    runner.learn(args.warmup)  # untimed: first allocations, and torch.compile's compiling
    if phases is not None:
        phases.update(dict.fromkeys(phases, 0.0))
    steps0, wall0 = runner.total_steps, runner.total_time_s
    runner.learn(args.iterations)
    timed = runner.history[args.warmup:]
    total = runner.total_steps - steps0
    wall = runner.total_time_s - wall0
    collect = sum(cfg.runner.num_steps_per_env * n / r["collect_steps_per_s"] for r in timed)
    train_sps = total / wall
    collect_sps = total / collect
    wait = os.environ.get("OMP_WAIT_POLICY") or "unset (spin, then sleep)"
    print(f"preset {args.preset}: {n} robots, {args.threads} physics threads, {cfg.runner.torch_threads} torch thread(s), "
          f"OMP_WAIT_POLICY {wait}, GOMP_SPINCOUNT {spin}, torch.compile {cfg.runner.torch_compile_mode or 'off'}, "
          f"{args.iterations} iterations timed after {args.warmup} untimed")
    print(f"train_steps_per_s={train_sps:.1f} collect_steps_per_s={collect_sps:.1f} env_steps_per_s={env_sps:.1f} "
          f"ratio={train_sps / env_sps:.3f}")
    if phases is not None:
        print(profile_table(phases, wall, args.iterations))
    env.close()
    return 0


PHASES = (("env.step", "env", "step"), ("act", "alg", "act"), ("process_env_step", "alg", "process_env_step"),
          ("compute_returns", "alg", "compute_returns"), ("update", "alg", "update"),
          ("update_discriminators", "alg", "update_discriminators"))


def instrument(runner) -> dict[str, float]:
    """Wrap the runner's env and algorithm methods of ``PHASES`` with wall-clock accumulators;
    returns the dict they add their seconds to (instance attributes only; the classes are untouched)."""
    spent = {name: 0.0 for name, _, _ in PHASES}
    for name, owner, method in PHASES:
        obj = runner.env if owner == "env" else runner.alg
        inner = getattr(obj, method)

        def timed(*a, _inner=inner, _name=name, **k):
            t = time.perf_counter()
            try:
                return _inner(*a, **k)
            finally:
                spent[_name] += time.perf_counter() - t
        setattr(obj, method, timed)
    return spent


def profile_table(spent: dict[str, float], wall_s: float, iterations: int) -> str:
    """The phases as rows: s per iteration and share of the iterations' wall time. ``update`` is
    split into the PPO part and the discriminator part; ``other`` is what no phase covers."""
    rows = {
        "env step (physics, obs, rewards)": spent["env.step"],
        "policy act (actor + critic forward)": spent["act"],
        "AMP step + style reward": spent["process_env_step"],
        "returns (GAE)": spent["compute_returns"],
        "PPO update (epochs, mirror loss)": spent["update"] - spent["update_discriminators"],
        "discriminator updates": spent["update_discriminators"],
    }
    rows["other (logging, loop)"] = wall_s - sum(rows.values())
    lines = [f"{'phase':40s} {'s/iteration':>12s} {'share':>7s}"]
    for name, sec in rows.items():
        lines.append(f"{name:40s} {sec / iterations:12.3f} {100 * sec / wall_s:6.1f}%")
    lines.append(f"{'iteration':40s} {wall_s / iterations:12.3f} {100.0:6.1f}%")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
