"""The scenario suites of the evaluation (issue 7): what each trial starts from and what the
operator does when. Backend-independent; a backend turns a Scenario into a Rollout.

Time zero of a scenario is the moment the policy takes over (python backend: the first policy
step; cpp backend: g1_fsm entering POLICY). Commands are step changes of the operator's set
point; the controller clamps them to the active mode's range (and g1_fsm rate-limits them).

Seeds: every trial gets its own seed from ``numpy.random.SeedSequence([seed, EVAL_STREAM, kind,
index])``. The extra word EVAL_STREAM keeps these streams apart from anything training draws
from a plain integer seed, so evaluation poses are held out from training's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from sdamp.eval.conditions import NOMINAL, PlantConditions, draw
from sdamp.robot import deploy
from sdamp.robot.standing import CriteriaCfg

EVAL_STREAM = 0x5DA3E7A1
START_POSES = ("supine", "prone", "side", "random")
KIND_IDS = {"tracking": 1, "recovery": 2, "sequence": 3, "push": 4, "demo": 5}


@dataclass(frozen=True)
class CommandStep:
    """From t_s on, the operator moves the set point to (vx, vy, wz) (m/s, m/s, rad/s, body
    frame) at the rates RAMP_RATE (below g1_fsm's rate limit, so g1_fsm passes the ramp through
    unchanged and both backends give the policy the same command), in fast mode or not (the mode
    switches at t_s)."""

    t_s: float
    vx: float
    vy: float = 0.0
    wz: float = 0.0
    fast: bool = False


RAMP_SHARE = 0.8
"""The operator's ramps run at this share of g1_fsm's rate limit (``deploy.FSM_RATE_LIMIT``)."""
RAMP_RATE = tuple(RAMP_SHARE * r for r in deploy.FSM_RATE_LIMIT)
"""Rates of the set point's ramps (vx, vy, wz): m/s^2, m/s^2, rad/s^2."""


def ramp_time_s(a: tuple[float, float, float], b: tuple[float, float, float]) -> float:
    """Time the set point needs from a to b at RAMP_RATE, s."""
    return max(abs(y - x) / r for x, y, r in zip(a, b, RAMP_RATE))


@dataclass(frozen=True)
class Push:
    """An impulse on the pelvis at t_s, world frame, N s (g1_sim applies it over one substep)."""

    t_s: float
    impulse_w: tuple[float, float, float]


@dataclass(frozen=True)
class Window:
    """A command window for tracking and gait: [t0_s, t1_s) at target (vx, vy, wz)."""

    t0_s: float
    t1_s: float
    target: tuple[float, float, float]
    mode: str


@dataclass(frozen=True)
class Scenario:
    """One trial.

    Attributes:
        name: unique within a suite, e.g. ``recovery_prone_003``.
        kind: tracking, recovery, sequence, push or demo.
        start: stand, supine, prone, side or random (startpose.set_start_pose).
        seed: the trial's own seed (random fallen pose, settle pushes).
        duration_s: policy time, s.
        commands: operator set points, sorted by time; the first at t = 0.
        pushes: impulses during the trial, sorted by time.
        windows: tracking/gait windows (tracking kind only).
        settle_pushes: impulses (t_s from the reset, world N s) while the robot settles limp
            before the policy starts (fallen starts; they make trials from one reset differ).
        plant: the trial's plant conditions (``sdamp.eval.conditions``; nominal by default).
        pose: a start pose of the bank (``sdamp.eval.posebank.Pose``: family, base_pos_w,
            base_quat_wxyz, joint_pos in motor order) for ``start == "bank"``; None otherwise.
    """

    name: str
    kind: str
    start: str
    seed: int
    duration_s: float
    commands: tuple[CommandStep, ...]
    pushes: tuple[Push, ...] = ()
    windows: tuple[Window, ...] = ()
    settle_pushes: tuple[Push, ...] = ()
    plant: PlantConditions = NOMINAL
    pose: object | None = None

    @property
    def settle_s(self) -> float:
        """Time from the reset to the policy start, s: STAND_HOLD_S holding the default pose with
        the stand gains for a standing start, FALL_SETTLE_S limp (damping) for a fallen one."""
        return STAND_HOLD_S if self.start == "stand" else FALL_SETTLE_S

    def command_at(self, t_s: float) -> tuple[float, float, float, bool]:
        """(vx, vy, wz, fast) the operator asks for at t_s (ramps at RAMP_RATE)."""
        cur = (0.0, 0.0, 0.0)
        fast = False
        for c in self.commands:
            if c.t_s > t_s + 1e-9:
                break
            tau = t_s - c.t_s
            cur = tuple(x + math.copysign(min(abs(y - x), r * tau), y - x)
                        for x, y, r in zip(cur, (c.vx, c.vy, c.wz), RAMP_RATE))
            fast = c.fast
        return (*cur, fast)


