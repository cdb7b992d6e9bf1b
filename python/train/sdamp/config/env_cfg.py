"""Configuration of the unified G1 training environment (``sdamp.envs.G1Env``).

Every number the environment uses is a field of one of these dataclasses; ``EnvCfg.validate()``
checks them all once at construction and raises ``ConfigError`` naming the bad field
(an unknown reward or observation term, an empty range, a fraction outside [0, 1] ...).

Reward footing (decision, shared with the AMP reward): per-step rewards are NOT multiplied by the
policy dt. The weights are chosen so that a robot walking well on command earns O(1) per policy
step (the two tracking terms give up to 1.5), so ``lambda_amp * style = 0.5 * 0.69`` at D = 0.5
sits on the same scale. The AMP reward must not be multiplied by dt either.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import sdamp
from sdamp.robot.gate import GATE_THRESHOLD
from sdamp.robot.seeds import check_training_seed


class ConfigError(ValueError):
    """A configuration value is invalid; the message names the field (e.g. ``commands.normal.vx``)."""


Range = tuple[float, float]


def _check_speed_ramp(name: str, r: Range) -> None:
    """A (low, high) command-speed ramp: 0 <= low < high, finite."""
    lo, hi = r
    if not (0.0 <= lo < hi and math.isfinite(hi)):
        raise ConfigError(f"{name}: {r} is not 0 <= low < high")


def _check_range(name: str, r: Range, allow_point: bool = False) -> None:
    if len(r) != 2 or not all(isinstance(x, (int, float)) and math.isfinite(x) for x in r):
        raise ConfigError(f"{name}: expected (lo, hi) of finite numbers, got {r!r}")
    lo, hi = r
    if hi < lo or (hi == lo and not allow_point):
        raise ConfigError(f"{name}: empty range ({lo}, {hi}); need lo < hi")


def _check_fraction(name: str, x: float) -> None:
    if not (0.0 <= x <= 1.0):
        raise ConfigError(f"{name}: {x} is not a fraction in [0, 1]")


def _check_positive(name: str, x: float) -> None:
    if not (x > 0):
        raise ConfigError(f"{name}: {x} must be > 0")


@dataclass
class SimCfg:
    """Physics and batching. Policy dt = sim_dt_s * decimation (0.02 s, 50 Hz)."""

    scene_path: str = str(sdamp.ASSETS_DIR / "scene.xml")
    num_envs: int = 128
    num_threads: int = 2
    sim_dt_s: float = 0.005
    decimation: int = 4
    episode_length_s: float = 20.0
    action_clip: float | None = 10.0
    """Symmetric clip of the raw action before scaling (bundle ``action_clip``)."""
    seed: int = 0
    device: str = "cpu"
    """Device of the returned tensors (physics is always on the CPU)."""

    @property
    def policy_dt_s(self) -> float:
        return self.sim_dt_s * self.decimation


@dataclass
class ObsTermCfg:
    """One observation term: its name (a key of ``sdamp.envs.observations.OBS_TERMS``), the
    element-wise scale (one float or one per dimension), the clip after scaling (None: no clip),
    and the half-width of uniform noise added before scaling, in the term's physical unit."""

    name: str
    scale: float | tuple[float, ...] = 1.0
    clip: float | None = None
    noise: float = 0.0


def _default_policy_terms() -> tuple[ObsTermCfg, ...]:
    return (
        ObsTermCfg("base_ang_vel", scale=0.25, noise=0.2),
        ObsTermCfg("projected_gravity", scale=1.0, noise=0.05),
        ObsTermCfg("velocity_commands", scale=(2.0, 2.0, 0.25)),
        ObsTermCfg("joint_pos_rel", scale=1.0, noise=0.01),
        ObsTermCfg("joint_vel", scale=0.05, noise=1.5),
        ObsTermCfg("last_action", scale=1.0),
    )


