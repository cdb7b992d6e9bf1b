"""PPO + AMP training configuration and the ``smoke`` and ``full`` presets.

All values are plain dataclass fields; ``to_rsl_rl_dict`` turns a ``TrainCfg`` into the dict
rsl-rl-lib 5.5.1's runner/algorithm expect (``class_name`` entries resolved by rsl-rl).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field

from sdamp.robot.gate import GATE_THRESHOLD
from sdamp.robot.seeds import check_training_seed
from sdamp.motions.dataset import RECOVERY_CLIP, RUN_CLIP, WALK_CLIP


@dataclass
class PolicyCfg:
    """Actor and critic MLPs (the paper: a three-layer MLP on the 384-d observation)."""

    actor_hidden_dims: tuple[int, ...] = (512, 256, 128)
    critic_hidden_dims: tuple[int, ...] = (512, 256, 128)
    activation: str = "elu"
    init_noise_std: float = 0.5
    """At 1.0 every robot stays on the floor flailing: joint_acc and action_rate costs dominate
    the task reward and D saturates on the joint velocities (docs/training.md)."""
    obs_normalization: bool = True


@dataclass
class PpoCfg:
    """rsl-rl PPO hyper-parameters."""

    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    clip_param: float = 0.2
    gamma: float = 0.99
    lam: float = 0.95
    value_loss_coef: float = 1.0
    entropy_coef: float = 0.005
    learning_rate: float = 1e-3
    max_grad_norm: float = 1.0
    schedule: str = "adaptive"
    desired_kl: float = 0.01
    use_clipped_value_loss: bool = True
    """rsl-rl's value clip: past ``clip_param`` (in return units) from the rollout's value, a
    prediction's loss gradient vanishes. Returns here are ~300, because rewards are not multiplied
    by dt, so the band is narrow. It does not freeze the critic, because states still inside the
    band move the shared network. In a one-off check on the toy env of the tests (30 epochs at
    lr 2e-3 towards returns 100 above the values), the values moved 0.48 on average with the clip
    and 0.58 without. So rsl-rl's default stays; the field is here to switch it off."""
    mirror_loss_coeff: float = 0.0
    """Weight of rsl-rl-lib's mirror loss (``Symmetry``, use_mirror_loss): the mean squared gap
    between the actor's mean action on a left-right mirrored observation and the mirror of its
    mean action (``sdamp.envs.mirror``: why, and what is mirrored). 0: off (the paper's recipe).
    Logged as ``loss/symmetry``."""
    critic_learning_rate: float | None = None
    """None: rsl-rl's single Adam, whose KL-adaptive rate also drives the critic. A number: the
    critic gets its own Adam at this fixed rate (``sdamp.amp.critic_optim``: why, and how
    checkpoints without the split load)."""


@dataclass
class DiscriminatorCfg:
    """One discriminator (both use the same settings).

    A small learning rate and few updates per iteration keep D from saturating; the gradient
    penalty (0.5 * gp_weight * E_expert ||grad||^2) is what keeps the style reward informative.
    """

    hidden_dims: tuple[int, ...] = (512, 256)
    activation: str = "relu"
    learning_rate: float = 5e-5
    gp_weight: float = 10.0
    logit_reg_weight: float = 0.01
    weight_decay: float = 0.0
    objective: str = "logistic"
    """``logistic`` (the paper's -log(1 - D)) or ``lsgan`` (``sdamp.amp.discriminator.OBJECTIVES``)."""
    instance_noise_std: float = 0.0
    """Std of the Gaussian noise added to both batches' normalized inputs in D's loss (0: none)."""