@dataclass(frozen=True)
class SuiteCfg:
    """Sizes of a suite. See docs/eval.md for the reasoning.

    recovery_duration_s is the criteria's stand_horizon_s plus RECOVERY_MARGIN_S (a few policy
    steps), so a hold that ends exactly at the horizon is still seen (standing.time_to_stand
    applies the horizon itself).
    """

    name: str
    track_window_s: float
    recovery_trials: int
    recovery_duration_s: float
    sequence_trials: int
    push_impulses_ns: tuple[float, ...]
    push_directions_deg: tuple[float, ...]
    push_repeats: int
    bank_per_family: int
    """Start poses per family of the pose bank (the recovery trials when a bank is given)."""
    track_repeats_randomized: int
    """Tracking trials per command under the randomized condition (each its own plant draw)."""


RECOVERY_MARGIN_S = 0.1
_RECOVERY_S = CriteriaCfg().stand_horizon_s + RECOVERY_MARGIN_S

SUITES = {
    "quick": SuiteCfg("quick", track_window_s=5.0, recovery_trials=10,
                      recovery_duration_s=_RECOVERY_S, sequence_trials=1,
                      push_impulses_ns=(10.0, 20.0, 30.0, 40.0), push_directions_deg=(0.0, 90.0),
                      push_repeats=1, bank_per_family=2, track_repeats_randomized=1),
    "full": SuiteCfg("full", track_window_s=10.0, recovery_trials=100,
                     recovery_duration_s=_RECOVERY_S, sequence_trials=10,
                     push_impulses_ns=(10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 80.0, 100.0),
                     push_directions_deg=(0.0, 90.0, 180.0, 270.0), push_repeats=2,
                     bank_per_family=20, track_repeats_randomized=3),
}

FORWARD_NORMAL = (-0.5, 0.0, 0.5, 1.0)
FORWARD_FAST = (-1.5, 1.5, 2.0, 2.5, 3.0)
LATERAL_SPOT = (0.5, -0.5)   # m/s, clipped to the bundle's normal vy range
YAW_SPOT = (1.0, -1.0)       # rad/s, clipped to the bundle's normal wz range
TRACK_LEAD_S = 1.0           # standing still before the command ramp
STAND_HOLD_S = 1.0           # standing start: default pose held with the stand gains first
FALL_SETTLE_S = 2.0          # fallen start: limp on the floor first
SETTLE_PUSH_NS = (5.0, 25.0) # range of the two random horizontal impulses while settling
PUSH_AT_S = 4.0
PUSH_WALK_VX = 1.0
PUSH_PHASE_STEP_S = 0.26     # repeats push later by this much (another gait phase)
PUSH_AFTER_S = 12.0          # time after the push: room to fall and get up again


def trial_seed(seed: int, kind: str, index: int) -> int:
    """The seed of trial ``index`` of ``kind``: a 32-bit word of SeedSequence([seed, EVAL_STREAM,
    kind id, index])."""
    return int(np.random.SeedSequence([int(seed), EVAL_STREAM, KIND_IDS[kind], int(index)]).generate_state(1)[0])


def settle_pushes(seed: int) -> tuple[Push, Push]:
    """Two horizontal impulses (0.2 s and 0.8 s after the reset), magnitude uniform in
    SETTLE_PUSH_NS, direction uniform, drawn from ``seed``."""
    rng = np.random.default_rng(seed)
    out = []
    for t in (0.2, 0.8):
        mag = rng.uniform(*SETTLE_PUSH_NS)
        a = rng.uniform(-math.pi, math.pi)
        out.append(Push(t, (float(mag * math.cos(a)), float(mag * math.sin(a)), 0.0)))
    return tuple(out)


def _clip(x: float, lo_hi) -> float:
    return float(min(max(x, lo_hi[0]), lo_hi[1]))