@dataclass
class ObservationCfg:
    """Policy frame (docs/bundle.md order), frame-major history of ``history_length`` frames,
    oldest first. The critic gets ``critic_history_length`` noise-free frames plus privileged state."""

    terms: tuple[ObsTermCfg, ...] = field(default_factory=_default_policy_terms)
    history_length: int = 4
    critic_history_length: int = 1
    add_noise: bool = True
    gait_clock: bool = False
    """Append the ``gait_phase`` term (sin, cos of 2 pi t / gait_period_s, t = time since the
    policy started) to the policy and critic frames, after ``terms``. Off in the defaults (the
    paper's 384-d observation, which the ``full`` preset keeps); the committed policy's recipe
    (policies/g1_unified/train_cfg.json) turns it on (decision in docs/env.md: a clock gives the stepping prior
    that 15 M steps without one never found)."""
    gait_period_s: float = 0.8
    """One gait cycle (left and right step), s; the right leg runs half a cycle after the left."""
    gait_period_fast_s: float | None = None
    """The cycle at command speeds from ``gait_period_speeds_mps[1]`` on, linear from
    ``gait_period_s`` at ``gait_period_speeds_mps[0]`` (``sdamp.envs.observations.clock_period``;
    the clock integrates its phase, so it stays continuous when the command changes); exported to
    the bundle's gait_phase term. None: ``gait_period_s`` at every speed. Why: at a fixed 0.8 s a
    2.7 m/s run needs 2.16 m per cycle, longer than the retargeted run clip's 1.85 m at 2.5-3.5
    m/s, where its cycle is 0.66 s (measured from its foot heights; docs/env.md)."""
    gait_period_speeds_mps: Range = (1.0, 2.5)
    """|v_cmd,xy| where the period starts to leave ``gait_period_s`` and where it reaches
    ``gait_period_fast_s``, m/s."""


@dataclass
class CommandRangeCfg:
    """Command ranges: vx, vy in m/s (body frame), wz in rad/s."""

    vx: Range = (-0.5, 1.0)
    vy: Range = (-0.3, 0.3)
    wz: Range = (-1.0, 1.0)


@dataclass
class CurriculumCfg:
    """Opens the fast range as normal-range tracking improves (not on a step count).

    ``level`` in [0, 1]; a resampled command comes from the fast range with probability
    ``level * fast_probability_max``. Every ``update_interval_steps`` policy steps the mean
    |vx error| of upright robots on normal commands (an exponential moving average) is compared
    with ``error_to_advance`` (level += step) and ``error_to_retreat`` (level -= step)."""

    enabled: bool = True
    initial_level: float = 0.0
    fast_probability_max: float = 0.5
    error_to_advance_mps: float = 0.25
    error_to_retreat_mps: float = 0.45
    level_step: float = 0.1
    update_interval_steps: int = 240
    ema_decay: float = 0.99


@dataclass
class CommandCfg:
    """Velocity commands, resampled per robot every U(resample_interval_s) seconds."""

    normal: CommandRangeCfg = field(default_factory=CommandRangeCfg)
    fast: CommandRangeCfg = field(default_factory=lambda: CommandRangeCfg(vx=(-1.5, 3.0), vy=(-0.5, 0.5), wz=(-1.0, 1.0)))
    zero_fraction: float = 0.1
    """Share of resampled commands that are exactly zero (stand still)."""
    small_to_zero_mps: float = 0.1
    """|vx|, |vy| below this become 0 (a tiny command is a standing command)."""
    resample_interval_s: Range = (4.0, 8.0)
    fast_top_fraction: float = 0.0
    """Share of fast-range commands whose vx comes from ``fast_top_vx`` instead of ``fast.vx``
    (vy, wz as usual); 0 (the default) keeps vx uniform over the fast range. Why: uniform over
    (-1.5, 3.0), a fast command is above 2.5 m/s one time in nine, and the policy's top speed is
    where it tracks worst (the evaluations in policies/g1_unified/training_log.md)."""
    fast_top_vx: Range = (2.5, 3.0)
    """The top band of ``fast_top_fraction``, m/s; inside ``fast.vx`` when the fraction is > 0."""
    fast_back_fraction: float = 0.0
    """Share of fast-range commands whose vx comes from ``fast_back_vx`` (the backward band), drawn
    like ``fast_top_fraction`` and never for the same command (the two shares add up, at most 1);
    0 (the default) leaves the backward end uniform. Why: uniform over (-1.5, 3.0), a fast
    command is below -1.0 m/s one time in nine, and backwards at -1.5 m/s is where a policy
    trained without the band tracks worst (an error of about 0.35 m/s against 0.17-0.18 at every
    forward fast command; the evaluations in policies/g1_unified/training_log.md)."""
    fast_back_vx: Range = (-1.5, -1.0)
    """The backward band of ``fast_back_fraction``, m/s; inside ``fast.vx`` when the fraction is > 0."""
    curriculum: CurriculumCfg = field(default_factory=CurriculumCfg)


