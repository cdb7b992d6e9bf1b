"""Task reward terms of the paper's eq. 1, as pure batched functions registered by name.

    R = w_v R_cmd + w_s R_smooth + w_p R_posture - w_e C_energy - w_f C_fall

Group of each term (``REWARD_GROUPS``): R_cmd = track_lin_vel_xy, track_ang_vel_z (counted only
while upright) feet_air_time, gait_contact, gait_force, gait_double_support and feet_swing_height (stepping
when commanded to move, the last four following the gait clock; off by default); R_smooth = action_rate, joint_acc; R_posture = upright, base_height, default_pose
(upright only) and, while fallen, recovery_height (pelvis and head height), recovery_upright and
recovery_upright_lifted (uprightness times pelvis height) and recovery_torso_up (the torso's
uprightness times head height), the last two off by default, orientation (|g_xy|^2, a cost,
upright only, off by default) and stand_still (joint speeds at a zero command, a cost, off by
default); R_smooth also lin_vel_z and ang_vel_xy (pelvis vertical speed and
roll/pitch rates, costs, upright only, off by default);
C_energy = energy (|tau * qdot|), torque_sq and torque_load ((tau / limit)^2, off by default); C_fall = fallen (every fallen step) and fall_event
(the step a robot falls). Functions return the raw quantity (costs are positive); the sign and
size come from the weights in ``RewardCfg.weights``. Values are per policy step, NOT multiplied by
dt (config/env_cfg.py explains the footing shared with the AMP reward).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from sdamp.robot import g1
from sdamp.robot.gate import gate_signal
from sdamp.envs.observations import speed_ramp


@dataclass
class RewardInputs:
    """Batched quantities after a policy step. Joint arrays in g1.JOINT_NAMES order.

    Attributes:
        commands: (N, 3) vx, vy (m/s, body frame), wz (rad/s).
        base_lin_vel_b: (N, 3) pelvis linear velocity, pelvis frame, m/s.
        base_ang_vel_b: (N, 3) pelvis angular velocity, pelvis frame, rad/s.
        gravity_b: (N, 3) unit gravity in the pelvis frame.
        base_height: (N,) pelvis height above the floor, m.  head_height: (N,) m.
        joint_pos, joint_vel: (N, 29) rad, rad/s.  joint_acc: (N, 29) rad/s^2 (last substep).
        action, last_action: (N, 29) raw policy actions of this and the previous step.
        torque: (N, S, 29) actuator torques of each substep, N m.  joint_vel_sub: (N, S, 29)
            joint velocities at the start of each substep.
        fallen, was_fallen: (N,) bool, now and after the previous step.
        default_joint_pos: (29,) rad.  base_height_target, head_height_target: m.
        touchdown_air_time: (N, 2) left/right foot: the time it was off the ground (s) when it
            touched down at this step, 0 for a foot that did not touch down now.
        gait_phase: (N,) the gait clock's phase in [0, 1) after this step (left leg).
        contact: (N, 2) left/right foot touching the ground (0/1).
        foot_clearance: (N, 2) height of each foot body origin above its height when standing, m.
        foot_force: (N, 2) each foot's touch sensor (normal force, N) at the last substep.
        contact_sub: (N, S, 2) left/right foot touching the ground (0/1) at each of the step's
            S physics substeps (the touch sensor of the state before each substep).
        body_weight: the nominal robot's weight m g, N.
        torso_up_z: (N,) world z component of the torso's z axis (1 upright, 0 lying).
    """

    commands: np.ndarray
    base_lin_vel_b: np.ndarray
    base_ang_vel_b: np.ndarray
    gravity_b: np.ndarray
    base_height: np.ndarray
    head_height: np.ndarray
    joint_pos: np.ndarray
    joint_vel: np.ndarray
    joint_acc: np.ndarray
    action: np.ndarray
    last_action: np.ndarray
    torque: np.ndarray
    joint_vel_sub: np.ndarray
    fallen: np.ndarray
    was_fallen: np.ndarray
    default_joint_pos: np.ndarray
    base_height_target: float
    head_height_target: float
    touchdown_air_time: np.ndarray | None = None
    gait_phase: np.ndarray | None = None
    contact: np.ndarray | None = None
    foot_clearance: np.ndarray | None = None
    foot_force: np.ndarray | None = None
    contact_sub: np.ndarray | None = None
    body_weight: float = 0.0
    torso_up_z: np.ndarray | None = None


def is_fallen(gravity_b: np.ndarray, base_height: np.ndarray, gate_threshold: float, min_height_m: float) -> np.ndarray:
    """Fallen = |g_z + 1| > gate_threshold or pelvis below min_height_m. Shapes: (N, 3), (N,) -> (N,) bool."""
    return (gate_signal(gravity_b[:, 2]) > gate_threshold) | (base_height < min_height_m)


def track_lin_vel_xy(x: RewardInputs, cfg) -> np.ndarray:
    """exp(-|v_cmd_xy - v_xy|^2 / sigma^2) while upright, else 0. In [0, 1]. sigma is
    max(tracking_sigma_lin, tracking_sigma_lin_rel x |v_cmd_xy|): a fixed sigma with the default 0."""
    e = np.sum((x.commands[:, :2] - x.base_lin_vel_b[:, :2]) ** 2, axis=1)
    sigma = np.maximum(cfg.tracking_sigma_lin, cfg.tracking_sigma_lin_rel * np.linalg.norm(x.commands[:, :2], axis=1))
    return np.exp(-e / sigma**2) * ~x.fallen


def track_ang_vel_z(x: RewardInputs, cfg) -> np.ndarray:
    """exp(-(wz_cmd - wz)^2 / sigma^2) while upright, else 0. In [0, 1]."""
    e = (x.commands[:, 2] - x.base_ang_vel_b[:, 2]) ** 2
    return np.exp(-e / cfg.tracking_sigma_ang**2) * ~x.fallen


def action_rate(x: RewardInputs, cfg) -> np.ndarray:
    """|a_t - a_{t-1}|^2 (cost)."""
    return np.sum((x.action - x.last_action) ** 2, axis=1)


def joint_acc(x: RewardInputs, cfg) -> np.ndarray:
    """|qddot|^2, rad^2/s^4 (cost)."""
    return np.sum(x.joint_acc**2, axis=1)


def upright(x: RewardInputs, cfg) -> np.ndarray:
    """(1 - g_z) / 2: 1 upright, 0.5 lying, 0 upside down."""
    return 0.5 * (1.0 - x.gravity_b[:, 2])


def base_height(x: RewardInputs, cfg) -> np.ndarray:
    """exp(-(h - h_target)^2 / sigma^2) while upright, else 0."""
    return np.exp(-((x.base_height - x.base_height_target) ** 2) / cfg.base_height_sigma_m**2) * ~x.fallen


def default_pose(x: RewardInputs, cfg) -> np.ndarray:
    """|q - q_default|^2 while upright (cost; mild regularizer)."""
    return np.sum((x.joint_pos - x.default_joint_pos) ** 2, axis=1) * ~x.fallen


def recovery_height(x: RewardInputs, cfg) -> np.ndarray:
    """While fallen: mean of pelvis and head height as fractions of standing, clipped to [0, 1]."""
    h = 0.5 * (np.clip(x.base_height / x.base_height_target, 0.0, 1.0) + np.clip(x.head_height / x.head_height_target, 0.0, 1.0))
    return h * x.fallen


def recovery_upright(x: RewardInputs, cfg) -> np.ndarray:
    """While fallen: uprightness (1 - g_z) / 2."""
    return 0.5 * (1.0 - x.gravity_b[:, 2]) * x.fallen


def recovery_upright_lifted(x: RewardInputs, cfg) -> np.ndarray:
    """While fallen: uprightness (1 - g_z) / 2 times the pelvis height as a fraction of standing,
    clipped to [0, 1]. ``recovery_upright`` pays its most to a robot whose pelvis is upright on the
    floor, a local optimum that training on it finds (docs/training.md: the policy sits up;
    tools/probe_getup.py: robots rest with the pelvis 0.15 m high, |g_z + 1| < 0.2). This one pays
    that a fifth, and uprightness in proportion to how far up the pelvis is."""
    up = 0.5 * (1.0 - x.gravity_b[:, 2])
    return up * np.clip(x.base_height / x.base_height_target, 0.0, 1.0) * x.fallen


def recovery_torso_up(x: RewardInputs, cfg) -> np.ndarray:
    """While fallen: the torso's uprightness (1 + z_torso . z_world) / 2 times the head height as a
    fraction of standing, clipped to [0, 1]. Both read the torso, not the pelvis: a robot can lie
    with the torso 76 deg from vertical and the waist at its pitch, roll and yaw limits, which
    props the pelvis up to 35 deg (tools/probe_getup.py shows such robots), so the pelvis-based
    ``recovery_upright`` and ``recovery_upright_lifted`` pay a pose that is lying. Sitting up for
    real (torso upright, head at about half its standing height) pays half; that lying pose 0.15."""
    _need(x, "recovery_torso_up", "torso_up_z")
    up = 0.5 * (1.0 + x.torso_up_z)
    return up * np.clip(x.head_height / x.head_height_target, 0.0, 1.0) * x.fallen


def lin_vel_z(x: RewardInputs, cfg) -> np.ndarray:
    """v_z^2 of the pelvis in its own frame, (m/s)^2, while upright (cost; legged_gym's term).
    Upright only: a robot getting up must move up. Without this cost robots rising from the
    recovery clip's last frames shoot up to 0.84-0.87 m (standing: 0.76 m) in 0.4 s, about
    1.2 m/s upwards, and fall within a second (tools/probe_getup.py traces them)."""
    return x.base_lin_vel_b[:, 2] ** 2 * ~x.fallen


def ang_vel_xy(x: RewardInputs, cfg) -> np.ndarray:
    """|w_xy|^2 of the pelvis (roll and pitch rates, pelvis frame), (rad/s)^2, while upright
    (cost; legged_gym's term): no rocking, no toppling."""
    return np.sum(x.base_ang_vel_b[:, :2] ** 2, axis=1) * ~x.fallen


def orientation(x: RewardInputs, cfg) -> np.ndarray:
    """|g_xy|^2 (projected gravity in the pelvis frame), sin^2 of the tilt, while upright (cost;
    legged_gym's term). ``upright`` pays (1 - g_z) / 2, which changes by only 0.07 between 0 and
    30 deg of tilt; this costs 0.25 at 30 deg."""
    return np.sum(x.gravity_b[:, :2] ** 2, axis=1) * ~x.fallen


def stand_still(x: RewardInputs, cfg) -> np.ndarray:
    """|qdot|^2 of all 29 joints, (rad/s)^2, while upright and not commanded to move (|v_cmd_xy|
    <= 0.1 m/s and |wz_cmd| <= 0.1 rad/s; cost, off by default): at a zero command, hold still.
    Why: issue 30's standing target (both feet down >= 0.9 of the time at a zero command) is missed
    by every paper-recipe policy (``g1_paper``: 0.20-0.31), which steps in place at its walking
    cadence; the tracking kernel pays stepping on the spot as much as standing. Not a gait term:
    it reads no clock, contact or air time, only how fast the joints move when told to stay, so
    balance steps cost their joint speed like any other motion."""
    return np.sum(x.joint_vel**2, axis=1) * ~commanded(x.commands) * ~x.fallen


def energy(x: RewardInputs, cfg) -> np.ndarray:
    """Mechanical power sum |tau * qdot| averaged over the substeps, W (cost)."""
    return np.mean(np.sum(np.abs(x.torque * x.joint_vel_sub), axis=2), axis=1)


def torque_sq(x: RewardInputs, cfg) -> np.ndarray:
    """sum tau^2 averaged over the substeps, N^2 m^2 (cost)."""
    return np.mean(np.sum(x.torque**2, axis=2), axis=1)


def torque_load(x: RewardInputs, cfg) -> np.ndarray:
    """sum (tau / effort limit)^2 averaged over the substeps (cost, dimensionless): the load of the
    release target (a joint's |tau| / limit), squared so the heaviest joint costs most. Unlike
    ``torque_sq`` it weighs an arm's 25 N m motor as much as a knee's 139 N m one, so a shoulder
    roll held against the torso at 0.8 of its limit costs 0.64, a knee at 0.2 costs 0.04."""
    return np.mean(np.sum((x.torque / g1.EFFORT_LIMIT) ** 2, axis=2), axis=1)


def commanded(commands: np.ndarray) -> np.ndarray:
    """(N,) bool: told to move (|v_cmd_xy| > 0.1 m/s or |wz_cmd| > 0.1 rad/s)."""
    return (np.linalg.norm(commands[:, :2], axis=1) > 0.1) | (np.abs(commands[:, 2]) > 0.1)


def _need(x: RewardInputs, term: str, *fields: str) -> None:
    for f in fields:
        if getattr(x, f) is None:
            raise ValueError(f"{term}: RewardInputs.{f} not given")


def feet_air_time(x: RewardInputs, cfg) -> np.ndarray:
    """Sum over the feet touching down at this step of min(air time, cap), s; only while upright
    and commanded to move (|v_cmd_xy| > 0.1 m/s or |wz_cmd| > 0.1 rad/s), else 0. Every step
    pays, a long one more, standing pays nothing: the incentive to leave the standing-still
    optimum (``sdamp.config.train_cfg.full``: why). No offset (unlike legged_gym's
    air_time - 0.5): from a robot that stands, the first steps are short, and an offset would make
    them cost."""
    _need(x, "feet_air_time", "touchdown_air_time")
    t = np.minimum(x.touchdown_air_time, cfg.feet_air_time_cap_s)
    return np.sum(t, axis=1) * commanded(x.commands) * ~x.fallen


def stance_mask(commands: np.ndarray, gait_phase: np.ndarray, stance_fraction) -> np.ndarray:
    """(N, 2) bool: where each foot should be on the ground. Commanded to move, the left foot's
    phase is the clock's, the right's half a cycle later, and a foot stands while its phase is
    below ``stance_fraction`` (a number, or (N,) per robot); at a zero command both feet stand
    (decision: stand still when told to, so the clock never makes a standing robot march)."""
    phase = (gait_phase[:, None] + np.array([0.0, 0.5])) % 1.0
    return (phase < np.reshape(stance_fraction, (-1, 1))) | ~commanded(commands)[:, None]


def stance_fraction(commands: np.ndarray, cfg) -> np.ndarray:
    """(N,) share of the gait cycle each foot should stand: ``gait_stance_fraction`` up to a
    command speed |v_cmd,xy| of ``gait_stance_speeds_mps[0]``, ``gait_stance_fraction_fast`` from
    ``gait_stance_speeds_mps[1]``, linear between; ``gait_stance_fraction`` at every speed when
    ``gait_stance_fraction_fast`` is None (the default). Below 0.5 both feet are off the ground
    for part of each step: a flight phase. Decision: with a fixed 0.55 the clock asks for a walk
    at every speed (10 % double support, no flight), and a policy trained with it walks at
    about 1.44 m/s under a 3.0 m/s command; the retargeted run clip stands each foot 26-29 % of
    its 0.78 s cycle at 1.8-2.5 m/s (measured from its foot heights; docs/env.md)."""
    f = np.full(commands.shape[0], float(cfg.gait_stance_fraction))
    if cfg.gait_stance_fraction_fast is None:
        return f
    u = speed_ramp(np.hypot(commands[:, 0], commands[:, 1]), cfg.gait_stance_speeds_mps)
    return f + u * (cfg.gait_stance_fraction_fast - f)


def gait_stance(x: RewardInputs, cfg) -> np.ndarray:
    """``stance_mask`` of this step (``stance_fraction`` of each robot's command)."""
    return stance_mask(x.commands, x.gait_phase, stance_fraction(x.commands, cfg))


def gait_contact(x: RewardInputs, cfg) -> np.ndarray:
    """Number of feet (0-2) whose contact matches ``gait_stance``, while upright, else 0: the
    stepping prior of a gait clock (unitree_rl_gym's contact reward for its bipeds)."""
    _need(x, "gait_contact", "gait_phase", "contact")
    match = (x.contact > 0.5) == gait_stance(x, cfg)
    return np.sum(match, axis=1) * ~x.fallen


def gait_force(x: RewardInputs, cfg) -> np.ndarray:
    """The dense companion of ``gait_contact``, while upright: per foot, its load
    l = clip(force / (m g / 2), 0, 1) where ``gait_stance`` says stand and 1 - l where it says
    swing; summed over both feet, in [0, 2]. Standing square on both feet scores 1 per standing
    foot and 0 per swinging one, as gait_contact does; but shifting weight towards the stance
    foot already pays, where gait_contact pays only once the swing foot is off the ground (the
    periodic force reward of Siekmann et al. 2021, "Sim-to-real learning of all common bipedal
    gaits via periodic reward composition")."""
    _need(x, "gait_force", "gait_phase", "foot_force")
    load = np.clip(x.foot_force / (0.5 * x.body_weight), 0.0, 1.0)
    stance = gait_stance(x, cfg)
    return np.sum(np.where(stance, load, 1.0 - load), axis=1) * ~x.fallen


def gait_double_support(x: RewardInputs, cfg) -> np.ndarray:
    """Share (0-1) of this step's physics substeps with both feet on the ground, counted only
    while commanded to move, upright, and the clock (``gait_stance``) wants both feet down.
    Why: ``gait_contact`` and ``gait_force`` see the feet once per policy step (50 Hz), and a
    policy trained on them can lift its trailing foot between two samples (double support at
    1 m/s: 9.7 % read at 50 Hz, 7.4 % at the physics rate; policies/g1_unified/training_log.md).
    This term pays for the double support the clock asks for at the rate the evaluation measures
    it (``sdamp.eval.metrics.gait_stats``). At a zero command it pays nothing (standing is not
    walking)."""
    _need(x, "gait_double_support", "gait_phase", "contact_sub")
    both_sub = np.mean(np.all(x.contact_sub > 0.5, axis=2), axis=1)
    both_stance = np.all(gait_stance(x, cfg), axis=1)
    return both_sub * both_stance * commanded(x.commands) * ~x.fallen


def feet_swing_height(x: RewardInputs, cfg) -> np.ndarray:
    """Sum over the feet off the ground of (clearance - feet_swing_height_m)^2, m^2, while upright
    and commanded to move (cost): lift a swinging foot, do not shuffle it."""
    _need(x, "feet_swing_height", "contact", "foot_clearance")
    err = (x.foot_clearance - cfg.feet_swing_height_m) ** 2 * (x.contact < 0.5)
    return np.sum(err, axis=1) * commanded(x.commands) * ~x.fallen


def fallen(x: RewardInputs, cfg) -> np.ndarray:
    """1 while fallen (cost)."""
    return x.fallen.astype(np.float64)


def fall_event(x: RewardInputs, cfg) -> np.ndarray:
    """1 on the step a robot goes from upright to fallen (cost)."""
    return (x.fallen & ~x.was_fallen).astype(np.float64)


REWARD_TERMS: dict[str, Callable[[RewardInputs, object], np.ndarray]] = {
    "track_lin_vel_xy": track_lin_vel_xy,
    "track_ang_vel_z": track_ang_vel_z,
    "action_rate": action_rate,
    "joint_acc": joint_acc,
    "upright": upright,
    "base_height": base_height,
    "default_pose": default_pose,
    "recovery_height": recovery_height,
    "recovery_upright": recovery_upright,
    "recovery_upright_lifted": recovery_upright_lifted,
    "recovery_torso_up": recovery_torso_up,
    "lin_vel_z": lin_vel_z,
    "ang_vel_xy": ang_vel_xy,
    "orientation": orientation,
    "stand_still": stand_still,
    "energy": energy,
    "torque_sq": torque_sq,
    "torque_load": torque_load,
    "fallen": fallen,
    "fall_event": fall_event,
    "feet_air_time": feet_air_time,
    "gait_contact": gait_contact,
    "gait_force": gait_force,
    "gait_double_support": gait_double_support,
    "feet_swing_height": feet_swing_height,
}
"""Registry: name -> function (RewardInputs, RewardCfg) -> (N,)."""

REWARD_GROUPS: dict[str, str] = {
    "track_lin_vel_xy": "R_cmd", "track_ang_vel_z": "R_cmd",
    "action_rate": "R_smooth", "joint_acc": "R_smooth",
    "upright": "R_posture", "base_height": "R_posture", "default_pose": "R_posture",
    "recovery_height": "R_posture", "recovery_upright": "R_posture", "recovery_upright_lifted": "R_posture",
    "recovery_torso_up": "R_posture", "orientation": "R_posture", "stand_still": "R_posture",
    "lin_vel_z": "R_smooth", "ang_vel_xy": "R_smooth",
    "energy": "C_energy", "torque_sq": "C_energy", "torque_load": "C_energy",
    "fallen": "C_fall", "fall_event": "C_fall",
    "feet_air_time": "R_cmd", "gait_contact": "R_cmd", "gait_force": "R_cmd",
    "gait_double_support": "R_cmd", "feet_swing_height": "R_cmd",
}


class RewardManager:
    """Weighted sum of the registered terms named in ``cfg.weights`` (validated by EnvCfg)."""

    def __init__(self, cfg):
        self.cfg = cfg
        self.terms = [(n, REWARD_TERMS[n], float(w)) for n, w in cfg.weights.items()]

    def compute(self, x: RewardInputs) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Returns (total (N,), per-term weighted values {name: (N,)})."""
        parts = {n: w * fn(x, self.cfg) for n, fn, w in self.terms}
        total = np.sum(np.stack(list(parts.values())), axis=0)
        return total, parts
