"""Distil a clock-trained policy folder into a clock-free student of the ``paper`` preset (DAgger).

    python tools/distill.py TEACHER_FOLDER --out STUDENT_FOLDER [--steps N] [--robots R]
                            [--threads T] [--seed S] [--round-steps K] [--beta B] [--beta-decay D]
                            [--noise-fraction F] [--dataset M] [--lr LR] [--init narrow|fresh]
                            [--clock-labels env|aligned]
                            [--save-every K] [--probe-robots P] [--probe-seconds S]

The teacher acts in its own training env (its train_cfg.json env overrides: the gait clock on,
its resets, fallen starts, pushes and commands, fast mode included; the curricula where its
training left them); the student sees the same observation without the ``gait_phase`` columns
(``sdamp.amp.distill``: the algorithm, the dataset and what the folder holds). One line per
DAgger round: env steps so far, the student's action MSE against the teacher on the round's fresh
states (before it trains on them), the share of the round's actions the student took, ETA.

STUDENT_FOLDER is a policy folder that ``python python/train/run.py --resume STUDENT_FOLDER
--out runs/NEXT --reset-discriminators`` continues under the paper recipe. It is written every
``--save-every`` rounds, at the end, and on Ctrl-C / SIGTERM (after the current round; exit
130 / 143). Then, unless ``--probe-robots 0``, teacher and student are probed as
tools/probe_gait.py does (standing starts, no pushes, no noise, mean action) at vx 0.5, 1.0 and
2.0 m/s: mean forward speed and fallen share, printed and written into distill.json.
Exit status 2 on a bad argument, naming it.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

PROBE_VX = (0.5, 1.0, 2.0)


def parser() -> argparse.ArgumentParser:
    from sdamp.amp.distill import DistillCfg

    d = DistillCfg()
    p = argparse.ArgumentParser(prog="distill.py", description=__doc__.split("\n\n")[0])
    p.add_argument("teacher", type=Path, metavar="TEACHER_FOLDER", help="policy folder (train_cfg.json + checkpoint.pt) or run dir")
    p.add_argument("--out", type=Path, required=True, metavar="STUDENT_FOLDER", help="the student's policy folder (new)")
    p.add_argument("--steps", type=int, default=d.total_steps, help=f"env steps in all (robots x policy steps; default {d.total_steps})")
    p.add_argument("--robots", type=int, default=d.num_envs, help=f"robots (default {d.num_envs})")
    p.add_argument("--threads", type=int, default=d.threads, help=f"physics threads (default {d.threads})")
    p.add_argument("--seed", type=int, default=d.seed, help=f"env and torch seed, a training seed (default {d.seed})")
    p.add_argument("--round-steps", type=int, default=d.round_steps, help=f"policy steps per robot per round (default {d.round_steps})")
    p.add_argument("--beta", type=float, default=d.beta, help=f"the teacher's share of actions in round 1 (default {d.beta})")
    p.add_argument("--beta-decay", type=float, default=d.beta_decay, help=f"beta_k = beta * decay^(k-1) (default {d.beta_decay})")
    p.add_argument("--noise-fraction", type=float, default=d.noise_fraction,
                   help=f"share of robots acting with the actor's action noise (default {d.noise_fraction})")
    p.add_argument("--dataset", type=int, default=d.dataset_size, help=f"ring buffer samples (default {d.dataset_size})")
    p.add_argument("--lr", type=float, default=d.learning_rate, help=f"Adam learning rate (default {d.learning_rate})")
    p.add_argument("--clock-labels", choices=("env", "aligned"), default=d.clock_labels,
                   help="teacher labels with the clock aligned to the student's gait (default) or with the env clock")
    p.add_argument("--init", choices=("narrow", "fresh"), default=d.init,
                   help="student weights: the teacher's narrowed (default) or rsl-rl's initialization")
    p.add_argument("--save-every", type=int, default=25, help="write the folder every K rounds (default 25)")
    p.add_argument("--probe-robots", type=int, default=16, help="robots per probe command; 0: no probe (default 16)")
    p.add_argument("--probe-seconds", type=float, default=8.0, help="seconds per probe command (default 8)")
    return p


def _cfg(p: argparse.ArgumentParser, a):
    from sdamp.amp.distill import DistillCfg

    cfg = DistillCfg(total_steps=a.steps, num_envs=a.robots, threads=a.threads, seed=a.seed, round_steps=a.round_steps,
                     beta=a.beta, beta_decay=a.beta_decay, noise_fraction=a.noise_fraction, dataset_size=a.dataset,
                     learning_rate=a.lr, init=a.init, clock_labels=a.clock_labels)
    flags = {"total_steps": "--steps", "num_envs": "--robots", "threads": "--threads", "seed": "--seed",
             "round_steps": "--round-steps", "beta": "--beta", "beta_decay": "--beta-decay",
             "noise_fraction": "--noise-fraction", "dataset_size": "--dataset", "learning_rate": "--lr", "init": "--init",
             "clock_labels": "--clock-labels"}
    try:
        return cfg.check()
    except ValueError as e:
        field, _, rest = str(e).partition(":")
        p.error(f"{flags.get(field, field)}:{rest}")


def _check_args(p: argparse.ArgumentParser, a) -> None:
    if not (a.teacher / "train_cfg.json").is_file():
        p.error(f"TEACHER_FOLDER: {a.teacher / 'train_cfg.json'} not found (is {a.teacher} a policy folder?)")
    if not (a.teacher / "checkpoint.pt").is_file() and not (a.teacher / "checkpoints").is_dir():
        p.error(f"TEACHER_FOLDER: {a.teacher} has neither checkpoint.pt nor checkpoints/")
    if a.out.resolve() == a.teacher.resolve():
        p.error("--out: the student's folder cannot be the teacher's")
    if (a.out / "checkpoint.pt").exists() or (a.out / "checkpoints").exists():
        p.error(f"--out: {a.out} already holds a checkpoint; choose a new folder")
    if a.out.exists() and not a.out.is_dir():
        p.error(f"--out: {a.out} is not a directory")
    if a.save_every < 1:
        p.error(f"--save-every: {a.save_every} must be >= 1")
    if a.probe_robots < 0:
        p.error(f"--probe-robots: {a.probe_robots} must be >= 0")
    if a.probe_robots and not a.probe_seconds > 2.0:
        p.error(f"--probe-seconds: {a.probe_seconds} must be > 2 (the first 2 s are not counted)")


def probe_pair(teacher_folder: Path, teacher_ckpt: Path, student_folder: Path, robots: int, seconds: float) -> dict:
    """{"teacher": rows, "student": rows} of tools/probe_gait.py's ``probe`` at ``PROBE_VX`` (each
    in its own recipe's env: the teacher with its clock, the student in the paper env)."""
    from probe_gait import probe

    cmds = [(vx, 0.0) for vx in PROBE_VX]
    keep = ("vx_cmd", "vx", "fallen", "double_support", "flight")
    return {who: [{k: r[k] for k in keep} for r in probe(folder, ckpt, cmds, robots, seconds)]
            for who, folder, ckpt in (("teacher", teacher_folder, teacher_ckpt),
                                      ("student", student_folder, student_folder / "checkpoint.pt"))}