def _default_reward_weights() -> dict[str, float]:
    return {
        "track_lin_vel_xy": 1.0,
        "track_ang_vel_z": 0.5,
        "action_rate": -0.01,
        "joint_acc": -2.5e-7,
        "upright": 0.2,
        "base_height": 0.2,
        "default_pose": -0.05,
        "recovery_height": 0.5,
        "recovery_upright": 0.3,
        "energy": -2.0e-4,
        "torque_sq": -1.0e-5,
        "fallen": -0.5,
        "fall_event": -5.0,
    }


@dataclass
class RewardCfg:
    """Task reward of the paper's eq. 1 as explicitly registered terms: ``weights`` maps a name of
    ``sdamp.envs.rewards.REWARD_TERMS`` to its weight (costs have negative weights; a term not in
    the dict is off). Per-step values, NOT multiplied by dt (see the module docstring)."""

    weights: dict[str, float] = field(default_factory=_default_reward_weights)
    tracking_sigma_lin: float = 0.5
    """exp(-|v_cmd - v|^2 / sigma^2), m/s."""
    tracking_sigma_lin_rel: float = 0.0
    """``track_lin_vel_xy``'s sigma is max(tracking_sigma_lin, this x |v_cmd,xy|): 0 (the
    default, legged_gym's term) keeps it fixed. Decision: at sigma 0.5 a robot that walks 1.44 m/s
    under a 3.0 m/s fast-mode command earns exp(-9.7) = 6e-5 of the weight, with no slope towards
    running; 0.5 makes sigma 1.5 m/s there (exp(-1.08) = 0.34 and a slope) and keeps 0.5 up to
    |v_cmd| = 1 m/s (normal mode's largest command, (1.0, 0.3) m/s, gets 0.52)."""
    tracking_sigma_ang: float = 0.5
    base_height_sigma_m: float = 0.1
    """``base_height``: exp(-(h - h_stand)^2 / sigma^2), m. h_stand (and the head's standing height
    of the recovery terms) is the MJCF keyframe ``stand``'s, read by the env, not configured."""
    fallen_gate_threshold: float = GATE_THRESHOLD
    """A robot counts as fallen when |g_z + 1| > this or the pelvis is below fallen_height_m."""
    fallen_height_m: float = 0.4
    feet_air_time_cap_s: float = 0.5
    """``feet_air_time`` pays min(air time, this) per touchdown (a 1 m/s walk swings a foot about 0.4 s)."""
    gait_stance_fraction: float = 0.55
    """``gait_contact``: a foot should touch the ground while its clock phase is below this."""
    gait_stance_fraction_fast: float | None = None
    """The stance share at command speeds from ``gait_stance_speeds_mps[1]`` on, linear from
    ``gait_stance_fraction`` at ``gait_stance_speeds_mps[0]`` (``sdamp.envs.rewards.stance_fraction``);
    None: ``gait_stance_fraction`` at every speed."""
    gait_stance_speeds_mps: Range = (1.0, 2.5)
    """|v_cmd,xy| where the stance share starts to leave ``gait_stance_fraction`` and where it
    reaches ``gait_stance_fraction_fast``, m/s."""
    feet_swing_height_m: float = 0.08
    """``feet_swing_height``: target clearance of a swinging foot (its body origin above where it
    stands), m."""