@dataclass
class AmpCfg:
    """State-dependent AMP: gate, condition, reward weight, replay, discriminator updates."""

    lambda_amp: float = 0.5
    gate_threshold: float = GATE_THRESHOLD
    v_max: float = 3.0
    replay_capacity: int = 200_000
    disc_batch_size: int = 1024
    disc_updates_per_iter: int = 4
    disc_update_interval: int = 1
    """Train the discriminators every k-th iteration (the saturation remedy of updating D less often)."""
    disc_max_grad_norm: float | None = 1.0
    disc_max_policy_accuracy: float | None = None
    """Skip a discriminator's optimizer step when its accuracy on the policy half of that step's
    batch is above this (the batch is still scored and logged; the normalizer still updates): a
    discriminator that already tells the policy apart this well waits for the policy to move,
    so the style reward keeps a slope instead of saturating at the bounded reward's floor
    (README, Decisions: the discriminator's accuracy cap). None: every step taken, as the paper."""
    discriminators: str = "gated"
    """``gated`` (the paper) or ``global``: one discriminator on all three clips, the ablation
    baseline (``DISC_MODES``)."""
    loco_condition: bool = True
    """D_loco takes the condition v_hat, and each expert row is drawn from the run clip with
    probability v_hat of the policy row it pairs with (the paper). False: issue 30's ablation,
    D_loco without v_hat: an unconditioned D_loco whose expert rows come from the walk or the run
    clip with probability 1/2 each (``ExpertSampler.loco_unconditioned``)."""
    expert_max_self_penetration_m: float | None = None
    """Show the discriminators only expert transitions whose two frames overlap the robot's own
    collision geoms by at most this many metres (``sdamp.amp.glue.expert_transition_frames``:
    why); None: every transition, as the paper does. The committed policy's recipe
    (policies/g1_unified/train_cfg.json) sets 0.005, the start filter's
    ``env.resets.rsi_max_self_penetration_m``."""
    expert_gate_consistent: bool = False
    """Show each gated discriminator only the expert transitions the gate would route to it
    (``sdamp.amp.glue.gate_consistent_frames``: why); False: every transition of its clips, as
    the shipped policy was trained."""
    expert_holdout_fraction: float = 0.0
    """Hold back the last fraction of each clip from the discriminators (``sdamp.amp.glue.held_out_frames``),
    so tools/style_probe.py can score clip motion they never saw; 0: none held back."""
    task_reward_scale: float = 1.0
    """The task reward's unit in the return: r = task_reward_scale * r_task + lambda_amp * r_style.
    The paper fixes lambda_amp = 0.5 but not its task weights; this scales all of them at once
    (README, Decisions: the task and style balance). 1.0: the shipped policy's footing."""
    max_untrained_updates: int = 200
    """A gated discriminator that had no policy transition for this many consecutive update rounds
    stops the run with an error naming it (the gate sent no robot there: it is no longer trained)."""
    rec_clip: str = RECOVERY_CLIP
    walk_clip: str = WALK_CLIP
    run_clip: str = RUN_CLIP
    disc: DiscriminatorCfg = field(default_factory=DiscriminatorCfg)


@dataclass
class RunnerCfg:
    """Rollout size, iterations, checkpoints, threads."""

    num_envs: int = 128
    num_steps_per_env: int = 24
    max_iterations: int = 3000
    save_interval: int = 50
    keep_checkpoints: int = 3
    """Newest checkpoints kept (older ones are deleted): each holds both replay buffers, about
    0.5 GB at 200k transitions per discriminator."""
    seed: int = 1
    threads: int = 2
    torch_threads: int = 1
    """Intra-op threads of the learner. 1 on CPU: the physics pool owns the cores, and torch's own
    pool fighting it for 2 cores made a smoke iteration 7x slower (measured)."""
    torch_compile_mode: str | None = None
    """``torch.compile`` mode of the actor and critic (rsl-rl-lib's ``PPO.compile``): None (eager),
    ``"default"`` or ``"max-autotune-no-cudagraphs"``. Same algorithm, floating-point-level
    differences (``tests/python/test_train_golden.py``) and about 10 s of compiling when training
    starts. No preset compiles: on the 2-core CPU it gained nothing in the whole loop
    (docs/training.md, "Throughput")."""
    device: str = "cpu"
    export_at_end: bool = True
    slim_checkpoints: bool = True
    """Also write checkpoints/slim_<iterations>.pt at every save: the weights, normalizers,
    counters, RNG and env curriculum, without optimizer moments or replay buffers (a few MB, small
    enough to commit; resuming from one restarts Adam and refills the replay, so it is not exact)."""


@dataclass
class TrainCfg:
    """Everything a training run needs besides the env's own config."""

    preset: str = "full"
    runner: RunnerCfg = field(default_factory=RunnerCfg)
    policy: PolicyCfg = field(default_factory=PolicyCfg)
    ppo: PpoCfg = field(default_factory=PpoCfg)
    amp: AmpCfg = field(default_factory=AmpCfg)
    env: dict = field(default_factory=dict)
    """Overrides of the env's ``EnvCfg`` defaults by dotted path, e.g.
    ``{"terminations.long_down_s": 1.5}`` (``sdamp.amp.glue.apply_env_overrides``). Kept here so a
    run's train_cfg.json is the whole recipe and ``--resume`` rebuilds the same env."""


