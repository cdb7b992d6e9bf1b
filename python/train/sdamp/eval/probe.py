"""Quick checkpoint probes in the training env (tools/probe_gait.py, tools/probe_getup.py).

A probe runs a training checkpoint's actor (mean action) in its run's env recipe without
exporting a bundle: the monitor between checkpoints. tools/evaluate.py on an exported bundle is
the evaluation of record.
"""

from __future__ import annotations

import json
from pathlib import Path


def checked_run_and_checkpoint(parser, args) -> Path:
    """The checkpoint a probe runs, after the checks both probes share: ``args.run_dir`` holds a
    train_cfg.json, ``args.robots`` >= 1, ``args.checkpoint`` (default: the run's newest) exists.
    Each failure is ``parser.error`` (exit 2) naming the argument. Sets torch to one thread."""
    if not (args.run_dir / "train_cfg.json").is_file():
        parser.error(f"RUN_DIR: {args.run_dir / 'train_cfg.json'} not found (is {args.run_dir} a run directory?)")
    if args.robots < 1:
        parser.error(f"--robots: {args.robots} must be >= 1")
    from sdamp.amp.runner import latest_checkpoint

    try:
        ckpt = args.checkpoint or latest_checkpoint(args.run_dir)
    except FileNotFoundError as e:
        parser.error(f"RUN_DIR: {e}")
    if not ckpt.is_file():
        parser.error(f"--checkpoint: {ckpt} not found")
    import torch

    torch.set_num_threads(1)
    return ckpt


def run_or_policy_checkpoint(parser, source: Path, checkpoint: Path | None) -> Path:
    """The checkpoint a tool reads from RUN_OR_POLICY_DIR ``source``: ``checkpoint`` if given,
    else a policy folder's checkpoint.pt, else the run's newest. Each failure (no train_cfg.json, no
    checkpoint, a missing file) is ``parser.error`` (exit 2) naming the argument."""
    if not (source / "train_cfg.json").is_file():
        parser.error(f"RUN_OR_POLICY_DIR: {source / 'train_cfg.json'} not found")
    if checkpoint is None:
        if (source / "checkpoint.pt").is_file():
            return source / "checkpoint.pt"
        from sdamp.amp.runner import latest_checkpoint

        try:
            return latest_checkpoint(source)
        except FileNotFoundError as e:
            parser.error(f"RUN_OR_POLICY_DIR: {e}")
    if not checkpoint.is_file():
        parser.error(f"--checkpoint: {checkpoint} not found")
    return checkpoint


def load_actor(run_dir: Path, ckpt: Path):
    """(train config, actor) of checkpoint ``ckpt`` of run ``run_dir`` (its train_cfg.json)."""
    from sdamp.amp.glue import actor_from_checkpoint
    from sdamp.amp.runner import load_checkpoint
    from sdamp.config.train_cfg import from_dict

    tc = from_dict(json.loads((run_dir / "train_cfg.json").read_text()))
    return tc, actor_from_checkpoint(load_checkpoint(ckpt), tc)


def probe_env_cfg(tc, robots: int, seconds: float):
    """The run's env recipe (its env overrides, domain randomization kept) for a probe: ``robots``
    robots on one physics thread, every reset standing, no fall or command curriculum, no
    get-up assist, no long-down limit, commands held for longer than ``seconds``, no pushes, no observation noise."""
    from sdamp.amp.glue import apply_env_overrides
    from sdamp.config.env_cfg import EnvCfg

    cfg = apply_env_overrides(EnvCfg(), tc.env)
    cfg.sim.num_envs, cfg.sim.num_threads = robots, 1
    cfg.observations.add_noise = False
    r = cfg.resets
    r.standing_fraction, r.rsi_locomotion_fraction, r.rsi_recovery_fraction, r.fallen_cache_fraction = 1.0, 0.0, 0.0, 0.0
    cfg.fall_curriculum.enabled = False
    cfg.assist.enabled = False
    cfg.terminations.long_down_s = None
    cfg.commands.resample_interval_s = (2 * seconds, 2 * seconds)
    cfg.commands.curriculum.enabled = False
    cfg.domain_rand.pushes = False
    return cfg


def act(actor, obs):
    """The actor's mean action for an env observation TensorDict."""
    import torch
    from tensordict import TensorDict

    with torch.no_grad():
        return actor(TensorDict({"policy": obs["policy"]}, batch_size=[obs["policy"].shape[0]]))