@dataclass
class TerminationCfg:
    """Falls never end an episode. ``long_down_s`` (None: off) ends it after that long fallen;
    it is reported as a time-out (bootstrapped) so ending is never a reward for staying down."""

    long_down_s: float | None = 10.0
    max_joint_vel_rad_s: float = 200.0
    max_base_lin_vel_mps: float = 30.0


@dataclass
class FallCurriculumCfg:
    """Locomotion first, falls later (``sdamp.envs.fall_curriculum``); off by default.

    On, it replaces ``terminations.long_down_s`` by ``lerp(long_down_s, level)`` and sets the share
    of fallen starts (recovery clip + fallen cache) to ``lerp(fallen_start_fraction, level)``, each
    side of the mix split in ``ResetCfg``'s proportions. The level moves by ``level_step`` every
    ``update_interval_steps`` policy steps on the EMA of the fall rate (falls per robot and second)
    of robots whose episode started upright: up below ``falls_per_s_to_advance`` (one fall per 20 s
    of upright time), down above ``falls_per_s_to_retreat``."""

    enabled: bool = False
    initial_level: float = 0.0
    long_down_s: Range = (1.5, 10.0)
    fallen_start_fraction: Range = (0.1, 0.4)
    falls_per_s_to_advance: float = 0.05
    falls_per_s_to_retreat: float = 0.1
    level_step: float = 0.1
    update_interval_steps: int = 240
    ema_decay: float = 0.99


@dataclass
class GetUpAssistCfg:
    """Get-up assistance (``sdamp.envs.assist``), training only and off by default: an upward
    force at the torso of a robot that is getting up, HoST's vertical pull (Huang et al. 2025,
    "Learning Humanoid Standing-up Control across Diverse Postures") adapted to this env.

    The force is ``level x force_body_weight`` times the nominal body weight, applied at the
    torso's centre of mass, world +z, only while the robot (a) fell or started fallen within the
    last ``since_fallen_s`` seconds, (b) holds its torso within ``torso_tilt_max_deg`` of
    vertical (it must sit up by itself: a lying robot is never lifted) and (c) has its pelvis
    below ``release_height_frac`` of the standing height. The level starts at ``initial_level``
    and moves by ``level_step`` every ``update_interval_steps`` policy steps on the EMA (per
    ended episode) of the share of fallen-start episodes that stood (the evaluation's standing
    test, ``sdamp.robot.standing.standing``) for ``stand_hold_s`` at some point: down above
    ``success_to_lower``, up below ``success_to_raise``. The policy never observes the force;
    evaluation, probes and deployment never apply it.

    Decision: reset-mix and reward changes alone do not get the policy up (10 M steps of them,
    docs/env.md): it finishes a get-up only from the clip's last half second, so it never sees
    the value of standing from a sitting pose. The pull lets it reach standing from there and
    then fades as it stands by itself. ``torso_tilt_max_deg`` 180 lifts lying robots too: with
    60 the policy never stood from lying."""

    enabled: bool = False
    force_body_weight: float = 0.5
    initial_level: float = 1.0
    since_fallen_s: float = 3.0
    torso_tilt_max_deg: float = 60.0
    release_height_frac: float = 0.9
    stand_hold_s: float = 1.0
    success_to_lower: float = 0.5
    success_to_raise: float = 0.2
    level_step: float = 0.05
    update_interval_steps: int = 240
    ema_decay: float = 0.98