def sequence_commands(fast_vx: float = 2.5) -> tuple[tuple[CommandStep, ...], float]:
    """The paper's sequence: get up and stand, walk 1 m/s, fast mode, run, walk, stop.

    Returns (commands, duration_s): [0, 10) stand still (get up), 10: ramp to 1.0 m/s,
    15: fast mode on, 16: ramp to fast_vx, 22: ramp back to 1.0 m/s, 24.5: fast mode off,
    27: ramp to 0, end at 31 s.
    """
    return (
        CommandStep(0.0, 0.0),
        CommandStep(10.0, 1.0),
        CommandStep(15.0, 1.0, fast=True),
        CommandStep(16.0, fast_vx, fast=True),
        CommandStep(22.0, 1.0, fast=True),
        CommandStep(24.5, 1.0, fast=False),
        CommandStep(27.0, 0.0),
    ), 31.0


def steady_windows(commands: tuple[CommandStep, ...], duration_s: float) -> list[Window]:
    """The windows of constant set point: from the end of each ramp to the next change of the
    target (a mode switch alone does not end a window). Mode = the mode at the window's start."""
    changes = []
    prev = (0.0, 0.0, 0.0)
    for c in commands:
        tgt = (c.vx, c.vy, c.wz)
        if tgt != prev or not changes:
            changes.append((c.t_s, tgt, prev, c.fast))
        prev = tgt
    out = []
    for i, (t, tgt, before, fast) in enumerate(changes):
        t0 = t + ramp_time_s(before, tgt)
        t1 = changes[i + 1][0] if i + 1 < len(changes) else duration_s
        if t1 > t0:
            out.append(Window(t0, t1, tgt, "fast" if fast else "normal"))
    return out


def _tracking(cfg: SuiteCfg, seed: int, commands_normal: dict, repeats: int) -> list[Scenario]:
    out = []
    specs = [(vx, 0.0, 0.0, "normal") for vx in FORWARD_NORMAL] + [(vx, 0.0, 0.0, "fast") for vx in FORWARD_FAST]
    specs += [(0.0, _clip(vy, commands_normal["vy"]), 0.0, "normal") for vy in LATERAL_SPOT]
    specs += [(0.0, 0.0, _clip(wz, commands_normal["wz"]), "normal") for wz in YAW_SPOT]
    i = 0
    for rep in range(repeats):
        for vx, vy, wz, mode in specs:
            fast = mode == "fast"
            t0 = TRACK_LEAD_S + ramp_time_s((0.0, 0.0, 0.0), (vx, vy, wz))
            out.append(Scenario(
                name=f"track_{mode}_vx{vx:+.1f}_vy{vy:+.1f}_wz{wz:+.1f}" + (f"_r{rep}" if repeats > 1 else ""),
                kind="tracking", start="stand", seed=trial_seed(seed, "tracking", i), duration_s=t0 + cfg.track_window_s,
                commands=(CommandStep(0.0, 0.0, fast=fast), CommandStep(TRACK_LEAD_S, vx, vy, wz, fast=fast)),
                windows=(Window(t0, t0 + cfg.track_window_s, (vx, vy, wz), mode),)))
            i += 1
    return out


def _recovery(cfg: SuiteCfg, seed: int, bank) -> list[Scenario]:
    out = []
    starts = [(p.family, p) for p in bank] if bank is not None else \
        [(pose, None) for pose in START_POSES for _ in range(cfg.recovery_trials)]
    count: dict[str, int] = {}
    for i, (family, pose) in enumerate(starts):
        k = count[family] = count.get(family, -1) + 1
        ts = trial_seed(seed, "recovery", i)
        out.append(Scenario(
            name=f"recovery_{family}_{k:03d}", kind="recovery", start="bank" if pose is not None else family,
            seed=ts, duration_s=cfg.recovery_duration_s, commands=(CommandStep(0.0, 0.0),),
            settle_pushes=settle_pushes(ts), pose=pose))
    return out


SEQUENCE_FAMILIES = {"supine": "flat_supine", "prone": "flat_prone"}
"""The sequences start lying on the back and on the front: these bank families when a bank is given."""