def main(argv: list[str] | None = None) -> int:
    p = parser()
    a = p.parse_args(argv)
    _check_args(p, a)
    cfg = _cfg(p, a)
    import torch

    torch.set_num_threads(1)
    from sdamp.amp.distill import Distiller, load_teacher, recipe_files, update_record, write_student_folder

    try:
        teacher = load_teacher(a.teacher)
    except (FileNotFoundError, ValueError, RuntimeError) as e:
        p.error(f"TEACHER_FOLDER: {e}")
    try:
        distiller = Distiller(teacher, cfg)
    except ValueError as e:  # the layouts do not match (a teacher without the clock, say)
        p.error(f"TEACHER_FOLDER: {e}")
    recipe = recipe_files(distiller.student_cfg)
    print(f"teacher {teacher.ckpt} (iteration {int(teacher.loaded['iter'])}, "
          f"{int(teacher.loaded.get('total_steps', 0)) / 1e6:.1f} M steps, obs {teacher.actor.obs_dim}) -> student "
          f"{a.out} (preset {distiller.student_cfg.preset}, obs {len(distiller.cols)}) | {cfg.num_envs} robots, "
          f"{cfg.num_rounds} rounds of {cfg.round_steps} steps, {cfg.total_steps} env steps", flush=True)
    received: list[int] = []

    def on_signal(signum, frame):
        if received:
            raise KeyboardInterrupt
        received.append(signum)
        distiller.stop_requested = True
        print(f"\n{signal.Signals(signum).name}: finishing this round, then writing {a.out}", flush=True)

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    def on_round(d: Distiller) -> None:
        if d.round % a.save_every == 0:
            write_student_folder(a.out, d, recipe)

    distiller.run(on_round=on_round)
    write_student_folder(a.out, distiller, recipe)
    distiller.env.close()
    s = distiller.summary()
    print(f"wrote {a.out}: {s['env_steps']} env steps, {s['rounds']} rounds, final fresh MSE {s['final_mse_fresh']:.5f}, "
          f"{s['wall_s'] / 60:.1f} min", flush=True)
    if received:
        return 128 + received[0]
    if a.probe_robots:
        rows = probe_pair(teacher.folder, teacher.ckpt, a.out, a.probe_robots, a.probe_seconds)
        for t, st in zip(rows["teacher"], rows["student"]):
            print(f"probe vx cmd {t['vx_cmd']:.1f}: teacher vx {t['vx']:+.3f} fallen {t['fallen']:.3f} | "
                  f"student vx {st['vx']:+.3f} fallen {st['fallen']:.3f}", flush=True)
        extra = {"probe": {"robots": a.probe_robots, "seconds": a.probe_seconds,
                           "how": "tools/probe_gait.py's probe: standing starts, no pushes, no noise, mean action; "
                                  "vx = mean forward speed of upright robot-time after 2 s, fallen = share of robot-time",
                           **rows}}
        update_record(a.out, extra)
    return 0


if __name__ == "__main__":
    sys.exit(main())
