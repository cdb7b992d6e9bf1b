"""Throughput of the training env against the raw physics ceiling, side by side.

    python tools/bench_env.py --envs 128 --threads 2 --seconds 30 [--table]

Ceiling: only physics on the same per-robot models, the same number of robots and threads, the
same substeps per call and the same kind of motion (random PD targets from the env's reset
states): ``mujoco.rollout`` (what the env uses) and, for the record, a Python thread pool calling
``mj_step`` on N MjData. Env: ``G1Env.step`` with random actions (actions, physics, observations,
rewards, resets). The two are measured in alternating rounds of about one second, so load from
other processes hits both alike. Rates are policy steps per second (physics steps / decimation),
summed over robots. The LAST line is
``env_steps_per_s=<x> physics_ceiling_steps_per_s=<y> ratio=<x/y>`` (ceiling = the faster of the two).
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import mujoco
import numpy as np
import torch

from sdamp.config.env_cfg import EnvCfg
from sdamp.envs import G1Env
from sdamp.robot import g1


class RolloutCeiling:
    """Only physics: rollout of ``decimation`` substeps per call with random PD targets."""

    def __init__(self, env: G1Env, rng: np.random.Generator):
        self.env, self.rng = env, rng
        self.state = env.state.copy()
        self.ctrl = np.zeros_like(env._ctrl)
        self.out_s = np.empty_like(env._out_state)
        self.out_sd = np.empty_like(env._out_sensor)
        self.targets = [g1.DEFAULT_JOINT_POS + g1.ACTION_SCALE * rng.normal(size=(env.num_envs, g1.NUM_JOINTS)) for _ in range(16)]
        self.k = 0

    def step(self) -> None:
        self.ctrl[:, :, self.env.layout.actuator_ids] = self.targets[self.k % 16][:, None, :]
        self.k += 1
        self.env.physics.step(self.state, self.ctrl, self.out_s, self.out_sd)
        self.state = np.ascontiguousarray(self.out_s[:, -1])
        if self.k % 500 == 0:
            self.state = self.env.state.copy()


class ThreadPoolCeiling:
    """Only physics: a Python thread pool calling mj_step on N MjData (one model per robot)."""

    def __init__(self, env: G1Env, threads: int, rng: np.random.Generator):
        models = env.physics._model_list
        self.pairs = [(m, mujoco.MjData(m)) for m in models]
        lay = env.layout
        for (m, d), st in zip(self.pairs, env.state):
            d.qpos[:] = st[lay.state_qpos]
            d.qvel[:] = st[lay.state_qvel]
        self.aids = lay.actuator_ids
        self.targets = [g1.DEFAULT_JOINT_POS + g1.ACTION_SCALE * rng.normal(size=(env.num_envs, g1.NUM_JOINTS)) for _ in range(16)]
        self.threads = max(1, threads)
        self.pool = ThreadPoolExecutor(self.threads)
        self.chunks = [list(range(i, len(self.pairs), self.threads)) for i in range(self.threads)]
        self.dec = env.decimation
        self.k = 0

    def _work(self, idx, tgt):
        for i in idx:
            m, d = self.pairs[i]
            d.ctrl[self.aids] = tgt[i]
            for _ in range(self.dec):
                mujoco.mj_step(m, d)

    def step(self) -> None:
        tgt = self.targets[self.k % 16]
        self.k += 1
        list(self.pool.map(lambda c: self._work(c, tgt), self.chunks))

    def close(self):
        self.pool.shutdown()


def measure(envs: int, threads: int, seconds: float, seed: int = 0, with_pool: bool = True) -> dict:
    """Alternate ~1 s rounds of each runner until each had ``seconds``; policy steps per second."""
    cfg = EnvCfg()
    cfg.sim.num_envs, cfg.sim.num_threads, cfg.sim.seed = envs, threads, seed
    env = G1Env(cfg)
    rng = np.random.default_rng(seed)
    gen = torch.Generator().manual_seed(seed)
    actions = [torch.randn(envs, g1.NUM_JOINTS, generator=gen) for _ in range(16)]
    k = [0]

    def env_step():
        env.step(actions[k[0] % 16])
        k[0] += 1

    runners = {"env": env_step, "rollout": RolloutCeiling(env, rng).step}
    pool = None
    if with_pool:
        pool = ThreadPoolCeiling(env, threads, rng)
        runners["threadpool"] = pool.step
    for f in runners.values():
        f()
    spent = {n: 0.0 for n in runners}
    calls = {n: 0 for n in runners}
    round_s = min(1.0, seconds)
    while min(spent.values()) < seconds:
        for name, f in runners.items():
            t0 = time.perf_counter()
            c = 0
            while time.perf_counter() - t0 < round_s:
                f()
                c += 1
            spent[name] += time.perf_counter() - t0
            calls[name] += c
    if pool is not None:
        pool.close()
    env.close()
    return {n: calls[n] * envs / spent[n] for n in runners}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--envs", type=int, default=128)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--seconds", type=float, default=30.0, help="measured time of each runner (default 30)")
    p.add_argument("--table", action="store_true", help="first a table over envs (32, 128, 512) x threads (1, 2)")
    p.add_argument("--table-seconds", type=float, default=4.0, help="measured time per runner per table cell")
    args = p.parse_args(argv)
    for name in ("envs", "threads"):
        if getattr(args, name) < 1:
            print(f"bench_env: --{name} must be >= 1", file=sys.stderr)
            return 2
    if args.seconds <= 0 or args.table_seconds <= 0:
        print("bench_env: --seconds and --table-seconds must be > 0", file=sys.stderr)
        return 2
    if args.table:
        print(f"{'envs':>5} {'threads':>7} {'env':>10} {'rollout':>10} {'threadpool':>10} {'env/ceiling':>11}")
        for envs in (32, 128, 512):
            for threads in (1, 2):
                r = measure(envs, threads, args.table_seconds)
                ceil = max(r["rollout"], r["threadpool"])
                print(f"{envs:>5} {threads:>7} {r['env']:>10.0f} {r['rollout']:>10.0f} {r['threadpool']:>10.0f} {r['env'] / ceil:>11.3f}", flush=True)
    r = measure(args.envs, args.threads, args.seconds)
    ceil = max(r["rollout"], r["threadpool"])
    print(f"rollout_ceiling_steps_per_s={r['rollout']} threadpool_ceiling_steps_per_s={r['threadpool']}")
    print(f"env_steps_per_s={r['env']} physics_ceiling_steps_per_s={ceil} ratio={r['env'] / ceil}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
