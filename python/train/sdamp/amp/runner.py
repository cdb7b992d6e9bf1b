"""Training loop around ``AmpPPO``: progress lines, TensorBoard, atomic checkpoints, exact resume,
signal-safe stop, and multi-process training (gloo on CPU, NCCL on GPU).

Subclasses rsl-rl-lib 5.5.1's ``OnPolicyRunner``; replaces its ``learn`` (own progress line and
checkpoint policy), ``save``/``load`` (RNG, replay, env state) and ``_configure_multi_gpu``
(the stock one only does NCCL on CUDA).
"""

from __future__ import annotations

import json
import lzma
import math
import os
import random
import re
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np
import torch
import torch.distributed as dist

from rsl_rl.runners import OnPolicyRunner
from rsl_rl.utils import check_nan

from sdamp.amp.amp_ppo import AmpPPO
from sdamp.amp.interface import AmpInterface

CHECKPOINT_DIR = "checkpoints"
RECIPE_FILES = ("train_cfg.json", "env_cfg.json", "env_bundle_info.json")
"""What a run directory and a shipped policy folder share besides checkpoints and history: the
train config (with its env overrides), the env as built, and the env facts the bundle is made of."""
CONFIG_CHANGES = "config_changes.jsonl"
SHIPPED_PROGRESS = "progress.jsonl.xz"
"""A shipped policy folder's training history: the run's progress.jsonl up to the shipped
iteration, xz-compressed (lzma preset 9, deterministic bytes). Decision: xz, not gzip, because a
tracked file may have at most 8 MB and xz keeps a progress record in about 360 bytes where gzip -9
needs about 490 (policies/g1_unified/training_log.md)."""


def write_shipped_progress(path: Path, text: str) -> None:
    """Writes ``text`` (progress.jsonl lines) to ``path`` as ``SHIPPED_PROGRESS`` does."""
    path.write_bytes(lzma.compress(text.encode(), preset=9))


def read_shipped_progress(path: Path) -> str:
    """The progress.jsonl text of a ``SHIPPED_PROGRESS`` file."""
    return lzma.decompress(path.read_bytes()).decode()


_CKPT_RE = re.compile(r"^model_(\d+)\.pt$")
_SLIM_RE = re.compile(r"^slim_(\d+)\.pt$")