@dataclass
class ResetCfg:
    """Mix of initial states (fractions sum to 1). Reference-state init draws walk or run frames by
    the new command's speed (run when vx > rsi_run_above_mps) and recovery-clip frames (incl. lying)."""

    standing_fraction: float = 0.3
    rsi_locomotion_fraction: float = 0.3
    rsi_recovery_fraction: float = 0.15
    fallen_cache_fraction: float = 0.25
    rsi_run_above_mps: float = 1.2
    rsi_recovery_window_s: float | None = None
    """Recovery-clip starts only from its fallen frames (the rewards' definition) from which the
    clip itself stands within this many seconds (``sdamp.robot.standing.seconds_to_stand``, with
    the evaluation's standing test); None: every frame. Decision: the recovery clip is 163 s of
    running, falling, lying and getting up, and only about 5 % of its frames lie within 2 s of a
    get-up, so uniform starts rarely show the policy the end of a get-up, which it must learn
    first (tools/probe_getup.py counts the frames by how soon the clip stands)."""
    rsi_max_self_penetration_m: float | None = 0.005
    """Clip frames in which two of the robot's own collision geoms overlap by more than this are
    never starts (None: every frame may be). Why: the retargeted recovery clip has 11-35 % of its
    fallen frames 0.5-4 s before a get-up with limbs up to 68 mm inside each other; MuJoCo pushes
    them apart at the first step, a kick the policy never meets again (``G1Env.clip_self_penetration``
    measures the overlap)."""
    fallen_cache_path: str = str(sdamp.MOTIONS_DATA_DIR / "fallen_states.npz")
    fallen_cache_generate_count: int = 64
    """States generated on demand when the cache file is missing or stale."""
    fallen_cache_flat_fraction: float = 0.5
    """Share of the cache laid down flat (prone, supine, on a flank, limbs near the default pose)
    instead of dropped from a random orientation (``sdamp.envs.resets.generate_fallen_states``);
    a cache file with another share is stale. Decision: a policy trained on random drops only
    does not get up from lying flat on its chest (docs/env.md)."""
    joint_pos_noise_rad: float = 0.05
    clip_height_offset_m: float = 0.02
    motion_dir: str | None = None
    """LAFAN1 clip folder for reference-state init (None: the motion library's default)."""
    motion_cache_path: str | None = str(sdamp.MOTIONS_DATA_DIR / "motion_features.npz")
    """Feature cache of the motion library (rewritten when stale; None: no cache)."""


@dataclass
class DomainRandCfg:
    """Domain randomization, each with a switch. Model parameters (friction, masses, COM, gains,
    motor strength) are drawn per robot at construction into that robot's own MjModel copy, and
    again at every reset of that robot when ``redraw_per_episode`` is on."""

    redraw_per_episode: bool = False
    """Draw each robot's model parameters anew at every episode start (the paper recipe of issue
    30), instead of once per robot for the whole run (the shipped policy's recipe)."""

    friction: bool = True
    friction_range: Range = (0.4, 1.25)
    link_mass: bool = True
    link_mass_scale_range: Range = (0.9, 1.1)
    base_mass_add_kg: Range = (-1.0, 3.0)
    base_com: bool = True
    base_com_offset_m: Range = (-0.03, 0.03)
    kp_kd: bool = True
    kp_scale_range: Range = (0.9, 1.1)
    kd_scale_range: Range = (0.9, 1.1)
    motor_strength: bool = True
    motor_strength_range: Range = (0.9, 1.1)
    imu_bias: bool = True
    gyro_bias_rad_s: float = 0.05
    gravity_tilt_bias_rad: float = 0.03
    action_latency: bool = True
    action_latency_substeps: tuple[int, int] = (0, 4)
    """Inclusive range of physics substeps the previous target stays applied (0-1 policy step)."""
    pushes: bool = True
    push_interval_s: Range = (5.0, 10.0)
    push_vel_xy_mps: float = 1.0
    strong_push_fraction: float = 0.2
    strong_push_vel_xy_mps: float = 3.0


@dataclass
class EnvCfg:
    """Everything ``G1Env`` needs."""

    sim: SimCfg = field(default_factory=SimCfg)
    observations: ObservationCfg = field(default_factory=ObservationCfg)
    commands: CommandCfg = field(default_factory=CommandCfg)
    rewards: RewardCfg = field(default_factory=RewardCfg)
    terminations: TerminationCfg = field(default_factory=TerminationCfg)
    resets: ResetCfg = field(default_factory=ResetCfg)
    domain_rand: DomainRandCfg = field(default_factory=DomainRandCfg)
    fall_curriculum: FallCurriculumCfg = field(default_factory=FallCurriculumCfg)
    assist: GetUpAssistCfg = field(default_factory=GetUpAssistCfg)

    def policy_terms(self) -> tuple[ObsTermCfg, ...]:
        """The policy and critic frame terms: ``observations.terms`` plus ``gait_phase`` when
        ``observations.gait_clock`` is on."""
        o = self.observations
        return tuple(o.terms) + ((ObsTermCfg("gait_phase"),) if o.gait_clock else ())

    def to_dict(self) -> dict:
        """Plain nested dict (for logging with the run)."""
        return dataclasses.asdict(self)

    def validate(self) -> "EnvCfg":
        """Check every field, section by section (``_SECTION_CHECKS``); raise ConfigError naming
        the first bad one. Returns self.

        Term names (and the scale lengths that depend on a term's dim) are the env's registries'
        to check: ``sdamp.envs.check_env_cfg`` runs this and then those checks."""
        for check in _SECTION_CHECKS:
            check(self)
        return self


