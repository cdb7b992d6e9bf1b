"""Probe a training checkpoint's deterministic gait in the training env, without exporting it.

    python tools/probe_gait.py RUN_DIR [--checkpoint PATH] [--vx 0.0 0.5 1.0] [--wz 1.0 -1.0]
                                   [--robots 16] [--seconds 8]

For each forward command (vx, 0, 0) and each turning command (0, 0, wz) given with ``--wz``:
RUN_DIR's env recipe (train_cfg.json, with its env overrides and domain randomization), every
robot starting standing, no pushes, no observation noise, the command held
fixed, the actor's mean action. Over the time after the first 2 s it prints, per command:

- ``vx``: mean forward pelvis speed of the upright robots (m/s);
- ``wz``: mean pelvis yaw rate of the upright robots (rad/s, body frame, counter-clockwise > 0);
- ``airborne L/R``: share of upright robot-time each foot is off the ground (touch <= 1 N);
- ``double support``: share of upright robot-time with both feet down;
- ``flight``: share of upright robot-time with both feet off the ground (a run's flight phase);
  these three at the physics rate (every substep, 200 Hz), as tools/evaluate.py counts them;
- ``load shift``: with the gait clock, mean (load on the foot the clock wants down - load on the
  other) / m g while commanded to move; 0 for a robot that stands square, 1 for all weight on
  the stance foot (absent without the clock);
- ``fallen``: share of robot-time fallen (the env's definition; a fallen robot stays down here:
  no long-down limit within the probe).

A quick monitor between checkpoints; tools/evaluate.py is the evaluation of record.
Exit status 2 on a bad argument or a missing run dir or checkpoint.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def probe(run_dir: Path, ckpt: Path, commands: list[tuple[float, float]], robots: int, seconds: float) -> list[dict]:
    """One row per (vx, wz) command of ``commands`` (m/s, rad/s; vy is 0): the measures of the
    module docstring."""
    import numpy as np

    from sdamp.envs.g1_env import G1Env
    from sdamp.envs.rewards import stance_fraction, stance_mask
    from sdamp.eval.probe import act, load_actor, probe_env_cfg

    tc, actor = load_actor(run_dir, ckpt)
    out = []
    for vx, wz in commands:
        cfg = probe_env_cfg(tc, robots, seconds)
        env = G1Env(cfg)
        ids = np.arange(robots)
        env.commands_mgr.commands[:] = [vx, 0.0, wz]
        env._observe(ids, first=True)
        obs = env.get_observations()
        steps, skip = int(round(seconds / env.step_dt)), int(round(2.0 / env.step_dt))
        vxs, wzs, air, fallen, shift = [], [], [], [], []
        for t in range(steps):
            obs, *_ = env.step(act(actor, obs))
            if t < skip:
                continue
            m = env._measure(ids)
            vxs.append(m["lin_vel_b"][:, 0])
            wzs.append(m["ang_vel_b"][:, 2])
            air.append(1.0 - env._contact_sub)  # (robots, substeps, 2)
            fallen.append(env.fallen.copy())
            if cfg.observations.gait_clock and (vx != 0.0 or wz != 0.0):
                cmd = env.commands_mgr.commands.astype(np.float64)
                stance = stance_mask(cmd, env.gait_phase(), stance_fraction(cmd, cfg.rewards))
                force = env._out_sensor[:, -1, env.layout.touch_adr]
                shift.append(np.where(stance[:, 0], force[:, 0] - force[:, 1], force[:, 1] - force[:, 0]) / env.body_weight)
        env.close()
        vxs, wzs, air, fallen = np.array(vxs), np.array(wzs), np.array(air), np.array(fallen)
        up = ~fallen

        def upright_mean(x) -> float:
            """Mean of x (steps, robots) or (steps, robots, substeps) over upright robot-time; NaN
            when no robot was upright."""
            x = np.asarray(x)
            mask = np.broadcast_to(up.reshape(up.shape + (1,) * (x.ndim - 2)), x.shape)
            return float(x[mask].mean()) if up.any() else float("nan")

        row = {"vx_cmd": vx, "wz_cmd": wz, "vx": upright_mean(vxs), "wz": upright_mean(wzs),
               "airborne_left": upright_mean(air[..., 0]), "airborne_right": upright_mean(air[..., 1]),
               "double_support": upright_mean(air.sum(-1) == 0), "flight": upright_mean(air.sum(-1) == 2),
               "fallen": float(fallen.mean())}
        if shift:
            row["load_shift"] = upright_mean(shift)
        out.append(row)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR")
    p.add_argument("--checkpoint", type=Path, default=None, help="default: the run's newest checkpoint")
    p.add_argument("--vx", type=float, nargs="+", default=[0.0, 0.5, 1.0], help="forward commands, m/s")
    p.add_argument("--wz", type=float, nargs="+", default=[], help="turning commands (vx 0), rad/s")
    p.add_argument("--robots", type=int, default=16)
    p.add_argument("--seconds", type=float, default=8.0)
    args = p.parse_args(argv)
    if not args.seconds > 2.0:
        p.error(f"--seconds: {args.seconds} must be > 2 (the first 2 s are not counted)")
    from sdamp.eval.probe import checked_run_and_checkpoint

    ckpt = checked_run_and_checkpoint(p, args)
    print(f"{ckpt} | {args.robots} robots standing, {args.seconds} s, no pushes, no noise, mean action")
    commands = [(vx, 0.0) for vx in args.vx] + [(0.0, wz) for wz in args.wz]
    for r in probe(args.run_dir, ckpt, commands, args.robots, args.seconds):
        shift = f" | load shift {r['load_shift']:.3f}" if "load_shift" in r else ""
        print(f"vx cmd {r['vx_cmd']:+.2f} wz cmd {r['wz_cmd']:+.2f}: vx {r['vx']:+.3f} m/s wz {r['wz']:+.3f} rad/s | airborne L {r['airborne_left']:.3f} "
              f"R {r['airborne_right']:.3f} | double support {r['double_support']:.3f} | flight {r['flight']:.3f}{shift} "
              f"| fallen {r['fallen']:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
