"""Distil a clock-trained policy into a clock-free student by DAgger in the teacher's own env.

The teacher (a policy folder: train_cfg.json + checkpoint.pt, e.g. policies/g1_unified) sees its
own observation, gait clock included; the student (the ``paper`` preset's actor: 512-256-128 ELU
on the 384-d observation) sees the same observation with every ``h<k>/gait_phase`` segment
removed, taken by segment name (``sdamp.envs.g1_env.obs_layout``), so its columns are exactly the
``paper`` env's layout (``student_columns`` asserts it).

DAgger (Ross et al. 2011), per round:
    round 0: the teacher acts; round k >= 1: each robot's action each step is the teacher's with
    probability beta_k = beta * beta_decay^(k-1), else the student's (the mixture policy);
    a ``noise_fraction`` share of the robots adds the actor's own Gaussian noise (the std PPO
    will sample with), the others act with the mean;
    every visited state is labelled with the teacher's mean action and appended to a ring buffer
    of ``dataset_size`` samples; from round 1 the label's clock is aligned to the student's gait
    (``clock_labels`` aligned, the default; ``Distiller.aligned_teacher``): the env's clock runs on
    whatever the robot does, and once a student's steps drift off it, the env-clock label asks for
    the step the clock wants, which the student cannot see: its actions become the clock-average
    of the teacher's and it falls (docs/distill.md, measured);
    loss = mean over the batch and the 29 joints of (mu_student(o_s) - mu_teacher(o_t))^2, Adam on
    the student's MLP only: its observation normalizer stays at the teacher's statistics of the
    kept columns and its action std at the teacher's.
The reported MSE of a round is the student's, before that round's update, on the states the
round just visited (fresh data).

The output is a policy folder ``run.py --resume FOLDER --out NEW --reset-discriminators`` continues
under the ``paper`` recipe (``write_student_folder``): train_cfg.json = ``to_dict(paper())``,
env_cfg.json and env_bundle_info.json as run.py writes them for that env, a slim checkpoint
(``sdamp.amp.runner.slim_state``'s fields, iteration 0) and distill.json. The critic is the
teacher's, narrowed (``sdamp.amp.widen.narrow_model``: the clock columns dropped, which is the
teacher's critic with the clock at its normalizer mean) and its output scaled by the ratio of the
task reward scales (the rule of ``run.py``'s ``scale_critic_output``); the discriminators are
fresh ones of the ``paper`` preset (its objective differs from the teacher's).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import torch
from tensordict import TensorDict

from sdamp.export.bundle import CLOCK_TERM  # the clock term's name, one source

SCHEMA_VERSION = 1
DISTILL_FILE = "distill.json"


@dataclass
class DistillCfg:
    """One distillation: budget, env size, DAgger schedule, dataset and regression."""

    total_steps: int = 1_500_000
    """Env steps (robots x policy steps) of the whole distillation."""
    num_envs: int = 64
    threads: int = 1
    seed: int = 1
    round_steps: int = 100
    """Policy steps per robot per DAgger round (2 s at 50 Hz)."""
    beta: float = 0.5
    """The teacher's share of the actions in round 1 (round 0: all of them)."""
    beta_decay: float = 0.5
    """beta_k = beta * beta_decay^(k-1) for round k >= 1 (0.5: below 1 % from round 7)."""
    noise_fraction: float = 0.5
    """Share of the robots that act with the actor's Gaussian noise (the teacher's std); the rest
    act with the mean action."""
    dataset_size: int = 200_000
    batch_size: int = 1024
    epochs_per_round: float = 8.0
    """Gradient steps per round = epochs_per_round * (samples of the round) / batch_size, each on
    a batch drawn uniformly from the whole ring buffer."""
    learning_rate: float = 3e-4
    clock_labels: str = "aligned"
    """``env``: the teacher labels with the env's clock, as it sees it. ``aligned``: with the clock
    shifted per robot to the phase offset (of ``clock_search`` candidates around the robot's last
    one, reset to 0 with its episode) whose teacher action is nearest the student's, so a label
    follows the student's own gait instead of the env clock (``Distiller.aligned_teacher``)."""
    clock_search: int = 2
    """``aligned``: candidate offsets are the last one + j * 360 / 32 deg, |j| <= clock_search."""
    init: str = "narrow"
    """``narrow``: the student's weights start as the teacher's actor narrowed (the clock at its
    normalizer mean); ``fresh``: rsl-rl's initialization. The normalizer and std are the teacher's
    in both."""

    def check(self) -> "DistillCfg":
        """ValueError naming the first bad field."""
        ints = ("total_steps", "num_envs", "threads", "round_steps", "dataset_size", "batch_size")
        for name in ints:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{name}: {v!r} must be an integer >= 1")
        if self.total_steps < self.num_envs:
            raise ValueError(f"total_steps: {self.total_steps} is less than one step of {self.num_envs} robots")
        for name in ("beta", "beta_decay", "noise_fraction"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0.0 <= v <= 1.0):
                raise ValueError(f"{name}: {v!r} must be in [0, 1]")
        for name in ("epochs_per_round", "learning_rate"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: {v!r} must be a number > 0")
        if self.clock_labels not in ("env", "aligned"):
            raise ValueError(f"clock_labels: {self.clock_labels!r} must be 'env' or 'aligned'")
        if isinstance(self.clock_search, bool) or not isinstance(self.clock_search, int) or self.clock_search < 0:
            raise ValueError(f"clock_search: {self.clock_search!r} must be an integer >= 0")
        if self.init not in ("narrow", "fresh"):
            raise ValueError(f"init: {self.init!r} must be 'narrow' or 'fresh'")
        from sdamp.robot.seeds import check_training_seed

        check_training_seed(self.seed, "seed")
        return self

    @property
    def num_rounds(self) -> int:
        return math.ceil(self.total_steps / (self.num_envs * self.round_steps))

    def beta_of_round(self, k: int) -> float:
        """The teacher's share of the actions in round ``k``."""
        return 1.0 if k == 0 else float(self.beta) * float(self.beta_decay) ** (k - 1)


@dataclass
class Teacher:
    """A loaded teacher: its folder, checkpoint path and dict, train config, env config and actor."""

    folder: Path
    ckpt: Path
    loaded: dict
    train_cfg: object
    env_cfg: object
    actor: torch.nn.Module


def load_teacher(folder: Path) -> Teacher:
    """The teacher of a policy folder (train_cfg.json + checkpoint.pt) or a run dir (its newest
    checkpoint), with the recipe the checkpoint carries. FileNotFoundError / ValueError naming
    the file otherwise."""
    from sdamp.amp.glue import actor_from_checkpoint, apply_env_overrides
    from sdamp.amp.runner import CHECKPOINT_DIR, checkpoint_recipe, latest_checkpoint, load_checkpoint
    from sdamp.config.env_cfg import EnvCfg
    from sdamp.config.train_cfg import from_dict

    folder = Path(folder)
    if not (folder / "train_cfg.json").is_file():
        raise FileNotFoundError(f"{folder / 'train_cfg.json'} not found (is {folder} a policy folder?)")
    ckpt = latest_checkpoint(folder) if (folder / CHECKPOINT_DIR).is_dir() else folder / "checkpoint.pt"
    loaded = load_checkpoint(ckpt)
    recipe = checkpoint_recipe(folder, loaded, ckpt)
    train_cfg = from_dict(json.loads(recipe["train_cfg.json"]))
    env_cfg = apply_env_overrides(EnvCfg(), train_cfg.env)
    return Teacher(folder, ckpt, loaded, train_cfg, env_cfg, actor_from_checkpoint(loaded, train_cfg))


def student_train_cfg():
    """The train config the student continues under: the ``paper`` preset."""
    from sdamp.config.train_cfg import paper

    return paper()


def student_env_cfg(train_cfg=None):
    """``EnvCfg`` of the student's recipe (its env overrides on the defaults)."""
    from sdamp.amp.glue import apply_env_overrides
    from sdamp.config.env_cfg import EnvCfg

    return apply_env_overrides(EnvCfg(), (train_cfg or student_train_cfg()).env)


def clock_free_layout(layout: list[tuple[str, int]]) -> list[tuple[str, int]]:
    """``layout`` without its ``h<k>/gait_phase`` segments, order kept."""
    return [(n, d) for n, d in layout if n.split("/")[-1] != CLOCK_TERM]


def student_columns(teacher_env_cfg, student_env_cfg_, group: str = "policy") -> torch.Tensor:
    """(student width,) int64 columns of the teacher's ``group`` observation that make the
    student's, by segment name: student_obs = teacher_obs[:, cols]. Raises ValueError unless the
    student's layout is exactly the teacher's without the clock segments (same names, sizes and
    order)."""
    from sdamp.amp.widen import narrow_columns
    from sdamp.envs.g1_env import obs_layout

    t, s = obs_layout(teacher_env_cfg)[group], obs_layout(student_env_cfg_)[group]
    if clock_free_layout(t) != s:
        raise ValueError(f"the student's {group} layout ({sum(d for _, d in s)} values) is not the teacher's "
                         f"({sum(d for _, d in t)}) without its {CLOCK_TERM} segments")
    cols = narrow_columns(t, s)
    assert [n for n, _ in s] == [n for n, _ in clock_free_layout(t)] and len(cols) == sum(d for _, d in s)
    return cols


def make_student(teacher: Teacher, student_cfg, init: str = "narrow", seed: int = 0) -> torch.nn.Module:
    """The student actor: an rsl-rl ``MLPModel`` of ``student_cfg``'s actor settings on the
    student's policy layout; normalizer statistics and action std from the teacher (kept columns),
    weights narrowed from the teacher's (``init`` narrow) or rsl-rl's initialization (fresh)."""
    from rsl_rl.models import MLPModel

    from sdamp.amp.widen import narrow_model
    from sdamp.config.train_cfg import to_rsl_rl_dict
    from sdamp.envs.g1_env import obs_layout

    old = obs_layout(teacher.env_cfg)["policy"]
    new = obs_layout(student_env_cfg(student_cfg))["policy"]
    student_columns(teacher.env_cfg, student_env_cfg(student_cfg))
    actor_cfg = dict(to_rsl_rl_dict(student_cfg)["actor"])
    actor_cfg.pop("class_name")
    width = sum(d for _, d in new)
    torch.manual_seed(seed)
    student = MLPModel(TensorDict({"policy": torch.zeros(1, width)}, batch_size=[1]), {"actor": ["policy"]}, "actor",
                       teacher.actor.mlp[-1].out_features, **actor_cfg)
    narrowed = narrow_model(teacher.loaded["actor_state_dict"], old, new, "actor_state_dict")
    if init == "narrow":
        student.load_state_dict(narrowed)
    else:
        sd = student.state_dict()
        for k, v in narrowed.items():
            if k.startswith("obs_normalizer.") or k.startswith("distribution."):
                sd[k] = v
        student.load_state_dict(sd)
    return student.eval()


def narrowed_critic(teacher: Teacher, student_cfg) -> dict:
    """The teacher's critic state dict on the student's critic layout (clock columns dropped,
    ``narrow_model``), its last layer scaled by student task_reward_scale / teacher's: V is a
    return, and the student's run adds the task reward at its own scale."""
    from sdamp.amp.widen import narrow_model
    from sdamp.envs.g1_env import obs_layout

    old = obs_layout(teacher.env_cfg)["critic"]
    new = obs_layout(student_env_cfg(student_cfg))["critic"]
    sd = narrow_model(teacher.loaded["critic_state_dict"], old, new, "critic_state_dict")
    ratio = float(student_cfg.amp.task_reward_scale) / float(teacher.train_cfg.amp.task_reward_scale)
    last = max(int(k.split(".")[1]) for k in sd if k.startswith("mlp.") and k.endswith(".weight"))
    for part in ("weight", "bias"):
        sd[f"mlp.{last}.{part}"] = sd[f"mlp.{last}.{part}"] * ratio
    return sd


def dagger_env_cfg(teacher: Teacher, cfg: DistillCfg):
    """The teacher's training env (its recipe's env overrides) with ``cfg``'s robots, threads and seed."""
    import copy

    from sdamp.envs import check_env_cfg

    env_cfg = copy.deepcopy(teacher.env_cfg)
    env_cfg.sim.num_envs, env_cfg.sim.num_threads, env_cfg.sim.seed = cfg.num_envs, cfg.threads, cfg.seed
    return check_env_cfg(env_cfg)


class RingDataset:
    """The last ``capacity`` (student observation, teacher mean action) pairs. Shapes: (C, O), (C, A)."""

    def __init__(self, capacity: int, obs_dim: int, act_dim: int) -> None:
        self.obs = torch.zeros(capacity, obs_dim)
        self.act = torch.zeros(capacity, act_dim)
        self.capacity, self.size, self.head = capacity, 0, 0

    def add(self, obs: torch.Tensor, act: torch.Tensor) -> None:
        n = obs.shape[0]
        if n >= self.capacity:
            obs, act, n = obs[-self.capacity:], act[-self.capacity:], self.capacity
        idx = (self.head + torch.arange(n)) % self.capacity
        self.obs[idx], self.act[idx] = obs, act
        self.head = (self.head + n) % self.capacity
        self.size = min(self.size + n, self.capacity)

    def sample(self, n: int, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
        i = torch.randint(0, self.size, (n,), generator=generator)
        return self.obs[i], self.act[i]


def _mean_action(actor, obs: torch.Tensor) -> torch.Tensor:
    return actor(TensorDict({"policy": obs}, batch_size=[obs.shape[0]]))


class Distiller:
    """DAgger of ``teacher`` into a student in the teacher's training env (module docstring).

    ``run_round`` collects one round and trains on the aggregate; ``stop_requested`` ends ``run``
    after the current round."""

    def __init__(self, teacher: Teacher, cfg: DistillCfg, student_cfg=None, env=None) -> None:
        from sdamp.envs.g1_env import G1Env
        from sdamp.motions.library import MotionLibrary

        self.teacher, self.cfg = teacher, cfg.check()
        self.student_cfg = student_cfg or student_train_cfg()
        self.cols = student_columns(teacher.env_cfg, student_env_cfg(self.student_cfg))
        self.student = make_student(teacher, self.student_cfg, cfg.init, cfg.seed)
        self.std = teacher.loaded["actor_state_dict"]["distribution.std_param"].detach().clone()
        self.env = env if env is not None else G1Env(dagger_env_cfg(teacher, cfg), motion_library=MotionLibrary())
        if "env_state" in teacher.loaded:  # the curricula where the teacher's training left them
            self.env.load_state_dict(teacher.loaded["env_state"])
        self.generator = torch.Generator().manual_seed(cfg.seed)
        self.data = RingDataset(cfg.dataset_size, len(self.cols), int(self.std.shape[0]))
        self.optimizer = torch.optim.Adam(self.student.mlp.parameters(), lr=cfg.learning_rate)
        n = self.env.num_envs
        self.noisy = torch.zeros(n, dtype=torch.bool)
        self.noisy[torch.randperm(n, generator=self.generator)[:round(cfg.noise_fraction * n)]] = True
        from sdamp.envs.g1_env import obs_layout

        layout, start, pairs = obs_layout(teacher.env_cfg)["policy"], 0, []
        for name, dim in layout:
            if name.split("/")[-1] == CLOCK_TERM:
                pairs.append((start, start + 1))  # (sin, cos) of 2 pi phase
            start += dim
        self.clock_sin = torch.tensor([p[0] for p in pairs], dtype=torch.long)
        self.clock_cos = torch.tensor([p[1] for p in pairs], dtype=torch.long)
        self.clock_offset = torch.zeros(n)
        """(N,) rad: each robot's label clock offset (``aligned``); 0 at its episode's start."""
        self.obs = self.env.get_observations()
        self.round = 0
        self.env_steps = 0
        self.history: list[dict] = []
        self.stop_requested = False

    def student_obs(self, teacher_obs: torch.Tensor) -> torch.Tensor:
        """The student's observation of teacher observations. Shape: (B, 392) -> (B, 384)."""
        return teacher_obs[:, self.cols]

    @torch.no_grad()
    def mse(self, teacher_obs: torch.Tensor, labels: torch.Tensor | None = None) -> float:
        """Mean over rows and joints of (student mean - teacher mean)^2 on teacher observations."""
        if labels is None:
            labels = _mean_action(self.teacher.actor, teacher_obs)
        return float((_mean_action(self.student, self.student_obs(teacher_obs)) - labels).square().mean())

    @torch.no_grad()
    def aligned_teacher(self, teacher_obs: torch.Tensor, student_action: torch.Tensor) -> torch.Tensor:
        """The teacher's mean action with every frame's clock shifted by the robot's offset, chosen
        among last offset + j * 2 pi / 32 (|j| <= clock_search) as the one whose action is nearest
        (squared distance) the student's; updates ``clock_offset``. Shapes: (N, 392), (N, 29) -> (N, 29)."""
        n, js = teacher_obs.shape[0], torch.arange(-self.cfg.clock_search, self.cfg.clock_search + 1)
        cand = self.clock_offset[None, :] + js[:, None].float() * (2.0 * math.pi / 32.0)  # (J, N)
        s, c = teacher_obs[:, self.clock_sin], teacher_obs[:, self.clock_cos]
        r, ph = torch.hypot(s, c), torch.atan2(s, c)  # the term's scale and noise are kept in r
        obs = teacher_obs.unsqueeze(0).repeat(len(js), 1, 1)
        shifted = ph[None] + cand[..., None]
        obs[..., self.clock_sin] = r[None] * torch.sin(shifted)
        obs[..., self.clock_cos] = r[None] * torch.cos(shifted)
        acts = _mean_action(self.teacher.actor, obs.reshape(len(js) * n, -1)).reshape(len(js), n, -1)
        best = (acts - student_action[None]).square().sum(-1).argmin(0)  # (N,)
        rows = torch.arange(n)
        self.clock_offset = torch.remainder(cand[best, rows] + math.pi, 2.0 * math.pi) - math.pi
        return acts[best, rows]

    @torch.no_grad()
    def collect(self, steps: int) -> dict:
        """One round's rollout of ``steps`` policy steps per robot under the round's mixture;
        labels appended to the dataset. Returns the round's measures."""
        beta = self.cfg.beta_of_round(self.round)
        n = self.env.num_envs
        obs_s, labels, se, student_acts, fallen = [], [], 0.0, 0, 0.0
        for _ in range(steps):
            t_obs = self.obs["policy"]
            s_obs = self.student_obs(t_obs)
            a_s = _mean_action(self.student, s_obs)
            if self.cfg.clock_labels == "aligned" and self.round > 0:
                a_t = self.aligned_teacher(t_obs, a_s)
            else:
                a_t = _mean_action(self.teacher.actor, t_obs)
            by_student = torch.rand(n, generator=self.generator) >= beta
            action = torch.where(by_student[:, None], a_s, a_t)
            noise = torch.randn(action.shape, generator=self.generator) * self.std
            action = torch.where(self.noisy[:, None], action + noise, action)
            obs_s.append(s_obs)
            labels.append(a_t)
            se += float((a_s - a_t).square().sum())
            student_acts += int(by_student.sum())
            self.obs, _, dones, _ = self.env.step(action)
            self.clock_offset[dones.reshape(-1) > 0] = 0.0
            fallen += float(self.env.fallen.mean())
        self.data.add(torch.cat(obs_s), torch.cat(labels))
        self.env_steps += steps * n
        return {"beta": beta, "mse_fresh": se / (steps * n * a_t.shape[1]),
                "student_share": student_acts / (steps * n), "fallen": fallen / steps}

    def train(self, new_samples: int) -> float:
        """Gradient steps on the aggregate (``epochs_per_round`` x new samples / batch); the mean loss."""
        k = max(1, math.ceil(self.cfg.epochs_per_round * new_samples / self.cfg.batch_size))
        total = 0.0
        for _ in range(k):
            obs, act = self.data.sample(self.cfg.batch_size, self.generator)
            loss = (_mean_action(self.student, obs) - act).square().mean()
            self.optimizer.zero_grad()
            loss.backward()
            self.optimizer.step()
            total += float(loss.detach())
        return total / k

    def run_round(self) -> dict:
        """Collect one round (the last one only up to ``total_steps``), train, record it."""
        t0 = time.time()
        n = self.env.num_envs
        steps = min(self.cfg.round_steps, math.ceil((self.cfg.total_steps - self.env_steps) / n))
        rec = self.collect(steps)
        t1 = time.time()
        rec["train_loss"] = self.train(steps * n)
        rec.update(round=self.round, env_steps=self.env_steps, collect_s=t1 - t0, train_s=time.time() - t1)
        self.history.append(rec)
        self.round += 1
        return rec

    def run(self, printer: Callable[[str], None] | None = None, on_round: Callable[["Distiller"], None] | None = None) -> None:
        """Rounds until ``total_steps`` env steps (or a stop request), one progress line each."""
        printer = printer or (lambda s: print(s, flush=True))
        t_start = time.time()
        while self.env_steps < self.cfg.total_steps and not self.stop_requested:
            rec = self.run_round()
            elapsed = time.time() - t_start
            eta = elapsed / self.env_steps * (self.cfg.total_steps - self.env_steps)
            printer(format_line(rec, self.cfg, elapsed, eta))
            if on_round is not None:
                on_round(self)

    def summary(self) -> dict:
        """What distill.json records of the DAgger itself."""
        h = self.history
        return {
            "env_steps": self.env_steps, "rounds": len(h),
            "final_mse_fresh": h[-1]["mse_fresh"] if h else None,
            "final_train_loss": h[-1]["train_loss"] if h else None,
            "wall_s": sum(r["collect_s"] + r["train_s"] for r in h),
            "rounds_log": [{k: (round(v, 8) if isinstance(v, float) else v) for k, v in r.items()} for r in h],
        }


def _hms(s: float) -> str:
    s = int(round(max(s, 0.0)))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


def format_line(rec: dict, cfg: DistillCfg, elapsed_s: float, eta_s: float) -> str:
    """One progress line: round, env steps so far, the student's fresh-data MSE, the student's
    share of the round's actions, the fallen share, steps/s and the ETA."""
    return (f"round {rec['round'] + 1}/{cfg.num_rounds} | steps {rec['env_steps']}/{cfg.total_steps} | "
            f"mse fresh {rec['mse_fresh']:.5f} train {rec['train_loss']:.5f} | student {100 * rec['student_share']:.0f}% | "
            f"fallen {100 * rec['fallen']:.0f}% | {rec['env_steps'] / max(elapsed_s, 1e-9):.0f} steps/s | ETA {_hms(eta_s)}")


def recipe_files(student_cfg) -> dict[str, str]:
    """train_cfg.json, env_cfg.json and env_bundle_info.json of ``student_cfg`` as ``run.py``
    writes them at the start of a run: the env config after ``build_env``'s robots, threads and
    seed, and the bundle info of an env built from it (one robot: the info does not depend on it)."""
    import copy

    from sdamp.config.train_cfg import to_dict
    from sdamp.envs import G1Env, check_env_cfg

    env_cfg = student_env_cfg(student_cfg)
    env_cfg.sim.num_envs = int(student_cfg.runner.num_envs)
    env_cfg.sim.num_threads = int(student_cfg.runner.threads)
    env_cfg.sim.seed = int(student_cfg.runner.seed)
    check_env_cfg(env_cfg)
    small = copy.deepcopy(env_cfg)
    small.sim.num_envs, small.sim.num_threads = 1, 1
    env = G1Env(small)
    info = env.bundle_info()
    env.close()
    return {"train_cfg.json": json.dumps(to_dict(student_cfg), indent=2),
            "env_cfg.json": json.dumps(env_cfg.to_dict(), indent=2, default=str),
            "env_bundle_info.json": json.dumps(info, indent=1)}


def fresh_discriminators(student_cfg) -> dict:
    """``amp_state_dict`` of a slim checkpoint with D_rec and D_loco fresh from ``student_cfg``
    (as ``AmpPPO.reset_discriminators`` builds them), the sampling generator seeded as AmpPPO
    seeds it, and no AMP update yet."""
    from sdamp.amp.amp_ppo import DISC_KEYS
    from sdamp.amp.discriminator import Discriminator
    from sdamp.config.train_cfg import to_rsl_rl_dict
    from sdamp.motions.features import FEATURE_DIM

    amp_cfg = to_rsl_rl_dict(student_cfg)["algorithm"]["amp_cfg"]
    disc = {k: Discriminator(FEATURE_DIM, c, **amp_cfg["disc"]).state_dict() for k, c in zip(DISC_KEYS, (0, 1))}
    generator = torch.Generator().manual_seed(int(amp_cfg["seed"]) * 1000)
    return {"disc": disc, "generator": generator.get_state(), "num_amp_updates": 0}


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def write_student_folder(out: Path, distiller: Distiller, recipe: dict[str, str], extra: dict | None = None) -> Path:
    """Write the student policy folder ``out`` (module docstring); returns it. The checkpoint is
    at iteration 0 with ``total_steps`` = the distillation's env steps (the student's budget); the
    teacher's own budget is recorded apart in distill.json."""
    from sdamp.amp.runner import atomic_torch_save, rng_state
    from sdamp.config.train_cfg import to_rsl_rl_dict

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for name, text in recipe.items():
        tmp = out / f".{name}.tmp"
        tmp.write_text(text)
        tmp.replace(out / name)
    t, cfg, s_cfg = distiller.teacher, distiller.cfg, distiller.student_cfg
    summary = distiller.summary()
    ckpt = {
        "actor_state_dict": {k: v.detach().clone() for k, v in distiller.student.state_dict().items()},
        "critic_state_dict": narrowed_critic(t, s_cfg),
        "amp_state_dict": fresh_discriminators(s_cfg),
        "learning_rate": float(t.loaded.get("learning_rate", s_cfg.ppo.learning_rate)),
        "rng": rng_state(),
        "env_state": distiller.env.state_dict(),
        "iter": 0,
        "total_steps": int(distiller.env_steps),
        "total_time_s": float(summary["wall_s"]),
        "world_size": 1,
        "train_cfg": to_rsl_rl_dict(s_cfg),
        "infos": None,
        "recipe": dict(recipe),
        "slim": True,
    }
    atomic_torch_save(ckpt, out / "checkpoint.pt")
    teacher_steps = int(t.loaded.get("total_steps", 0))
    record = {
        "schema_version": SCHEMA_VERSION,
        "teacher": {"folder": str(t.folder), "checkpoint": str(t.ckpt), "checkpoint_sha256": _sha256(t.ckpt),
                    "iter": int(t.loaded["iter"]), "total_steps": teacher_steps,
                    "obs_dim": int(t.loaded["actor_state_dict"]["mlp.0.weight"].shape[1])},
        "budget": {"student_env_steps": int(distiller.env_steps),
                   "teacher_env_steps": teacher_steps,
                   "note": f"the student's budget counts the distillation's {distiller.env_steps} env steps (the "
                           f"checkpoint's total_steps) and its training after it; the teacher's own training "
                           f"budget ({teacher_steps / 1e6:.1f} M env steps, {int(t.loaded['iter'])} iterations) is "
                           "reported apart and is not part of it"},
        "student": {"preset": s_cfg.preset, "obs_dim": len(distiller.cols), "init": cfg.init,
                    "columns": f"the teacher's observation without its h<k>/{CLOCK_TERM} segments, by name "
                               "(sdamp.envs.g1_env.obs_layout), equal to the paper preset's layout",
                    "action_std": "the teacher's", "normalizer": "the teacher's statistics of the kept columns"},
        "critic": f"the teacher's, narrowed (clock columns dropped: its values with the clock at the normalizer "
                  f"mean), output scaled by {float(s_cfg.amp.task_reward_scale) / float(t.train_cfg.amp.task_reward_scale):g} "
                  "(student / teacher amp.task_reward_scale)",
        "discriminators": f"fresh ({s_cfg.amp.disc.objective}, preset {s_cfg.preset}); resume with --reset-discriminators",
        "checkpoint": {"iter": 0, "total_steps": int(distiller.env_steps)},
        "seeds": {"env": cfg.seed, "torch": cfg.seed},
        "config": dataclasses.asdict(cfg),
        "resume": f"python python/train/run.py --resume {out} --out runs/NEXT --reset-discriminators",
        **{k: v for k, v in summary.items() if k != "rounds_log"},
        "stopped_early": distiller.env_steps < cfg.total_steps,
        **(extra or {}),
        "rounds_log": summary["rounds_log"],
    }
    tmp = out / f".{DISTILL_FILE}.tmp"
    tmp.write_text(json.dumps(record, indent=1))
    tmp.replace(out / DISTILL_FILE)
    return out


def update_record(out: Path, extra: dict) -> None:
    """Merge ``extra`` into ``out``'s distill.json (e.g. the probe of the written student)."""
    path = Path(out) / DISTILL_FILE
    record = json.loads(path.read_text())
    rounds = record.pop("rounds_log", [])
    record.update(extra)
    record["rounds_log"] = rounds
    tmp = path.with_name(f".{DISTILL_FILE}.tmp")
    tmp.write_text(json.dumps(record, indent=1))
    tmp.replace(path)
