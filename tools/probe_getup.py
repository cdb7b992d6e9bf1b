"""Probe how far a training checkpoint has learned to get up, without exporting it.

    python tools/probe_getup.py RUN_DIR [--checkpoint PATH] [--robots 16] [--seconds 10] [--seed 0]

Getting up is learned backwards from the recovery clip's reference-state starts: first from
frames just before the clip stands again, then from further back. The probe starts robots from
fallen frames of the recovery clip (fallen by the env's definition), binned by how long the clip
itself still takes to stand from that frame (``sdamp.robot.standing.seconds_to_stand``), and from the
fallen cache (states the env drops the robot into, lying still), binned into the randomly dropped
states and the flat ones lying prone, supine or on a flank. Each start runs RUN_DIR's env
recipe with the actor's mean action at a zero command for ``--seconds``, no pushes, no noise,
no long-down limit. Per start bin it prints:

- ``stood``: share of robots that stand up within the horizon by the evaluation's criterion
  (``sdamp.robot.standing.time_to_stand`` with ``CriteriaCfg``'s height, tilt and hold), and
  their median time;
- ``host``: share passing HoST's criterion (``sdamp.robot.standing.host_success``);
- ``max height``: mean over robots of the highest pelvis height reached, m;
- ``up at end``: share not fallen (the env's definition) at the last step.

A monitor between checkpoints; tools/evaluate.py (supine and prone starts) is the evaluation of
record. Exit status 2 on a bad argument or a missing run dir or checkpoint.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


CLIP_BINS_S = ((0.0, 0.5), (0.5, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, float("inf")))
"""Start bins by the clip's own remaining time to stand from the start frame, s: (lo, hi]."""

CACHE_BINS = ("dropped", "flat prone", "flat supine", "flat side")
"""Start bins of the fallen cache (``cache_bins``)."""


def cache_bins(flat, gravity_b):
    """(label, state indices) per ``CACHE_BINS``: the randomly dropped states, and the flat ones
    split by how they lie: prone (g_x > 0.5, chest down), supine (g_x < -0.5), side (the rest)."""
    import numpy as np

    flat = np.asarray(flat, bool)
    gx = np.asarray(gravity_b)[:, 0]
    masks = (~flat, flat & (gx > 0.5), flat & (gx < -0.5), flat & (np.abs(gx) <= 0.5))
    return [(label, np.flatnonzero(m)) for label, m in zip(CACHE_BINS, masks)]