CUT_EPOCHS, CUT_MINI_BATCHES, CUT_DISC_UPDATES = 2, 2, 2
"""PPO epochs, mini-batches and discriminator steps per update of the ``full`` and ``paper``
presets (issue 29's cut; the dataclass defaults are rsl-rl's 5 x 4 and AMP's 4)."""


def full() -> TrainCfg:
    """The recipe of the shipped policy: 128 robots per rank, 24 steps per iteration.

    Differences from the dataclass defaults, each measured (policies/g1_unified/training_log.md):
    - The fall curriculum on (``sdamp.envs.fall_curriculum``): at level 0 a fallen robot's
      episode ends after 1.5 s and 10 % of episodes start fallen; it moves towards the paper's
      mix (40 % fallen starts) and a 10 s limit as the robots that start upright stay up. With
      the paper's mix and 10 s from the start, 93 % of robot time is spent on the floor (over
      5.6 M steps the policy learns to sit, not to stand); with 1.5 s, 60-67 %.
    - ``disc_update_interval`` 2: both discriminators saturated (accuracy 1.00) within 50
      iterations at 1; training them every other iteration is also 1.2x faster end to end.
    - ``torch_threads`` 2: the PPO update on both cores between rollouts (OpenMP's default wait
      policy; PASSIVE, which run.py set until session 22, made the update 1.8x slower).
    - Forward and yaw tracking weights 2.0 and 1.0 (defaults 1.0 and 0.5) and the stepping term
      ``feet_air_time`` at 5.0 (default off): without them the policy stands but does not step
      at any command after 8.8 M steps; standing still is a local optimum.
    - PPO at 2 epochs x 2 mini-batches and 2 discriminator steps per update (session 22; the
      shipped policy trained with 5 x 4 and 4, its train_cfg.json keeps them): 1.5x the
      iterations per hour, and from one checkpoint on a fixed 72-minute budget the learning
      curves of the two settings lay on each other (docs/training.md, "Throughput", change 2).
    """
    cfg = TrainCfg(preset="full")
    cfg.ppo.num_learning_epochs, cfg.ppo.num_mini_batches = CUT_EPOCHS, CUT_MINI_BATCHES
    cfg.amp.disc_updates_per_iter = CUT_DISC_UPDATES
    cfg.env = {
        "fall_curriculum.enabled": True,
        "rewards.weights.track_lin_vel_xy": 2.0,
        "rewards.weights.track_ang_vel_z": 1.0,
        "rewards.weights.feet_air_time": 5.0,
    }
    cfg.amp.disc_update_interval = 2
    cfg.runner.torch_threads = 2
    return cfg


def smoke() -> TrainCfg:
    """A CI-sized run (< 3 min on 2 cores): few robots, short rollouts, small networks."""
    cfg = TrainCfg(preset="smoke")
    cfg.runner = RunnerCfg(num_envs=32, num_steps_per_env=24, max_iterations=20, save_interval=10)
    cfg.policy = PolicyCfg(actor_hidden_dims=(128, 64), critic_hidden_dims=(128, 64))
    cfg.ppo = PpoCfg(num_learning_epochs=2, num_mini_batches=2)
    cfg.amp = AmpCfg(replay_capacity=20_000, disc_batch_size=256, disc_updates_per_iter=2,
                     disc=DiscriminatorCfg(hidden_dims=(128, 64)))
    return cfg


PAPER_REWARD_WEIGHTS = {
    # R_cmd: velocity tracking
    "track_lin_vel_xy": 4.0, "track_ang_vel_z": 4.0,
    # R_smooth: action rate, joint acceleration, and the base's vertical and roll/pitch rates
    "action_rate": -0.01, "joint_acc": -2.5e-7, "lin_vel_z": -2.0, "ang_vel_xy": -0.05,
    # R_posture: orientation and height
    "upright": 0.2, "orientation": -1.0, "base_height": 1.0, "default_pose": -0.05,
    # C_energy: torque and power
    "energy": -2.0e-4, "torque_sq": -1.0e-5,
    # C_fall
    "fallen": -0.5, "fall_event": -5.0,
}
"""The ``paper`` preset's task reward: the paper's five groups only (``sdamp.envs.rewards`` tags
each term with its group). No term keyed to a gait clock, no air time, contact schedule, double
support or swing height, and none of the recovery shaping terms (recovery_height,
recovery_torso_up, ...): getting up is left to D_rec's style reward, the fall cost and the get-up
assist curriculum. The weights of the terms the shipped policy also used are its weights."""