def _check_sim(cfg: EnvCfg) -> None:
    """The ``sim`` section."""
    s = cfg.sim
    if not Path(s.scene_path).is_file():
        raise ConfigError(f"sim.scene_path: {s.scene_path} is not a file")
    for name in ("num_envs", "num_threads", "decimation"):
        v = getattr(s, name)
        if not isinstance(v, int) or v < (0 if name == "num_threads" else 1):
            raise ConfigError(f"sim.{name}: {v!r} must be a positive integer")
    _check_positive("sim.sim_dt_s", s.sim_dt_s)
    _check_positive("sim.episode_length_s", s.episode_length_s)
    if s.action_clip is not None:
        _check_positive("sim.action_clip", s.action_clip)
    try:
        check_training_seed(s.seed, "sim.seed")
        check_training_seed(s.seed + 1, "sim.seed + 1 (the fallen cache's seed)")
    except ValueError as e:
        raise ConfigError(str(e)) from None


def _check_observations(cfg: EnvCfg) -> None:
    """The ``observations`` section."""
    o = cfg.observations
    if not o.terms:
        raise ConfigError("observations.terms: empty")
    for i, t in enumerate(o.terms):
        if t.clip is not None:
            _check_positive(f"observations.terms[{i}].clip ({t.name})", t.clip)
        if t.noise < 0:
            raise ConfigError(f"observations.terms[{i}].noise ({t.name}): {t.noise} < 0")
    if len({t.name for t in o.terms}) != len(o.terms):
        raise ConfigError("observations.terms: a term is listed twice")
    for name in ("history_length", "critic_history_length"):
        if getattr(o, name) < 1:
            raise ConfigError(f"observations.{name}: must be >= 1")
    if any(t.name == "gait_phase" for t in o.terms):
        raise ConfigError("observations.terms: gait_phase cannot be listed here; set observations.gait_clock = True")
    _check_positive("observations.gait_period_s", o.gait_period_s)
    if o.gait_period_fast_s is not None:
        _check_positive("observations.gait_period_fast_s", o.gait_period_fast_s)
    _check_speed_ramp("observations.gait_period_speeds_mps", o.gait_period_speeds_mps)


def _check_commands(cfg: EnvCfg) -> None:
    """The ``commands`` section."""
    c = cfg.commands
    for mode in ("normal", "fast"):
        for ax in ("vx", "vy", "wz"):
            _check_range(f"commands.{mode}.{ax}", getattr(getattr(c, mode), ax), allow_point=(ax != "vx"))
    _check_fraction("commands.zero_fraction", c.zero_fraction)
    _check_fraction("commands.fast_top_fraction", c.fast_top_fraction)
    _check_range("commands.fast_top_vx", c.fast_top_vx)
    _check_fraction("commands.fast_back_fraction", c.fast_back_fraction)
    _check_range("commands.fast_back_vx", c.fast_back_vx)
    # only a band in use must sit inside the fast range: narrowing fast.vx needs no band edit
    for band in ("top", "back"):
        frac, vx = getattr(c, f"fast_{band}_fraction"), getattr(c, f"fast_{band}_vx")
        if frac > 0 and not (c.fast.vx[0] <= vx[0] and vx[1] <= c.fast.vx[1]):
            raise ConfigError(f"commands.fast_{band}_vx: {tuple(vx)} is not inside commands.fast.vx {tuple(c.fast.vx)}")
    if c.fast_top_fraction + c.fast_back_fraction > 1.0:
        raise ConfigError(f"commands.fast_back_fraction: {c.fast_back_fraction} plus commands.fast_top_fraction "
                          f"{c.fast_top_fraction} is more than 1")
    _check_range("commands.resample_interval_s", c.resample_interval_s, allow_point=True)
    _check_positive("commands.resample_interval_s[0]", c.resample_interval_s[0])
    cu = c.curriculum
    _check_fraction("commands.curriculum.initial_level", cu.initial_level)
    _check_fraction("commands.curriculum.fast_probability_max", cu.fast_probability_max)
    _check_fraction("commands.curriculum.ema_decay", cu.ema_decay)
    _check_positive("commands.curriculum.level_step", cu.level_step)
    _check_positive("commands.curriculum.update_interval_steps", cu.update_interval_steps)
    if cu.error_to_retreat_mps < cu.error_to_advance_mps:
        raise ConfigError("commands.curriculum.error_to_retreat_mps: must be >= error_to_advance_mps")