def probe(run_dir: Path, ckpt: Path, robots: int, seconds: float, seed: int) -> list[dict]:
    import numpy as np

    from sdamp.envs.g1_env import G1Env
    from sdamp.eval.metrics import tilt_rad
    from sdamp.robot.standing import host_success, time_to_stand
    from sdamp.eval.probe import act, load_actor, probe_env_cfg
    from sdamp.motions.dataset import RECOVERY_CLIP

    from sdamp.motions.quat import projected_gravity

    tc, actor = load_actor(run_dir, ckpt)
    cfg = probe_env_cfg(tc, robots * (len(CLIP_BINS_S) + len(CACHE_BINS)), seconds)
    cfg.commands.zero_fraction = 1.0
    env = G1Env(cfg)
    rng = np.random.default_rng(seed)
    clip = env._library()[RECOVERY_CLIP]
    fallen, to_stand = env.recovery_clip_to_stand()
    names, qpos, qvel = [], [], []
    for lo, hi in CLIP_BINS_S:
        frames = np.flatnonzero(fallen & (to_stand > lo) & (to_stand <= hi) & np.isfinite(to_stand)
                                & env.clip_start_ok(RECOVERY_CLIP))  # as the env's starts
        if not frames.size:
            raise SystemExit(f"error: the recovery clip has no fallen frame {lo}-{hi} s before it stands")
        pick = rng.choice(frames, size=robots)
        names.append(f"clip {lo:g}-{hi:g} s before standing ({frames.size} frames)")
        q = clip.qpos[pick].copy()
        q[:, 2] += cfg.resets.clip_height_offset_m + env.clip_floor_lift(RECOVERY_CLIP)[pick]  # as the env's starts
        qpos.append(q)
        qvel.append(clip.qvel[pick])
    cache = env._fallen_states()
    for label, states in cache_bins(cache["flat"], projected_gravity(cache["qpos"][:, 3:7])):
        if not states.size:  # e.g. no flat states in a cache with resets.fallen_cache_flat_fraction 0
            continue
        pick = rng.choice(states, size=robots)
        names.append(f"fallen cache, {label} ({states.size} states)")
        qpos.append(cache["qpos"][pick])
        qvel.append(cache["qvel"][pick])
    qpos, qvel = np.concatenate(qpos), np.concatenate(qvel)
    pad = np.arange(env.num_envs) % qpos.shape[0]  # the robots of skipped bins repeat others, unreported
    qpos, qvel = qpos[pad], qvel[pad]
    qpos[:, 0:2] = 0.0
    lay = env.layout
    env.state[:, lay.state_qpos] = qpos
    env.state[:, lay.state_qvel] = qvel
    ids = np.arange(env.num_envs)
    env.commands_mgr.commands[:] = 0.0
    env._observe(ids, first=True)
    obs = env.get_observations()
    steps = int(round(seconds / env.step_dt))
    heights, tilts = [], []
    for _ in range(steps):
        obs, *_ = env.step(act(actor, obs))
        m = env._measure(ids)
        heights.append(m["base_height"])
        tilts.append(tilt_rad(m["quat"]))
    up_end = ~env.fallen.copy()
    env.close()
    heights, tilts = np.array(heights), np.array(tilts)
    t = (np.arange(steps) + 1) * env.step_dt
    out = []
    for b, name in enumerate(names):
        rows = range(b * robots, (b + 1) * robots)
        times = [time_to_stand(t, heights[:, i], tilts[:, i], start_s=0.0) for i in rows]
        ok = [x for x in times if x is not None]
        out.append({"start": name, "robots": robots, "stood": len(ok) / robots,
                    "median_time_s": float(np.median(ok)) if ok else None,
                    "host": float(np.mean([host_success(heights[:, i]) for i in rows])),
                    "max_height_m": float(heights[:, rows].max(axis=0).mean()),
                    "up_at_end": float(up_end[list(rows)].mean())})
    return out


def main(argv: list[str] | None = None) -> int:
    from sdamp.robot.standing import CriteriaCfg

    crit = CriteriaCfg()
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR")
    p.add_argument("--checkpoint", type=Path, default=None, help="default: the run's newest checkpoint")
    p.add_argument("--robots", type=int, default=16, help="robots per start bin")
    p.add_argument("--seconds", type=float, default=crit.stand_horizon_s,
                   help=f"horizon of each start (default: the evaluation's, {crit.stand_horizon_s:g} s)")
    p.add_argument("--seed", type=int, default=0, help="picks the start frames")
    args = p.parse_args(argv)
    if not args.seconds >= crit.stand_hold_s:
        p.error(f"--seconds: {args.seconds} must be >= {crit.stand_hold_s:g} "
                f"(standing is counted once held for {crit.stand_hold_s:g} s)")
    from sdamp.eval.probe import checked_run_and_checkpoint

    ckpt = checked_run_and_checkpoint(p, args)
    print(f"{ckpt} | {args.robots} robots per start, {args.seconds} s at a zero command, no pushes, no noise, mean action")
    for r in probe(args.run_dir, ckpt, args.robots, args.seconds, args.seed):
        med = f"{r['median_time_s']:.2f} s" if r["median_time_s"] is not None else "-"
        print(f"{r['start']}: stood {r['stood']:.3f} (median {med}) | host {r['host']:.3f} | "
              f"max height {r['max_height_m']:.3f} m | up at end {r['up_at_end']:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
