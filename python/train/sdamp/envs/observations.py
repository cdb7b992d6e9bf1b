"""Observation terms of the policy frame (docs/bundle.md): the same names as the C++ builder's
registry keys. Each term is a pure batched function of the robot's low state, the command and the
previous action (``LowState``); ``ObservationBuilder`` applies noise, scale and clip and keeps the
frame-major history (oldest first).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from sdamp.export.bundle import TERM_DIMS
from sdamp.motions.quat import projected_gravity as _projected_gravity
from sdamp.robot import g1


@dataclass
class LowState:
    """What the deployed robot measures, batched; joint arrays in g1.JOINT_NAMES order.

    Attributes:
        imu_quat_wxyz: (N, 4) IMU (pelvis) orientation, body to world.
        imu_gyro_b: (N, 3) angular velocity in the IMU frame, rad/s.
        joint_pos: (N, 29) rad.  joint_vel: (N, 29) rad/s.
        commands: (N, 3) vx, vy (m/s, body frame), wz (rad/s).
        last_action: (N, 29) raw previous policy action.
        gait_phase: (N,) gait clock phase in [0, 1) (``clock_advance`` from 0 when the policy starts;
            frac(t / period) with a fixed period), t = time since the policy
            started (the episode in training; entering the policy state in g1_fsm). None: no clock.
    """

    imu_quat_wxyz: np.ndarray
    imu_gyro_b: np.ndarray
    joint_pos: np.ndarray
    joint_vel: np.ndarray
    commands: np.ndarray
    last_action: np.ndarray
    gait_phase: np.ndarray | None = None

    def rows(self, ids: np.ndarray) -> "LowState":
        return LowState(*(None if getattr(self, f) is None else getattr(self, f)[ids] for f in self.__dataclass_fields__))


def base_ang_vel(s: LowState) -> np.ndarray:
    """Pelvis IMU gyro, body frame, rad/s. Shape: (N, 3)."""
    return s.imu_gyro_b


def projected_gravity(s: LowState) -> np.ndarray:
    """R(q_imu)^T (0, 0, -1): unit gravity in the IMU frame. Shape: (N, 3)."""
    return _projected_gravity(s.imu_quat_wxyz)


def velocity_commands(s: LowState) -> np.ndarray:
    """vx, vy (m/s, body frame), wz (rad/s). Shape: (N, 3)."""
    return s.commands


def joint_pos_rel(s: LowState) -> np.ndarray:
    """q - g1.DEFAULT_JOINT_POS, rad. Shape: (N, 29)."""
    return s.joint_pos - g1.DEFAULT_JOINT_POS


def joint_vel(s: LowState) -> np.ndarray:
    """dq, rad/s. Shape: (N, 29)."""
    return s.joint_vel


def last_action(s: LowState) -> np.ndarray:
    """The raw action of the previous policy step (zeros after a reset). Shape: (N, 29)."""
    return s.last_action


def clock_period(cmd, period_s: float, period_fast_s: float | None = None,
                 speeds_mps: tuple[float, float] | None = None) -> np.ndarray:
    """The gait clock's period (N,) under commands ``cmd`` (N, >= 2; vx, vy in m/s): ``period_s``
    up to a command speed |v_cmd,xy| of ``speeds_mps[0]``, ``period_fast_s`` from
    ``speeds_mps[1]``, linear between; ``period_s`` at every speed when ``period_fast_s`` is None.
    The command is read as float32 (what g1_fsm holds) and the speed is hypot(vx, vy) in double,
    the C++ builder's arithmetic (cpp/policy/observation_builder.cc)."""
    c = np.asarray(cmd, dtype=np.float32).astype(np.float64).reshape(-1, np.shape(cmd)[-1])
    period = np.full(c.shape[0], float(period_s))
    if period_fast_s is None:
        return period
    return period + speed_ramp(np.hypot(c[:, 0], c[:, 1]), speeds_mps) * (float(period_fast_s) - period)


def speed_ramp(speed, speeds_mps: tuple[float, float]) -> np.ndarray:
    """clip((speed - low) / (high - low), 0, 1): where a command speed lies on a (low, high) ramp;
    the gait clock's period and the stance share (``sdamp.envs.rewards.stance_fraction``) use it."""
    lo, hi = speeds_mps
    return np.clip((np.asarray(speed, dtype=np.float64) - lo) / (hi - lo), 0.0, 1.0)