def _check_rewards(cfg: EnvCfg) -> None:
    """The ``rewards`` section."""
    r, o = cfg.rewards, cfg.observations
    if not r.weights:
        raise ConfigError("rewards.weights: empty")
    for name, w in r.weights.items():
        if not isinstance(w, (int, float)) or not math.isfinite(w):
            raise ConfigError(f"rewards.weights[{name!r}]: weight {w!r} is not a finite number")
    for name in ("tracking_sigma_lin", "tracking_sigma_ang", "base_height_sigma_m", "fallen_gate_threshold",
                 "fallen_height_m", "feet_air_time_cap_s", "feet_swing_height_m"):
        _check_positive(f"rewards.{name}", getattr(r, name))
    if not (math.isfinite(r.tracking_sigma_lin_rel) and r.tracking_sigma_lin_rel >= 0.0):
        raise ConfigError(f"rewards.tracking_sigma_lin_rel: {r.tracking_sigma_lin_rel} must be a finite number >= 0")
    if not (0.0 < r.gait_stance_fraction < 1.0):
        raise ConfigError(f"rewards.gait_stance_fraction: {r.gait_stance_fraction} is not in (0, 1)")
    if r.gait_stance_fraction_fast is not None and not (0.0 < r.gait_stance_fraction_fast < 1.0):
        raise ConfigError(f"rewards.gait_stance_fraction_fast: {r.gait_stance_fraction_fast} is not in (0, 1)")
    _check_speed_ramp("rewards.gait_stance_speeds_mps", r.gait_stance_speeds_mps)
    if not o.gait_clock and any(n in r.weights for n in ("gait_contact", "gait_force", "gait_double_support",
                                                  "feet_swing_height")):
        raise ConfigError("rewards.weights: gait_contact, gait_force, gait_double_support and feet_swing_height need "
                          "observations.gait_clock = True "
                          "(the policy must see the clock it is paid to follow)")


def _check_terminations(cfg: EnvCfg) -> None:
    """The ``terminations`` section."""
    t = cfg.terminations
    if t.long_down_s is not None:
        _check_positive("terminations.long_down_s", t.long_down_s)
    _check_positive("terminations.max_joint_vel_rad_s", t.max_joint_vel_rad_s)
    _check_positive("terminations.max_base_lin_vel_mps", t.max_base_lin_vel_mps)


def _check_resets(cfg: EnvCfg) -> None:
    """The ``resets`` section."""
    rs = cfg.resets
    fr = {f: getattr(rs, f) for f in ("standing_fraction", "rsi_locomotion_fraction", "rsi_recovery_fraction", "fallen_cache_fraction")}
    for f, v in fr.items():
        _check_fraction(f"resets.{f}", v)
    if abs(sum(fr.values()) - 1.0) > 1e-9:
        raise ConfigError(f"resets: fractions {fr} sum to {sum(fr.values())}, not 1")
    if rs.rsi_recovery_window_s is not None:
        _check_positive("resets.rsi_recovery_window_s", rs.rsi_recovery_window_s)
    if rs.rsi_max_self_penetration_m is not None:
        _check_positive("resets.rsi_max_self_penetration_m", rs.rsi_max_self_penetration_m)
    if rs.fallen_cache_generate_count < 1:
        raise ConfigError("resets.fallen_cache_generate_count: must be >= 1")
    _check_fraction("resets.fallen_cache_flat_fraction", rs.fallen_cache_flat_fraction)