def rng_state() -> dict:
    """Global RNG states of python, numpy and torch (CPU and CUDA if present)."""
    state = {"python": random.getstate(), "numpy": np.random.get_state(), "torch": torch.get_rng_state()}
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict) -> None:
    """Inverse of ``rng_state``."""
    random.setstate(state["python"])
    np.random.set_state(state["numpy"])
    torch.set_rng_state(state["torch"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def atomic_torch_save(obj, path: Path) -> None:
    """torch.save to ``path`` via a temp file in the same folder, fsync'd, then a rename and an
    fsync of the folder: never a torn file, and the rename never reaches the disk before the
    bytes do (a power cut leaves the old checkpoint or the new one)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.{os.getpid()}")
    with open(tmp, "wb") as f:
        torch.save(obj, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


# The progress line's width (format_line): fits a 120-column terminal.
LINE_COLUMNS = 120
CAPPED_NOTICE_ROUNDS = 50
"""Every this many update rounds in a row in which the accuracy cap skipped every step of a
discriminator, the runner prints a notice naming it (``AmpRunner.capped_notices``)."""


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be read: the message is one line naming the file."""


# What torch.load(weights_only=True) must additionally accept in our checkpoints: the numpy RNG
# state (an array and its dtype). Nothing that runs code: no pickled classes or functions.
_NUMPY_SAFE_GLOBALS = [np.ndarray, np.dtype, np.dtypes.UInt32DType, np.dtypes.Float64DType, np.dtypes.Int64DType]
try:
    from numpy._core.multiarray import _reconstruct as _np_reconstruct
except ImportError:  # numpy 1
    from numpy.core.multiarray import _reconstruct as _np_reconstruct
_NUMPY_SAFE_GLOBALS.append(_np_reconstruct)


def load_checkpoint(path: str | Path, map_location: str | None = "cpu", *, require_iter: bool = True) -> dict:
    """Reads a checkpoint with ``torch.load(weights_only=True)``: tensors, containers, numbers,
    strings and the numpy RNG state only, so a checkpoint (a shipped one included) cannot run
    code when it is loaded. Raises CheckpointError naming the file for a truncated, corrupt or
    foreign file (``require_iter``: it must be a training checkpoint with an ``iter``)."""
    path = Path(path)
    try:
        with torch.serialization.safe_globals(_NUMPY_SAFE_GLOBALS):
            loaded = torch.load(path, weights_only=True, map_location=map_location)
    except FileNotFoundError:
        raise CheckpointError(f"{path}: no such checkpoint") from None
    except Exception as e:  # torch, pickle and zipfile raise many types for a bad file
        reason = (str(e).strip().splitlines() or [type(e).__name__])[0]
        raise CheckpointError(f"{path}: not a readable checkpoint ({type(e).__name__}: {reason[:200]})") from None
    if require_iter and not (isinstance(loaded, dict) and "iter" in loaded):
        raise CheckpointError(f"{path}: not a training checkpoint (no 'iter')")
    return loaded


def _checkpoints(run_dir: Path) -> list[tuple[int, int, Path]]:
    """(iterations, preference, path) of a run dir's checkpoints (a full one prefers over a slim one)."""
    ckpt_dir = Path(run_dir) / CHECKPOINT_DIR
    found = []
    if ckpt_dir.is_dir():
        for p in ckpt_dir.iterdir():
            for preference, pattern in ((1, _CKPT_RE), (0, _SLIM_RE)):
                m = pattern.match(p.name)
                if m:
                    found.append((int(m.group(1)), preference, p))
    return sorted(found)


def latest_checkpoint(run_dir: Path) -> Path:
    """Newest checkpoint of a run dir: ``checkpoints/model_<iterations>.pt`` (full), or a
    ``slim_<iterations>.pt`` when it is newer (a full one wins a tie); a clear error if none."""
    found = _checkpoints(run_dir)
    if not found:
        raise FileNotFoundError(f"no checkpoint model_<N>.pt or slim_<N>.pt in {Path(run_dir) / CHECKPOINT_DIR}")
    return found[-1][2]


def newest_intact_checkpoint(run_dir: Path, older_than: Path | None = None) -> Path | None:
    """The newest checkpoint of a run dir that ``load_checkpoint`` reads, optionally only those
    before ``older_than`` in latest_checkpoint's order; None if there is none."""
    found = [f[2] for f in _checkpoints(run_dir)]
    if older_than is not None and Path(older_than) in found:
        found = found[:found.index(Path(older_than))]
    for p in reversed(found):
        try:
            load_checkpoint(p)
            return p
        except CheckpointError:
            continue
    return None


def read_recipe(run_dir: Path) -> dict[str, str]:
    """The text of each ``RECIPE_FILES`` file of ``run_dir`` that exists (what a checkpoint carries)."""
    return {name: (Path(run_dir) / name).read_text() for name in RECIPE_FILES if (Path(run_dir) / name).is_file()}


def change_iteration(change: dict) -> int:
    """The iteration after which a ``config_changes.jsonl`` record took effect: the number in its
    checkpoint's name (``model_<N>.pt`` or ``slim_<N>.pt``)."""
    return int(change["from_checkpoint"].split("_")[1].split(".")[0])


def checkpoint_recipe(run_dir: Path, loaded: dict, ckpt: Path) -> dict[str, str]:
    """The recipe a checkpoint was trained with: the copy it carries (``AmpRunner.save`` stores
    one), else the run dir's files, but only when no ``--set`` change came after it.

    Decision: the run dir's recipe files describe the run's latest config. A checkpoint exported
    after a later change (a new clock period, say) would otherwise get a bundle the policy was
    never trained with: the controller would feed it a different observation, silently. Old
    checkpoints carry no copy; for those a later change is an error that names it."""
    if "recipe" in loaded:
        return dict(loaded["recipe"])
    path = Path(run_dir) / CONFIG_CHANGES
    if path.is_file():
        it = int(loaded["iter"])
        for line in path.read_text().splitlines():
            change = json.loads(line)
            if change_iteration(change) >= it:
                raise ValueError(
                    f"{ckpt}: iteration {it} carries no recipe, and {path} records a change after it "
                    f"(from {change['from_checkpoint']}: {json.dumps(change['set'])}); the run dir's "
                    f"{', '.join(RECIPE_FILES)} describe the later config. Export it from a folder that "
                    f"holds the recipe it was trained with (a policy folder shipped at that iteration)")
    return read_recipe(run_dir)


def slim_state(full: dict) -> dict:
    """The slim checkpoint of a full one: module weights and normalizers (actor, critic, both
    discriminators), counters, RNG and env state; no optimizer moments, no replay buffers."""
    amp = full["amp_state_dict"]
    keep = ("actor_state_dict", "critic_state_dict", "rng", "env_state", "iter", "total_steps",
            "total_time_s", "world_size", "train_cfg", "infos", "recipe")
    out = {k: full[k] for k in keep if k in full}
    out["amp_state_dict"] = {"disc": amp["disc"], "generator": amp["generator"], "num_amp_updates": amp["num_amp_updates"]}
    out["learning_rate"] = float(full["optimizer_state_dict"]["param_groups"][0]["lr"])
    out["slim"] = True
    return out


WITHOUT_DISCRIMINATORS = {"actor": True, "critic": True, "optimizer": True, "iteration": True, "rnd": True,
                          "discriminators": False}
"""``AmpRunner.load``'s ``load_cfg`` for a resume with fresh discriminators (``run.py
--reset-discriminators``): everything but the discriminators' weights and optimizers, whose shape
may differ (``amp.loco_condition`` changes D_loco's input width)."""


def rank_sidecar(path: Path, rank: int) -> Path:
    """Per-rank part of a checkpoint (replay buffers, RNG, env state) of rank > 0."""
    return Path(path).with_name(Path(path).stem + f".rank{rank}.pt")


class AmpRunner(OnPolicyRunner):
    """On-policy runner for ``AmpPPO``.

    Args:
        env: an rsl-rl ``VecEnv`` with ``policy``, ``critic`` and the AMP feature group.
        train_cfg: rsl-rl train cfg dict (``sdamp.config.train_cfg.to_rsl_rl_dict``).
        amp_interface: what the algorithm reads from the env (``sdamp.amp.interface``).
        log_dir: run directory (TensorBoard events and checkpoints); None = no files.
        device: torch device of the learner.
        printer: where the one-line-per-iteration progress goes.
    """

    alg: AmpPPO

    def __init__(self, env, train_cfg: dict, amp_interface: AmpInterface, log_dir: str | Path | None = None,
                 device: str = "cpu", printer: Callable[[str], None] | None = None) -> None:
        self.env = env
        self.cfg = train_cfg
        self.device = device
        self._configure_multi_gpu()
        obs = self.env.get_observations()
        self.alg = AmpPPO.construct_algorithm(obs, self.env, self.cfg, self.device, amp_interface)
        self.log_dir = Path(log_dir) if log_dir is not None else None
        self.writer = None
        self.printer = printer or (lambda s: print(s, flush=True))
        self.current_learning_iteration = 0
        self.stop_requested = False
        self.total_steps = 0
        self.total_time_s = 0.0
        self.history: list[dict] = []

    def _configure_multi_gpu(self) -> None:
        """WORLD_SIZE/RANK/LOCAL_RANK from torchrun; gloo for CPU learners, NCCL for CUDA ones."""
        self.gpu_world_size = int(os.getenv("WORLD_SIZE", "1"))
        self.is_distributed = self.gpu_world_size > 1
        self.gpu_local_rank = int(os.getenv("LOCAL_RANK", "0"))
        self.gpu_global_rank = int(os.getenv("RANK", "0"))
        if not self.is_distributed:
            self.gpu_global_rank = 0
            self.cfg["multi_gpu"] = None
            return
        self.cfg["multi_gpu"] = {"global_rank": self.gpu_global_rank, "local_rank": self.gpu_local_rank,
                                 "world_size": self.gpu_world_size}
        if not dist.is_initialized():
            backend = "nccl" if str(self.device).startswith("cuda") else "gloo"
            if backend == "nccl":
                torch.cuda.set_device(self.gpu_local_rank)
            dist.init_process_group(backend=backend, rank=self.gpu_global_rank, world_size=self.gpu_world_size)

    @property
    def is_main(self) -> bool:
        return self.gpu_global_rank == 0

    def _any_rank(self, flag: bool) -> bool:
        if not self.is_distributed:
            return flag
        t = torch.tensor([1.0 if flag else 0.0], device=self.device)
        dist.all_reduce(t)
        return bool(t.item() > 0)

    def learn(self, num_learning_iterations: int, init_at_random_ep_len: bool = False) -> None:
        """Run ``num_learning_iterations`` iterations (or stop early on a signal), checkpointing
        every ``save_interval`` iterations and at the end. ``init_at_random_ep_len`` spreads the
        robots' episode clocks over [0, max_episode_length) as rsl-rl's runner does."""
        if init_at_random_ep_len:
            self.env.episode_length_buf = torch.randint_like(self.env.episode_length_buf, high=int(self.env.max_episode_length))
        obs = self.env.get_observations().to(self.device)
        self.alg.train_mode()
        if self.is_distributed:
            self.alg.broadcast_parameters()
        if self.log_dir is not None and self.is_main and self.writer is None:
            from torch.utils.tensorboard import SummaryWriter
            self.writer = SummaryWriter(log_dir=str(self.log_dir), flush_secs=10)
        start_it = self.current_learning_iteration
        total_it = start_it + num_learning_iterations
        bar = None
        if self.is_main and sys.stdout.isatty():
            from tqdm import tqdm
            bar = tqdm(total=num_learning_iterations, unit="it", dynamic_ncols=True, leave=False)
        world = self.gpu_world_size
        n_steps = self.cfg["num_steps_per_env"]
        segment_s = 0.0  # wall time of this call's iterations: the ETA's rate (a resume may run at another speed)
        for it in range(start_it, total_it):
            t0 = time.time()
            task_sum = torch.zeros((), device=self.device)
            log_sums: dict[str, float] = {}
            log_counts: dict[str, int] = {}
            with torch.inference_mode():
                for _ in range(n_steps):
                    actions = self.alg.act(obs)
                    obs, rewards, dones, extras = self.env.step(actions.to(self.env.device))
                    if self.cfg.get("check_for_nan", True):
                        check_nan(obs, rewards, dones)
                    obs, rewards, dones = obs.to(self.device), rewards.to(self.device), dones.to(self.device)
                    self.alg.process_env_step(obs, rewards, dones, extras)
                    task_sum += rewards.mean()
                    for k, v in extras.get("log", {}).items():
                        val = float(v.float().mean()) if isinstance(v, torch.Tensor) else float(v)
                        if math.isfinite(val):
                            log_sums[k] = log_sums.get(k, 0.0) + val
                            log_counts[k] = log_counts.get(k, 0) + 1
                collect_s = time.time() - t0
                t1 = time.time()
                self.alg.compute_returns(obs)
            stats = self.alg.rollout_stats()
            loss = self.alg.update()
            learn_s = time.time() - t1
            self.current_learning_iteration = it + 1
            steps = n_steps * self.env.num_envs * world
            self.total_steps += steps
            self.total_time_s += collect_s + learn_s
            segment_s += collect_s + learn_s
            record = {
                "iteration": it + 1,
                "total_steps": self.total_steps,
                "wall_s": self.total_time_s,
                "steps_per_s": steps / max(collect_s + learn_s, 1e-9),
                "collect_steps_per_s": steps / max(collect_s, 1e-9),
                "task_reward": float(task_sum) / n_steps,
                "task_reward_scaled": self.alg.task_scale * float(task_sum) / n_steps,
                **stats,
                **{f"loss/{k}": v for k, v in loss.items()},
                **{f"env/{k}": log_sums[k] / log_counts[k] for k in log_sums},
                "eta_s": segment_s / (it + 1 - start_it) * (total_it - it - 1),
                "learning_rate": self.alg.learning_rate,
                "action_std": self.alg.get_policy().output_std.mean().item(),
            }
            # The style reward's share of the per-step reward as it enters the return.
            record["style_share"] = stats["style_reward_scaled"] / (record["task_reward_scaled"] + stats["style_reward_scaled"]) \
                if record["task_reward_scaled"] + stats["style_reward_scaled"] != 0.0 else float("nan")
            self.history.append(record)
            if self.is_main:
                line = self.format_line(record, total_it)
                if bar is not None:
                    bar.update(1)
                    bar.write(line)
                else:
                    self.printer(line)
                for notice in self.capped_notices(record):
                    (bar.write if bar is not None else self.printer)(notice)
                if self.log_dir is not None:
                    with open(self.log_dir / "progress.jsonl", "a") as f:
                        f.write(json.dumps(record) + "\n")
                if self.writer is not None:
                    for k, v in record.items():
                        if k != "iteration":
                            self.writer.add_scalar(k, v, it + 1)
            stop = self._any_rank(self.stop_requested)
            if self.log_dir is not None and (stop or (it + 1) % self.cfg["save_interval"] == 0 or it + 1 == total_it):
                self.save(self.checkpoint_path(it + 1))
            if stop:
                if self.is_main:
                    self.printer(f"stop requested: saved {self.checkpoint_path(it + 1)}")
                break
        if bar is not None:
            bar.close()
        if self.writer is not None:
            self.writer.flush()

    @staticmethod
    def format_line(r: dict, total_it: int) -> str:
        """One progress line of at most LINE_COLUMNS characters: iteration and ETA (``eta_s``: the
        mean wall time of this call's iterations so far, times the iterations left), env steps/s, task and style
        reward, the two discriminators' accuracies on expert / policy samples, the recovery
        branch's share of the gate, the normal-mode tracking error and, when it fits, the fallen
        share. Every reward term, loss and diagnostic is in progress.jsonl and TensorBoard."""
        def acc(key: str) -> str:
            if r.get(f"loss/{key}/trained", 0.0) == 0.0 or f"loss/{key}/acc_expert" not in r:
                return "-/-"
            return f"{r[f'loss/{key}/acc_expert']:.2f}/{r[f'loss/{key}/acc_policy']:.2f}".replace("0.", ".")

        def hms(s: float) -> str:
            s = int(round(max(s, 0.0)))
            return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"

        it = r["iteration"]
        eta = r["eta_s"] if "eta_s" in r else r["wall_s"] / max(it, 1) * max(total_it - it, 0)
        parts = [f"it {it}/{total_it} ETA {hms(eta)}", f"{r['steps_per_s']:.0f} steps/s",
                 f"task {r['task_reward']:+.3f} style {r['style_reward']:.3f}",
                 f"D loco {acc('loco')} rec {acc('rec')}", f"rec {100 * r['gate_rec_fraction']:.0f}%"]
        if "env/Env/track_err_xy_normal" in r:
            parts.append(f"trk {r['env/Env/track_err_xy_normal']:.3f}")
        line = " | ".join(parts)
        if "env/Env/fallen_frac" in r:
            more = f" | fallen {100 * r['env/Env/fallen_frac']:.0f}%"
            if len(line) + len(more) <= LINE_COLUMNS:
                line += more
        return line[:LINE_COLUMNS]

    def capped_notices(self, r: dict) -> list[str]:
        """A notice per discriminator whose every step the accuracy cap has skipped for a multiple
        of CAPPED_NOTICE_ROUNDS update rounds in a row: it is not learning, so its style reward is a
        fixed function of the transition, and its accuracy is whatever the policy's motion gives."""
        out = []
        for key in ("rec", "loco"):
            n = int(r.get(f"loss/{key}/capped_rounds", 0))
            if n > 0 and n % CAPPED_NOTICE_ROUNDS == 0:
                out.append(f"notice: D_{key}: the accuracy cap ({self.alg.disc_max_policy_accuracy}) skipped every step of "
                           f"the last {n} discriminator updates (policy accuracy {r[f'loss/{key}/acc_policy']:.3f}): "
                           "it is not learning; its reward is a fixed function of the transition")
        return out

    def checkpoint_path(self, iterations: int) -> Path:
        return self.log_dir / CHECKPOINT_DIR / f"model_{iterations}.pt"

    def _rank_state(self) -> dict:
        amp = self.alg.save()["amp_state_dict"]
        state = {"replay": amp["replay"], "generator": amp["generator"], "rng": rng_state()}
        if hasattr(self.env, "state_dict"):
            state["env_state"] = self.env.state_dict()
        return state

    def save(self, path: str | Path, infos: dict | None = None) -> None:
        """Atomic checkpoint: rank 0 writes everything; ranks > 0 write their replay/RNG/env sidecar."""
        path = Path(path)
        if self.is_main:
            saved = self.alg.save()
            saved.update(self._rank_state())
            saved["iter"] = self.current_learning_iteration
            saved["total_steps"] = self.total_steps
            saved["total_time_s"] = self.total_time_s
            saved["world_size"] = self.gpu_world_size
            saved["train_cfg"] = {k: v for k, v in self.cfg.items() if k != "multi_gpu"}
            saved["infos"] = infos
            if self.log_dir is not None:  # the recipe it was trained with (checkpoint_recipe)
                saved["recipe"] = read_recipe(self.log_dir)
            atomic_torch_save(saved, path)
            if self.cfg.get("slim_checkpoints", False):
                atomic_torch_save(slim_state(saved), path.with_name(f"slim_{self.current_learning_iteration}.pt"))
        else:
            atomic_torch_save(self._rank_state(), rank_sidecar(path, self.gpu_global_rank))
        if self.is_distributed:
            dist.barrier()
        self._prune_checkpoints(path.parent)

    def _prune_checkpoints(self, ckpt_dir: Path) -> None:
        """Delete this rank's checkpoint files older than its newest ``keep_checkpoints``."""
        keep = int(self.cfg.get("keep_checkpoints", 0) or 0)
        if keep <= 0 or not ckpt_dir.is_dir():
            return
        patterns = (_CKPT_RE, _SLIM_RE) if self.is_main else (re.compile(rf"^model_(\d+)\.rank{self.gpu_global_rank}\.pt$"),)
        for pattern in patterns:
            mine = sorted((int(m.group(1)), p) for p in ckpt_dir.iterdir() if (m := pattern.match(p.name)))
            for _, p in mine[:-keep]:
                p.unlink(missing_ok=True)

    def load(self, path: str | Path, load_cfg: dict | None = None, strict: bool = True,
             map_location: str | None = None) -> dict:
        """Restore models, optimizers, normalizers, replay, RNG, env state and counters.

        A slim checkpoint (``slim_state``) restores weights, normalizers, counters, RNG and env
        state; Adam starts afresh at the saved learning rate and the replay buffers start empty."""
        path = Path(path)
        # CPU first: RNG/generator states must stay CPU tensors; modules and optimizers copy to their device.
        loaded = load_checkpoint(path, map_location or "cpu")
        slim = bool(loaded.get("slim"))
        if slim:
            self.alg.load_slim(loaded, strict, load_cfg)
            if self.is_main:
                self.printer(f"{path.name} is a slim checkpoint: optimizers restart at lr "
                             f"{loaded['learning_rate']:.3g}, replay buffers start empty (not an exact resume)")
        else:
            self.alg.load(loaded, load_cfg, strict)
        rank_state = loaded
        side = rank_sidecar(path, self.gpu_global_rank)
        if self.gpu_global_rank > 0 and side.exists():
            rank_state = load_checkpoint(side, map_location or "cpu", require_iter=False)
        if not slim:
            self.alg.load_rank_state(rank_state)
        if "env_state" in rank_state and hasattr(self.env, "load_state_dict"):
            self.env.load_state_dict(rank_state["env_state"])
        if self.gpu_global_rank == 0 or side.exists():
            set_rng_state(rank_state["rng"])
        self.current_learning_iteration = int(loaded["iter"])
        self.total_steps = int(loaded.get("total_steps", 0))
        self.total_time_s = float(loaded.get("total_time_s", 0.0))
        progress = self.log_dir / "progress.jsonl" if self.log_dir is not None else None
        if self.is_main and progress is not None and progress.is_file():
            # Iterations after the checkpoint (a crash between checkpoints) are redone: drop their records.
            keep = [ln for ln in progress.read_text().splitlines()
                    if ln.strip() and json.loads(ln)["iteration"] <= self.current_learning_iteration]
            progress.write_text("".join(ln + "\n" for ln in keep))
        return loaded.get("infos") or {}