def clock_advance(phase, cmd, policy_dt_s: float, period_s: float, period_fast_s: float | None = None,
                  speeds_mps: tuple[float, float] | None = None) -> np.ndarray:
    """The gait clock's phase one policy step on: frac(phase + dt / period(cmd)), the period of the
    command the step ran under (``clock_period``). The clock starts at phase 0 when the policy
    starts (an env reset, g1_fsm entering POLICY); with a fixed period the k-th phase is
    frac(k dt / period) up to rounding. Shapes: (N,), (N, >= 2) -> (N,)."""
    return np.mod(np.asarray(phase, dtype=np.float64) + policy_dt_s / clock_period(cmd, period_s, period_fast_s, speeds_mps), 1.0)


def gait_phase(s: LowState) -> np.ndarray:
    """sin and cos of 2 pi * phase (the left leg's clock; docs/bundle.md). Shape: (N, 2)."""
    if s.gait_phase is None:
        raise ValueError("gait_phase: LowState.gait_phase not given (the bundle asks for the gait clock)")
    a = 2.0 * np.pi * np.asarray(s.gait_phase, dtype=np.float64)
    return np.stack([np.sin(a), np.cos(a)], axis=-1)


@dataclass(frozen=True)
class ObsTerm:
    fn: Callable[[LowState], np.ndarray]
    dim: int


OBS_TERMS: dict[str, ObsTerm] = {
    fn.__name__: ObsTerm(fn, TERM_DIMS[fn.__name__])
    for fn in (base_ang_vel, projected_gravity, velocity_commands, joint_pos_rel, joint_vel, last_action, gait_phase)
}
"""Registry: term name (the function's name, a term of the bundle schema) -> function and
dimension (the schema's ``sdamp.export.TERM_DIMS``)."""


class ObservationBuilder:
    """Frames and frame-major histories for N robots.

    Args:
        terms: ``ObsTermCfg`` sequence (name, scale, clip, noise), in frame order.
        history_length: frames per observation (oldest first).
        num_envs: N.
    """

    def __init__(self, terms, history_length: int, num_envs: int):
        self.terms = tuple(terms)
        self.history_length = history_length
        dims = [OBS_TERMS[t.name].dim for t in self.terms]
        self.frame_dim = int(sum(dims))
        self.scale = np.concatenate([np.broadcast_to(np.asarray(t.scale, dtype=np.float64), (d,)) for t, d in zip(self.terms, dims)])
        self.clip = np.concatenate([np.full(d, np.inf if t.clip is None else t.clip) for t, d in zip(self.terms, dims)])
        self.noise = np.concatenate([np.full(d, t.noise) for t, d in zip(self.terms, dims)])
        self._fns = [OBS_TERMS[t.name].fn for t in self.terms]
        self.history = np.zeros((num_envs, history_length, self.frame_dim), dtype=np.float32)

    def raw(self, s: LowState) -> np.ndarray:
        """Unscaled frame. Shape: (N, frame_dim)."""
        return np.concatenate([fn(s) for fn in self._fns], axis=-1)

    def frame(self, s: LowState, rng: np.random.Generator | None = None) -> np.ndarray:
        """Scaled, clipped frame; with uniform noise of the configured half-widths (physical units,
        added before scaling) when ``rng`` is given. Shape: (N, frame_dim) float64."""
        x = self.raw(s)
        if rng is not None:
            x = x + rng.uniform(-1.0, 1.0, size=x.shape) * self.noise
        return np.clip(x * self.scale, -self.clip, self.clip)

    def push(self, frame: np.ndarray, reset_ids: np.ndarray | None = None) -> np.ndarray:
        """Append a frame to every robot's history; robots in ``reset_ids`` get every slot filled
        with it (docs/bundle.md: history at start). Returns (N, history_length * frame_dim) float32,
        frame-major, oldest first."""
        h = self.history
        h[:, :-1] = h[:, 1:]
        h[:, -1] = frame
        if reset_ids is not None and len(reset_ids):
            h[reset_ids] = frame[reset_ids, None, :]
        return h.reshape(h.shape[0], -1)

    def specs(self, extra: dict[str, dict] | None = None) -> list[dict]:
        """Term specs for bundle.json's ``observation.terms``: name, dim, scale (per element),
        clip (float or None), history_length, plus ``extra[name]`` (e.g. gait_phase's period_s)."""
        extra = extra or {}
        out, start = [], 0
        for t in self.terms:
            d = OBS_TERMS[t.name].dim
            out.append({
                "name": t.name, "dim": d, "scale": [float(x) for x in self.scale[start:start + d]],
                "clip": None if t.clip is None else float(t.clip), "history_length": self.history_length,
                **extra.get(t.name, {}),
            })
            start += d
        return out