def paper_reward_overrides() -> dict[str, float]:
    """``env`` overrides that make the task reward ``PAPER_REWARD_WEIGHTS``: each of its weights,
    and 0 for every default term outside it (a weight of 0 switches a term off)."""
    from sdamp.config.env_cfg import RewardCfg

    out = {f"rewards.weights.{k}": 0.0 for k in RewardCfg().weights if k not in PAPER_REWARD_WEIGHTS}
    out.update({f"rewards.weights.{k}": v for k, v in PAPER_REWARD_WEIGHTS.items()})
    return out


def paper() -> TrainCfg:
    """The paper's recipe (issue 30): the 384-d observation (96 per frame x 4, no gait clock), the
    task reward of ``PAPER_REWARD_WEIGHTS``, lambda_amp = 0.5 on the discriminators of issue 28
    (least squares, learning rate 1e-5, gradient penalty 40, the accuracy cap at 0.8),
    the paper's gate and both discriminators, domain randomization drawn anew every episode.

    Kept from the shipped lineage (policies/g1_unified/train_cfg.json), because they are not part of
    what the paper specifies and each was measured there: the rollout size (256 robots x 64 steps),
    PPO's settings with the mirror loss and the critic's own rate (at issue 29's cut of the epochs,
    mini-batches and discriminator steps, ``CUT_EPOCHS``), the command distribution and the
    tracking sigmas, the resets, the fall curriculum and the get-up assist (both curricula, allowed
    by the issue; the evaluation never uses them), the expert self-penetration filter.
    """
    cfg = TrainCfg(preset="paper")
    cfg.runner = RunnerCfg(num_envs=256, num_steps_per_env=64, max_iterations=12000, save_interval=50,
                           keep_checkpoints=20, seed=4, threads=2, torch_threads=2)
    cfg.policy = PolicyCfg(actor_hidden_dims=(512, 256, 128), critic_hidden_dims=(512, 256, 128), init_noise_std=0.35)
    cfg.ppo = PpoCfg(num_learning_epochs=CUT_EPOCHS, num_mini_batches=CUT_MINI_BATCHES,
                     entropy_coef=0.001, mirror_loss_coeff=0.1, critic_learning_rate=5e-4)
    cfg.amp.disc_updates_per_iter = CUT_DISC_UPDATES
    cfg.amp.disc_update_interval = 2
    cfg.amp.expert_max_self_penetration_m = 0.005
    cfg.amp.expert_gate_consistent = True
    cfg.amp.expert_holdout_fraction = 0.1
    cfg.amp.task_reward_scale = 0.04
    cfg.amp.disc.objective = "lsgan"
    # Issue 28's capped discriminators: a slower D, a stronger gradient penalty, no step while D
    # is ahead (experiments/issue28_fine_tune/capped). The cap is 0.8 since session 24: at 0.8 the
    # paper recipe held the band and moved the style further than the shipped set-up from the same
    # start (experiments/issue28_cap80); 0.7 broke fast tracking, 0.85 left D_rec above the band
    # (experiments/issue28_paper_recipe).
    cfg.amp.disc.learning_rate = 1e-5
    cfg.amp.disc.gp_weight = 40.0
    cfg.amp.disc_max_policy_accuracy = 0.8
    cfg.env = {
        "observations.gait_clock": False,
        **paper_reward_overrides(),
        "domain_rand.redraw_per_episode": True,
        "terminations.long_down_s": 10.0,
        "resets.standing_fraction": 0.3,
        "resets.rsi_locomotion_fraction": 0.3,
        "resets.rsi_recovery_fraction": 0.1,
        "resets.fallen_cache_fraction": 0.3,
        "resets.rsi_recovery_window_s": 2.0,
        "resets.rsi_max_self_penetration_m": 0.005,
        "resets.fallen_cache_flat_fraction": 0.5,
        "fall_curriculum.enabled": True,
        "assist.enabled": True,
        "assist.force_body_weight": 0.8,
        "assist.torso_tilt_max_deg": 180,
        "rewards.tracking_sigma_lin": 0.35,
        "rewards.tracking_sigma_lin_rel": 0.3,
        "rewards.tracking_sigma_ang": 1.0,
        "commands.fast_top_fraction": 0.4,
        "commands.fast_back_fraction": 0.15,
    }
    return cfg


