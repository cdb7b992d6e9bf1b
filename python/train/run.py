"""Train the unified G1 policy with state-dependent AMP, or export a run's policy bundle.

    python python/train/run.py --preset smoke|full [--envs N] [--max-iterations K] [--seed S]
                               [--out DIR] [--resume RUN_DIR] [--distributed] [--threads T]
                               [--save-interval K] [--device cpu|cuda] [--no-export]
                               [--set KEY=VALUE ...]
    python python/train/run.py export RUN_DIR [--out DIR] [--checkpoint FILE]
    torchrun --nnodes N --nproc_per_node P python/train/run.py --distributed ...

A run directory holds train_cfg.json, env_cfg.json, env_bundle_info.json, TensorBoard events,
progress.jsonl (one JSON record per iteration), checkpoints/model_<iterations>.pt and, at the
end, bundle/ (policy.onnx + bundle.json). ``--set`` changes any train config field by dotted path
(``--set amp.disc.gp_weight=20``, values parsed as JSON) or overrides an env field
(``--set env.terminations.long_down_s=1.5``); on ``--resume`` the change is written to the run's
train_cfg.json and recorded in config_changes.jsonl with the iteration it took effect.
``--resume`` also takes a shipped policy folder (policies/g1_unified: train_cfg.json +
checkpoint.pt) together with ``--out NEW_RUN_DIR``. Ctrl-C / SIGTERM finish the current iteration, save a checkpoint and exit 130/143.
Bad arguments exit with status 2 and a message naming the argument. Without ``--preset`` (and
without ``--resume``) the smoke preset runs, with a notice. One progress line per iteration of at
most 120 columns, with an ETA (every term: progress.jsonl and TensorBoard). A clean exit removes
RUN_DIR/run.lock.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import signal
import sys
from pathlib import Path

# OpenMP's wait policy is left at its default: OMP_WAIT_POLICY=PASSIVE, set here until session 22,
# made the PPO update with 2 learner threads about 1.8x slower and whole iterations slower
# (docs/training.md, "Throughput", change 3). Its spin count is shortened before torch loads
# (sdamp.config.openmp, change 5).

EXIT_USAGE = 2


class UsageError(Exception):
    """Bad command-line input; exits with status 2."""


def _positive_int(name: str):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}: {text!r} is not an integer") from None
        if v < 1:
            raise argparse.ArgumentTypeError(f"{name}: {v} must be >= 1")
        return v
    return parse


def train_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="run.py",
        description="Train the unified walk/run/recovery G1 policy with state-dependent AMP (rsl-rl-lib 5.5.1 PPO). "
                    "Subcommand: 'run.py export RUN_DIR [--out DIR] [--checkpoint FILE]' writes policy.onnx + bundle.json.",
    )
    p.add_argument("--preset", choices=("smoke", "full", "paper"), default=None,
                   help="configuration preset: smoke (< 3 min, what CI runs), full (the clock-trained shipped "
                        "policy's recipe, about 24 h on 2 cores) or paper (the paper's recipe, issue 30); "
                        "without it and without --resume, smoke, with a notice")
    p.add_argument("--envs", type=_positive_int("--envs"), default=None, help="robots per process (default: preset)")
    p.add_argument("--max-iterations", type=_positive_int("--max-iterations"), default=None,
                   help="total PPO iterations of the run, counting those before a resume (default: preset)")
    p.add_argument("--seed", type=int, default=None, help="random seed (rank r uses seed + r for its robots)")
    p.add_argument("--out", type=Path, default=None, help="run directory (default runs/<utc time>_<preset>)")
    p.add_argument("--resume", type=Path, default=None, metavar="RUN_DIR",
                   help="continue RUN_DIR from its newest checkpoint with its saved configuration")
    p.add_argument("--checkpoint", type=Path, default=None, metavar="CKPT",
                   help="with --resume RUN_DIR: resume from this checkpoint instead of the newest (e.g. the "
                        "newest intact one that the error names when the newest is corrupt)")
    p.add_argument("--distributed", action="store_true",
                   help="one learner per process under torchrun (gloo on CPU, NCCL on GPU)")
    p.add_argument("--threads", type=_positive_int("--threads"), default=None, help="physics worker threads per process")
    p.add_argument("--save-interval", type=_positive_int("--save-interval"), default=None,
                   help="checkpoint every K iterations (default: preset; also at the end and on a stop)")
    p.add_argument("--device", default=None, help="learner device, e.g. cpu or cuda (default: preset)")
    p.add_argument("--no-export", action="store_true", help="do not export a bundle at the end")
    p.add_argument("--reset-discriminators", action="store_true",
                   help="with --resume: start D_rec and D_loco afresh (weights, normalizers, optimizers, replay) "
                        "and keep the policy; needed when --set changes amp.disc.objective or its layers")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                   help="set a train config field (runner.num_envs=64, amp.disc.gp_weight=20) or an env "
                        "field (env.terminations.long_down_s=1.5); VALUE is JSON, else a string; repeatable")
    return p


def export_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="run.py export", description="Export a run's newest checkpoint as a policy bundle.")
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="training run directory")
    p.add_argument("--out", type=Path, default=None, help="bundle directory (default RUN_DIR/bundle)")
    p.add_argument("--checkpoint", type=Path, default=None,
                   help="checkpoint to export (default: the run's newest); exported with the recipe it was trained with")
    return p


def _build_cfg(args):
    from sdamp.config.train_cfg import PRESETS, from_dict, parse_overrides, set_value

    if args.resume is not None:
        cfg_path = args.resume / "train_cfg.json"
        if not cfg_path.is_file():
            raise UsageError(f"--resume: {cfg_path} not found (is {args.resume} a run directory?)")
        try:
            cfg = from_dict(json.loads(cfg_path.read_text()))
        except ValueError as e:  # bad JSON or an unknown/ill-typed config key
            raise UsageError(f"--resume: {cfg_path}: {e}") from e
    else:
        if args.preset is None:
            args.preset = "smoke"
            if os.environ.get("RANK", "0") == "0":
                print("run.py: no --preset given: training the smoke preset (< 3 min on 2 cores); the full "
                      "training (about 24 h on 2 cores) is --preset full", flush=True)
        cfg = PRESETS[args.preset]()
    if args.envs is not None:
        cfg.runner.num_envs = args.envs
    if args.max_iterations is not None:
        cfg.runner.max_iterations = args.max_iterations
    if args.seed is not None:
        from sdamp.robot.seeds import check_training_seed

        try:
            cfg.runner.seed = check_training_seed(args.seed, "--seed")
        except ValueError as e:
            raise UsageError(str(e)) from None
    if args.threads is not None:
        cfg.runner.threads = args.threads
    if args.device is not None:
        cfg.runner.device = args.device
    if args.save_interval is not None:
        cfg.runner.save_interval = args.save_interval
    try:
        args.parsed_overrides = parse_overrides(args.overrides)
    except ValueError as e:
        raise UsageError(f"--set: {e}") from None
    for key, value in args.parsed_overrides.items():
        try:
            set_value(cfg, key, value)
        except ValueError as e:
            raise UsageError(f"--set: {e}") from None
    # Check the env overrides now, before anything is written into the run directory.
    from sdamp.amp.glue import apply_env_overrides
    from sdamp.config.env_cfg import EnvCfg
    from sdamp.config.train_cfg import to_rsl_rl_dict
    from sdamp.envs import check_env_cfg

    try:
        check_env_cfg(apply_env_overrides(EnvCfg(), cfg.env))
        to_rsl_rl_dict(cfg)  # every train field the learner checks, before the run dir is written
    except ValueError as e:  # ConfigError names the field
        raise UsageError(f"{'--set' if args.parsed_overrides else 'train_cfg.json'}: {e}") from None
    return cfg


def _env_overrides_line(env_overrides: dict, new_overrides: dict) -> str:
    """One line naming every env override a resumed run trains with: those kept from the run's
    train_cfg.json (earlier --set values persist across resumes) and, marked "(new)", this call's.
    Decision: printed on every resume, because a kept override is easy to forget: it lives in
    train_cfg.json and on no command line of the resume."""
    if not env_overrides:
        return "env overrides in effect: none (EnvCfg defaults)"
    parts = [f"{k}={json.dumps(v)}" + (" (new)" if f"env.{k}" in new_overrides else "") for k, v in env_overrides.items()]
    return f"env overrides in effect ({len(parts)}): " + ", ".join(parts)


DISC_LAYOUT_KEYS = ("objective", "hidden_dims", "activation")


def _check_discriminator_change(old_amp: dict, new_amp: dict, reset: bool) -> None:
    """A resume whose --set changes what the checkpoint's discriminators are (their objective,
    layers, or whether D_loco takes v_hat) must reset them: a least-squares D's outputs read as
    logits, or the reverse, would give a wrong style reward, silently; a D_loco of another input
    width would not load. UsageError naming the field otherwise."""
    if reset:
        return
    before, after = old_amp.get("loco_condition", True), new_amp.get("loco_condition", True)
    if before != after:
        raise UsageError(f"--set amp.loco_condition: {json.dumps(before)} -> {json.dumps(after)} changes D_loco's input; "
                         "add --reset-discriminators to start it afresh")
    old_disc, new_disc = old_amp.get("disc", {}), new_amp.get("disc", {})
    for key in DISC_LAYOUT_KEYS:
        before = old_disc.get(key, "logistic" if key == "objective" else None)
        after = new_disc.get(key)
        if _as_list(before) != _as_list(after):
            raise UsageError(f"--set amp.disc.{key}: {before!r} -> {after!r} changes the checkpoint's discriminators; "
                             "add --reset-discriminators to start them afresh")


def _as_list(value):
    return list(value) if isinstance(value, (list, tuple)) else value


def scale_critic_output(critic, ratio: float) -> None:
    """Multiply the critic's last linear layer (weight and bias) by ``ratio``: V -> ratio * V, the
    values of a return whose rewards were all scaled by ``ratio`` (used when a resume changes
    amp.task_reward_scale; exact for the task part, which is 99 % of the shipped policy's return)."""
    import torch

    last = [m for m in critic.modules() if isinstance(m, torch.nn.Linear)][-1]
    with torch.no_grad():
        last.weight.mul_(ratio)
        last.bias.mul_(ratio)


def _resume_source(args):
    """(run_dir, checkpoint) to resume from. A shipped policy folder (train_cfg.json +
    checkpoint.pt, no checkpoints/) is copied into a new run dir given by --out."""
    import shutil

    from sdamp.amp.runner import (CHECKPOINT_DIR, CONFIG_CHANGES, RECIPE_FILES, SHIPPED_PROGRESS, latest_checkpoint,
                                  read_shipped_progress)

    src = args.resume
    if (src / CHECKPOINT_DIR).is_dir():
        if args.out is not None and args.out.resolve() != src.resolve():
            raise UsageError(f"--out: a resumed run stays in {src}; --out is only for resuming a policy folder")
        return src, args.checkpoint if args.checkpoint is not None else latest_checkpoint(src)
    if args.checkpoint is not None:
        raise UsageError("--checkpoint: only with --resume RUN_DIR (a policy folder has one checkpoint.pt)")
    if not (src / "checkpoint.pt").is_file():
        raise UsageError(f"--resume: {src} has neither {CHECKPOINT_DIR}/ nor checkpoint.pt")
    if args.out is None:
        raise UsageError(f"--resume {src} is a policy folder: give --out NEW_RUN_DIR to continue it there")
    if (args.out / CHECKPOINT_DIR).is_dir():
        raise UsageError(f"--out: {args.out} already has {CHECKPOINT_DIR}/; resume it directly")
    from sdamp.amp.runner import CheckpointError, load_checkpoint

    try:
        iters = int(load_checkpoint(src / "checkpoint.pt")["iter"])
    except CheckpointError as e:
        raise UsageError(f"--resume: {e}") from None
    (args.out / CHECKPOINT_DIR).mkdir(parents=True)
    for name in (*RECIPE_FILES, CONFIG_CHANGES):
        if (src / name).is_file():
            shutil.copy2(src / name, args.out / name)
    if (src / SHIPPED_PROGRESS).is_file():  # the history continues in the new run dir
        (args.out / "progress.jsonl").write_text(read_shipped_progress(src / SHIPPED_PROGRESS))
    dst = args.out / CHECKPOINT_DIR / f"slim_{iters}.pt"
    shutil.copy2(src / "checkpoint.pt", dst)
    return args.out, dst


def _check_resumable(run_dir: Path, ckpt: Path, chosen: bool) -> None:
    """UsageError (one line) when ``ckpt`` cannot be read: it names the file and the newest
    intact checkpoint, which ``--checkpoint`` resumes from."""
    from sdamp.amp.runner import CheckpointError, load_checkpoint, newest_intact_checkpoint

    try:
        load_checkpoint(ckpt)
    except CheckpointError as e:
        what = "the chosen" if chosen else "the newest"
        intact = newest_intact_checkpoint(run_dir, older_than=ckpt)
        hint = (f"the newest intact one is {intact}: resume from it with --resume {run_dir} --checkpoint {intact}"
                if intact is not None else f"no intact checkpoint in {run_dir / 'checkpoints'}")
        raise UsageError(f"--resume: {what} checkpoint is corrupt: {e}; {hint}") from None


def _layouts(old_env_overrides: dict, new_env_overrides: dict):
    """The observation layouts (``sdamp.envs.g1_env.obs_layout``) of the env before and after."""
    from sdamp.amp.glue import apply_env_overrides
    from sdamp.config.env_cfg import EnvCfg
    from sdamp.envs.g1_env import obs_layout

    return tuple(obs_layout(apply_env_overrides(EnvCfg(), o)) for o in (old_env_overrides, new_env_overrides))


def _widen_if_needed(ckpt: Path, old: dict, new: dict, rank: int) -> Path:
    """When the --set overrides changed the observation layout from ``old`` to ``new`` (checked to
    be a policy folder's copy before anything was written), rewrite the copied checkpoint onto the
    new layout (``sdamp.amp.widen``: added inputs start with zero weights) and return it; an
    unchanged layout returns ``ckpt`` as it is."""
    if old == new:
        return ckpt
    from sdamp.amp.runner import atomic_torch_save, load_checkpoint
    from sdamp.amp.widen import LayoutError, widen_checkpoint

    try:
        widened = widen_checkpoint(load_checkpoint(ckpt), old, new)
    except LayoutError as e:
        raise UsageError(f"--set: {e}") from None
    if rank == 0:
        atomic_torch_save(widened, ckpt)
        added = [n for n, _ in new["policy"] if n not in dict(old["policy"])]
        print(f"observation changed: {ckpt.name} widened to {sum(d for _, d in new['policy'])} policy inputs "
              f"(new, zero-weighted: {', '.join(added)})", flush=True)
    return ckpt


LOCK_FILE = "run.lock"


def _lock_run_dir(run_dir: Path):
    """Hold an exclusive lock on RUN_DIR/run.lock (holding this process's pid) for the life of
    the process: two trainings writing one run directory would interleave progress.jsonl and
    overwrite each other's checkpoints. Returns the open lock file (keep it alive)."""
    import fcntl

    run_dir.mkdir(parents=True, exist_ok=True)
    f = open(run_dir / LOCK_FILE, "a+")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.seek(0)
        holder = f.read().strip() or "?"
        f.close()
        raise UsageError(f"{run_dir}: another run.py (pid {holder}) is training in this run directory; "
                         f"stop it first (kill -TERM {holder} saves a checkpoint)") from None
    f.seek(0)
    f.truncate()
    f.write(f"{os.getpid()}\n")
    f.flush()
    return f


def train(args) -> int:
    cfg = _build_cfg(args)
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    if args.distributed and "WORLD_SIZE" not in os.environ:
        raise UsageError("--distributed: WORLD_SIZE/RANK not set; launch with torchrun --nproc_per_node P python/train/run.py --distributed")
    if not args.distributed and world > 1:
        raise UsageError("WORLD_SIZE > 1 but --distributed not given")
    if args.reset_discriminators and args.resume is None:
        raise UsageError("--reset-discriminators: only with --resume (a fresh run's discriminators are new anyway)")
    if world > 1 and args.out is None and args.resume is None:
        raise UsageError("--out DIR is required with --distributed (every rank must use the same run directory)")

    import torch

    from sdamp.amp.glue import build_env, export_run, seed_everything, set_action_std
    from sdamp.amp.runner import CONFIG_CHANGES, WITHOUT_DISCRIMINATORS, AmpRunner
    from sdamp.config.train_cfg import to_dict, to_rsl_rl_dict

    device = cfg.runner.device
    if device.startswith("cuda"):
        if not torch.cuda.is_available():
            raise UsageError(f"--device {device}: CUDA is not available")
        device = f"cuda:{local_rank}" if world > 1 or device == "cuda" else device
    torch.set_num_threads(max(1, cfg.runner.torch_threads))
    seed_everything(cfg.runner.seed + rank)

    if args.resume is not None:
        if world > 1 and not (args.resume / "checkpoints").is_dir():
            raise UsageError(f"--resume {args.resume}: a policy folder resumes single-process only; "
                             "resume it once without --distributed, then resume that run dir")
        policy_folder = not (args.resume / "checkpoints").is_dir()
        run_dir, ckpt = _resume_source(args)
        lock = _lock_run_dir(run_dir) if rank == 0 else None  # noqa: F841 (held until the process exits)
        if not policy_folder:  # read only under the lock: no training is writing it now
            _check_resumable(run_dir, ckpt, chosen=args.checkpoint is not None)
        old_env_overrides = json.loads((run_dir / "train_cfg.json").read_text()).get("env", {})
        old_layout, new_layout = _layouts(old_env_overrides, cfg.env)
        if not policy_folder and old_layout != new_layout:
            raise UsageError("--set changes the observation; that needs a fresh run dir: resume a policy folder "
                             "(tools/ship_policy.py makes one) with --out NEW_RUN_DIR")
        if rank == 0:  # the --set values persist in train_cfg.json: say which ones this run trains with
            print(_env_overrides_line(cfg.env, args.parsed_overrides), flush=True)
        old_amp = json.loads((run_dir / "train_cfg.json").read_text()).get("amp", {})
        _check_discriminator_change(old_amp, to_dict(cfg)["amp"], args.reset_discriminators)
        if rank == 0 and (args.parsed_overrides or args.reset_discriminators):
            (run_dir / "train_cfg.json").write_text(json.dumps(to_dict(cfg), indent=2))
            change = {"from_checkpoint": ckpt.name, "set": args.parsed_overrides}
            if args.reset_discriminators:
                change["reset_discriminators"] = True
            change["utc"] = datetime.datetime.now(datetime.timezone.utc).isoformat()
            with open(run_dir / CONFIG_CHANGES, "a") as f:
                f.write(json.dumps(change) + "\n")
    else:
        stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y%m%d_%H%M%S")
        run_dir = args.out if args.out is not None else Path("runs") / f"{stamp}_{cfg.preset}"
        ckpt = None
        lock = _lock_run_dir(run_dir) if rank == 0 else None  # noqa: F841
        if rank == 0:
            if (run_dir / "checkpoints").is_dir() and any((run_dir / "checkpoints").iterdir()):
                raise UsageError(f"--out: {run_dir} already has checkpoints; use --resume {run_dir} or another --out")
            run_dir.mkdir(parents=True, exist_ok=True)
            (run_dir / "train_cfg.json").write_text(json.dumps(to_dict(cfg), indent=2))

    env, amp_interface, env_cfg = build_env(cfg, rank=rank, device=device)
    if rank == 0 and (args.resume is None or args.parsed_overrides):  # the env as built, after any --set
        (run_dir / "env_cfg.json").write_text(json.dumps(env_cfg.to_dict(), indent=2, default=str))
        if hasattr(env, "bundle_info"):
            (run_dir / "env_bundle_info.json").write_text(json.dumps(env.bundle_info(), indent=1))
    runner = AmpRunner(env, to_rsl_rl_dict(cfg), amp_interface, log_dir=run_dir, device=device)
    if ckpt is not None:
        ckpt = _widen_if_needed(ckpt, old_layout, new_layout, rank)
        runner.load(ckpt, load_cfg=WITHOUT_DISCRIMINATORS if args.reset_discriminators else None)
        if "ppo.learning_rate" in args.parsed_overrides:  # a --set rate wins over the checkpoint's
            runner.alg.learning_rate = float(cfg.ppo.learning_rate)
            for group in runner.alg.optimizer.param_groups:
                group["lr"] = runner.alg.learning_rate
        if "policy.init_noise_std" in args.parsed_overrides:  # a --set action std replaces the checkpoint's
            set_action_std(runner.alg.actor, float(cfg.policy.init_noise_std))
        if args.reset_discriminators:
            runner.alg.reset_discriminators()
            if rank == 0:
                print("discriminators reset: D_rec and D_loco start afresh, replay buffers empty", flush=True)
        old_scale = float(old_amp.get("task_reward_scale", 1.0))
        if float(cfg.amp.task_reward_scale) != old_scale:
            ratio = float(cfg.amp.task_reward_scale) / old_scale
            scale_critic_output(runner.alg.critic, ratio)
            if rank == 0:
                print(f"amp.task_reward_scale {old_scale} -> {cfg.amp.task_reward_scale}: the critic's output layer is "
                      f"scaled by {ratio:.6g} so its values stay on the return's new footing", flush=True)
        if rank == 0:
            print(f"resumed {ckpt} at iteration {runner.current_learning_iteration}", flush=True)

    received: list[int] = []

    def on_signal(signum, frame):
        if received:
            raise KeyboardInterrupt
        received.append(signum)
        runner.stop_requested = True
        if rank == 0:
            print(f"\n{signal.Signals(signum).name}: finishing this iteration, then saving a checkpoint "
                  "(send again to abort without saving)", flush=True)

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    remaining = cfg.runner.max_iterations - runner.current_learning_iteration
    if rank == 0:
        print(f"run dir {run_dir} | preset {cfg.preset} | {cfg.runner.num_envs} robots x {world} processes | "
              f"{remaining} iterations to go", flush=True)
    if remaining > 0:
        runner.learn(remaining)
    if hasattr(env, "close"):
        env.close()
    status = 0
    if runner.stop_requested:
        status = 128 + received[0] if received else 130
    elif rank == 0 and cfg.runner.export_at_end and not args.no_export:
        out = export_run(run_dir, run_dir / "bundle")
        print(f"exported {out}", flush=True)
    if world > 1:
        torch.distributed.destroy_process_group()
    _release_run_dir(lock, run_dir)
    return status


def _release_run_dir(lock, run_dir: Path) -> None:
    """On a clean exit (the end, or a stop that saved its checkpoint): remove RUN_DIR/run.lock and
    release it. A crash leaves the file, whose lock the kernel releases with the process."""
    if lock is None:
        return
    try:
        (run_dir / LOCK_FILE).unlink()
    except FileNotFoundError:
        pass
    lock.close()


def export(args) -> int:
    if not args.run_dir.is_dir():
        raise UsageError(f"RUN_DIR: {args.run_dir} is not a directory")
    import torch

    from sdamp.amp.glue import export_run

    if args.checkpoint is not None and not args.checkpoint.is_file():
        raise UsageError(f"--checkpoint: {args.checkpoint} is not a file")
    torch.set_num_threads(1)
    try:
        out = export_run(args.run_dir, args.out if args.out is not None else args.run_dir / "bundle", ckpt=args.checkpoint)
    except ValueError as e:
        raise UsageError(str(e)) from None
    print(f"exported {out}", flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        if argv and argv[0] == "export":
            return export(export_parser().parse_args(argv[1:]))
        return train(train_parser().parse_args(argv))
    except UsageError as e:
        print(f"run.py: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except FileNotFoundError as e:
        print(f"run.py: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("run.py: interrupted before a checkpoint could be saved", file=sys.stderr)
        return 130


if __name__ == "__main__":
    from sdamp.config.openmp import set_openmp_env

    set_openmp_env()
    sys.exit(main())