def _sequences(cfg: SuiteCfg, seed: int, bank) -> list[Scenario]:
    cmds, dur = sequence_commands()
    out = []
    i = 0
    for start, family in SEQUENCE_FAMILIES.items():
        poses = [p for p in bank if p.family == family][:cfg.sequence_trials] if bank is not None \
            else [None] * cfg.sequence_trials
        for k, pose in enumerate(poses):
            ts = trial_seed(seed, "sequence", i)
            out.append(Scenario(name=f"sequence_{start}_{k:02d}", kind="sequence", start="bank" if pose else start,
                                seed=ts, duration_s=dur, commands=cmds, settle_pushes=settle_pushes(ts), pose=pose))
            i += 1
    return out


def _push(cfg: SuiteCfg, seed: int) -> list[Scenario]:
    out = []
    i = 0
    for rep in range(cfg.push_repeats):
        for mag in cfg.push_impulses_ns:
            for ang in cfg.push_directions_deg:
                a = math.radians(ang)
                out.append(Scenario(
                    name=f"push_{mag:.0f}Ns_{ang:.0f}deg" + (f"_r{rep}" if cfg.push_repeats > 1 else ""),
                    kind="push", start="stand", seed=trial_seed(seed, "push", i),
                    duration_s=PUSH_AT_S + PUSH_AFTER_S,
                    commands=(CommandStep(0.0, 0.0), CommandStep(1.0, PUSH_WALK_VX)),
                    pushes=(Push(PUSH_AT_S + PUSH_PHASE_STEP_S * rep, (mag * math.cos(a), mag * math.sin(a), 0.0)),)))
                i += 1
    return out


def build_suite(suite: str, seed: int, commands_normal: dict, commands_fast: dict, condition: str = "nominal",
                bank=None, num_bodies: int = 0) -> list[Scenario]:
    """All trials of a suite under one plant condition, in a fixed order.

    Args:
        suite: ``quick`` or ``full``.
        seed: the evaluation seed.
        commands_normal, commands_fast: the bundle's ``commands.normal`` / ``commands.fast``
            ranges ({vx: [lo, hi], vy: ..., wz: ...}); spot checks are clipped into them.
        condition: ``nominal`` or ``randomized`` (``sdamp.eval.conditions``): every trial's plant
            is drawn from its own seed; randomized tracking repeats each command
            ``track_repeats_randomized`` times.
        bank: start poses (``sdamp.eval.posebank.Pose``) for the recovery trials and the
            sequences; None: the fixed poses of START_POSES (g1_sim's resets).
        num_bodies: the model's body count, for the randomized per-body mass scales.
    """
    if suite not in SUITES:
        raise ValueError(f"--suite must be one of {sorted(SUITES)}, got {suite!r}")
    cfg = SUITES[suite]
    repeats = cfg.track_repeats_randomized if condition == "randomized" else 1
    out = (_tracking(cfg, seed, commands_normal, repeats) + _recovery(cfg, seed, bank) + _sequences(cfg, seed, bank)
           + _push(cfg, seed))
    if condition == "nominal":
        return out
    return [replace(s, plant=draw(condition, s.seed, num_bodies)) for s in out]


def demo_scenario(seed: int, start: str = "supine") -> Scenario:
    """``make demo``'s trial: supine -> get up -> walk 1 m/s -> run 2.5 m/s (fast) -> walk -> stop."""
    cmds, dur = sequence_commands()
    ts = trial_seed(seed, "demo", 0)
    return Scenario(name=f"demo_{start}", kind="demo", start=start, seed=ts, duration_s=dur, commands=cmds,
                    settle_pushes=() if start == "stand" else settle_pushes(ts))


def scenario_by_name(name: str, seed: int, commands_normal: dict, commands_fast: dict) -> Scenario:
    """A scenario of the quick or full suite (or ``demo_supine`` / ``demo_prone``) by name."""
    if name.startswith("demo_"):
        start = name[len("demo_"):]
        if start not in START_POSES + ("stand",):
            raise ValueError(f"--scenario {name!r}: unknown start pose {start!r}")
        return demo_scenario(seed, start)
    names = []
    for suite in ("quick", "full"):
        for s in build_suite(suite, seed, commands_normal, commands_fast):
            if s.name == name:
                return s
            names.append(s.name)
    examples = sorted(set(n for n in names if not n[-1].isdigit() or n.endswith("_000") or n.endswith("_00")))
    raise ValueError(f"--scenario {name!r} is not a scenario; examples: demo_supine, demo_prone, "
                     + ", ".join(examples[:12]) + " ...")