PRESETS = {"smoke": smoke, "full": full, "paper": paper}


def to_dict(cfg) -> dict:
    """Nested plain dict of a dataclass config (tuples kept)."""
    return dataclasses.asdict(cfg)


def set_dotted(obj, dotted: str, value, what: str) -> None:
    """Set a dataclass field by dotted path (``terminations.long_down_s``); lists become tuples.
    A dict field takes a key as the last part (``rewards.weights.fallen``: existing or new, the
    owner's validation judges it). An unknown path or a section is a ValueError naming the path
    (``what`` says whose)."""
    parts = dotted.split(".")
    for i, name in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(obj, dict) and last:
            obj[name] = value
            return
        if not dataclasses.is_dataclass(obj) or name not in {f.name for f in dataclasses.fields(obj)}:
            raise ValueError(f"{what} {dotted!r}: no field {'.'.join(parts[:i + 1])!r}")
        if last:
            if dataclasses.is_dataclass(getattr(obj, name)) or isinstance(getattr(obj, name), dict):
                raise ValueError(f"{what} {dotted!r}: a section, not a value")
            setattr(obj, name, tuple(value) if isinstance(value, list) else value)
        else:
            obj = getattr(obj, name)


def parse_overrides(items: list[str]) -> dict:
    """``--set KEY=VALUE`` items (run.py, bench_train) as {key: value}, each value parsed as JSON
    (``0.5``, ``true``, ``[1, 2]``) or else kept as text. ValueError names an item without ``=``."""
    out = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise ValueError(f"{item!r} is not KEY=VALUE")
        try:
            out[key] = json.loads(text)
        except json.JSONDecodeError:
            out[key] = text
    return out


def set_value(cfg: TrainCfg, dotted: str, value) -> None:
    """Set one field by dotted path (``runner.num_envs``, ``amp.disc.gp_weight``); ``env.<path>``
    adds an env override (checked against ``EnvCfg`` when the env is built)."""
    head, _, rest = dotted.partition(".")
    if head == "env":
        if not rest:
            raise ValueError(f"{dotted!r}: give an EnvCfg field after 'env.', e.g. env.terminations.long_down_s")
        cfg.env[rest] = value
        return
    set_dotted(cfg, dotted, value, "train config key")


_SECTIONS = {"runner": RunnerCfg, "policy": PolicyCfg, "ppo": PpoCfg, "amp": AmpCfg, "disc": DiscriminatorCfg}


def from_dict(d: dict) -> TrainCfg:
    """Inverse of ``to_dict``; an unknown key is an error naming it."""
    def build(cls, data: dict, where: str):
        names = {f.name: f for f in dataclasses.fields(cls)}
        unknown = set(data) - set(names)
        if unknown:
            raise ValueError(f"unknown config key(s) {sorted(unknown)} in {where}")
        kwargs = {}
        for k, v in data.items():
            sub = _SECTIONS.get(k)
            if sub is not None:
                if not isinstance(v, dict):
                    raise ValueError(f"{where}.{k}: expected a mapping of {sub.__name__} fields, got {v!r}")
                kwargs[k] = build(sub, v, f"{where}.{k}")
            elif k == "env":
                if not isinstance(v, dict):
                    raise ValueError(f"{where}.env: expected a mapping of dotted EnvCfg paths to values, got {v!r}")
                kwargs[k] = dict(v)
            elif isinstance(v, list):
                kwargs[k] = tuple(v)
            else:
                kwargs[k] = v
        return cls(**kwargs)
    return build(TrainCfg, d, "train_cfg")


DISC_MODES = ("gated", "global")
"""``amp.discriminators``: the paper's two gated discriminators, or one on all three clips."""