def _check_fall_curriculum(cfg: EnvCfg) -> None:
    """The ``fall_curriculum`` section."""
    fc = cfg.fall_curriculum
    _check_fraction("fall_curriculum.initial_level", fc.initial_level)
    _check_range("fall_curriculum.long_down_s", fc.long_down_s, allow_point=True)
    _check_positive("fall_curriculum.long_down_s[0]", fc.long_down_s[0])
    _check_range("fall_curriculum.fallen_start_fraction", fc.fallen_start_fraction, allow_point=True)
    for i, v in enumerate(fc.fallen_start_fraction):
        _check_fraction(f"fall_curriculum.fallen_start_fraction[{i}]", v)
    _check_positive("fall_curriculum.falls_per_s_to_advance", fc.falls_per_s_to_advance)
    if fc.falls_per_s_to_retreat < fc.falls_per_s_to_advance:
        raise ConfigError("fall_curriculum.falls_per_s_to_retreat: must be >= falls_per_s_to_advance")
    _check_positive("fall_curriculum.level_step", fc.level_step)
    _check_positive("fall_curriculum.update_interval_steps", fc.update_interval_steps)
    _check_fraction("fall_curriculum.ema_decay", fc.ema_decay)


def _check_assist(cfg: EnvCfg) -> None:
    """The ``assist`` section."""
    a = cfg.assist
    _check_positive("assist.force_body_weight", a.force_body_weight)
    _check_fraction("assist.initial_level", a.initial_level)
    _check_positive("assist.since_fallen_s", a.since_fallen_s)
    if not 0.0 < a.torso_tilt_max_deg <= 180.0:
        raise ConfigError(f"assist.torso_tilt_max_deg: {a.torso_tilt_max_deg!r} must be in (0, 180]")
    _check_positive("assist.release_height_frac", a.release_height_frac)
    _check_positive("assist.stand_hold_s", a.stand_hold_s)
    _check_fraction("assist.success_to_lower", a.success_to_lower)
    _check_fraction("assist.success_to_raise", a.success_to_raise)
    if a.success_to_raise > a.success_to_lower:
        raise ConfigError("assist.success_to_raise: must be <= success_to_lower")
    _check_positive("assist.level_step", a.level_step)
    _check_positive("assist.update_interval_steps", a.update_interval_steps)
    _check_fraction("assist.ema_decay", a.ema_decay)


def _check_domain_rand(cfg: EnvCfg) -> None:
    """The ``domain_rand`` section."""
    d, s = cfg.domain_rand, cfg.sim
    for name in ("friction_range", "link_mass_scale_range", "base_mass_add_kg", "base_com_offset_m",
                 "kp_scale_range", "kd_scale_range", "motor_strength_range", "push_interval_s"):
        _check_range(f"domain_rand.{name}", getattr(d, name), allow_point=True)
    for name in ("friction_range", "link_mass_scale_range", "kp_scale_range", "kd_scale_range", "motor_strength_range"):
        _check_positive(f"domain_rand.{name}[0]", getattr(d, name)[0])
    _check_positive("domain_rand.push_interval_s[0]", d.push_interval_s[0])
    lo, hi = d.action_latency_substeps
    if not (0 <= lo <= hi <= s.decimation):
        raise ConfigError(f"domain_rand.action_latency_substeps: {d.action_latency_substeps} not within 0..sim.decimation={s.decimation}")
    _check_fraction("domain_rand.strong_push_fraction", d.strong_push_fraction)


_SECTION_CHECKS = (_check_sim, _check_observations, _check_commands, _check_rewards, _check_terminations,
                   _check_resets, _check_fall_curriculum, _check_assist, _check_domain_rand)
"""``EnvCfg.validate``'s checks, in the order of the config's sections."""