def check_amp_cfg(amp: dict) -> None:
    """ValueError naming the field of the first ``amp_cfg`` value (the rsl-rl dict's, as
    ``to_rsl_rl_dict`` writes it) that ``sdamp.amp.amp_ppo.AmpPPO`` cannot train with. run.py
    calls it, through ``to_rsl_rl_dict``, before it writes anything into a run directory."""
    def number(key):
        v = amp.get(key)
        return v if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else None

    cap = amp.get("disc_max_policy_accuracy")
    if cap is not None and not (number("disc_max_policy_accuracy") is not None and 0.5 < cap <= 1.0):
        raise ValueError(f"amp.disc_max_policy_accuracy must be in (0.5, 1] or None, got {cap!r}")
    if amp.get("discriminators", "gated") not in DISC_MODES:
        raise ValueError(f"amp.discriminators must be one of {DISC_MODES}, got {amp.get('discriminators')!r}")
    if not isinstance(amp.get("loco_condition", True), bool):
        raise ValueError(f"amp.loco_condition must be true or false, got {amp.get('loco_condition')!r}")
    scale = number("task_reward_scale") if "task_reward_scale" in amp else 1.0
    if scale is None or not scale > 0.0:
        raise ValueError(f"amp.task_reward_scale must be a number > 0, got {amp.get('task_reward_scale')!r}")
    interval = amp.get("disc_update_interval", 1)
    if not (isinstance(interval, int) and not isinstance(interval, bool) and interval >= 1):
        raise ValueError(f"amp.disc_update_interval must be an integer >= 1, got {interval!r}")


COMPILE_MODES = (None, "default", "max-autotune-no-cudagraphs")
"""``runner.torch_compile_mode`` values: rsl-rl-lib refuses the CUDA-graph modes."""


def to_rsl_rl_dict(cfg: TrainCfg) -> dict:
    """The train_cfg dict for rsl-rl-lib 5.5.1 (runner + ``sdamp.amp.amp_ppo:AmpPPO``).

    Raises ValueError naming the field for a ``runner.seed`` outside training's seeds
    (``sdamp.robot.seeds.TRAINING_SEEDS``), a bad ``runner.torch_compile_mode`` or a bad
    ``ppo.mirror_loss_coeff``."""
    p, a = cfg.policy, cfg.amp
    actor = {
        "class_name": "MLPModel",
        "hidden_dims": list(p.actor_hidden_dims),
        "activation": p.activation,
        "obs_normalization": p.obs_normalization,
        "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": p.init_noise_std, "std_type": "scalar"},
    }
    critic = {
        "class_name": "MLPModel",
        "hidden_dims": list(p.critic_hidden_dims),
        "activation": p.activation,
        "obs_normalization": p.obs_normalization,
    }
    check_training_seed(cfg.runner.seed, "runner.seed")
    if cfg.runner.torch_compile_mode not in COMPILE_MODES:
        raise ValueError(f"runner.torch_compile_mode must be one of {', '.join(map(repr, COMPILE_MODES))}, "
                         f"got {cfg.runner.torch_compile_mode!r}")
    ppo = dataclasses.asdict(cfg.ppo)
    mirror = ppo.pop("mirror_loss_coeff")
    if not (isinstance(mirror, (int, float)) and math.isfinite(mirror) and mirror >= 0):
        raise ValueError(f"ppo.mirror_loss_coeff must be a finite number >= 0, got {mirror!r}")
    symmetry = None if mirror == 0 else {
        "data_augmentation_func": "sdamp.envs.mirror:mirror_batch", "use_data_augmentation": False,
        "use_mirror_loss": True, "mirror_loss_coeff": float(mirror)}
    amp_cfg = {
        "lambda_amp": a.lambda_amp,
        "gate_threshold": a.gate_threshold,
        "v_max": a.v_max,
        "replay_capacity": a.replay_capacity,
        "disc_batch_size": a.disc_batch_size,
        "disc_updates_per_iter": a.disc_updates_per_iter,
        "disc_update_interval": a.disc_update_interval,
        "disc_max_grad_norm": a.disc_max_grad_norm,
        "disc_max_policy_accuracy": a.disc_max_policy_accuracy,
        "discriminators": a.discriminators,
        "loco_condition": a.loco_condition,
        "task_reward_scale": a.task_reward_scale,
        "max_untrained_updates": a.max_untrained_updates,
        "seed": cfg.runner.seed,
        "disc": {**dataclasses.asdict(a.disc), "hidden_dims": list(a.disc.hidden_dims)},
    }
    check_amp_cfg(amp_cfg)
    return {
        "num_steps_per_env": cfg.runner.num_steps_per_env,
        "save_interval": cfg.runner.save_interval,
        "keep_checkpoints": cfg.runner.keep_checkpoints,
        "slim_checkpoints": cfg.runner.slim_checkpoints,
        "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        "actor": actor,
        "critic": critic,
        "algorithm": {"class_name": "sdamp.amp.amp_ppo:AmpPPO", **ppo, "amp_cfg": amp_cfg, "symmetry_cfg": symmetry},
        "check_for_nan": True,
        "torch_compile_mode": cfg.runner.torch_compile_mode,
    }
