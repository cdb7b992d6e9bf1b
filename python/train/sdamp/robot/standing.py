"""The task's criteria, shared by training and evaluation: when the G1 stands, when it has fallen,
and the evaluation's thresholds (one ``CriteriaCfg``).

Heights are pelvis heights above the floor (world z, m); tilts are angles between the pelvis z
axis and the world z axis (rad); time series are uniformly sampled. The env's get-up termination
and the recovery clip's windows (``sdamp.envs``) and the evaluation's success tests
(``sdamp.eval``) all read these functions, so the robot is trained and judged by one rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sdamp.robot import gate as _gate


@dataclass(frozen=True)
class CriteriaCfg:
    """The standing, fallen and tracking thresholds of training and evaluation, in one place.

    Attributes:
        settle_s: time after a command change excluded from the tracking error, s.
        stand_height_m: standing means pelvis height >= this, m.
        stand_tilt_deg: ... and tilt from vertical <= this, deg.
        stand_hold_s: ... held continuously for this long, s.
        stand_horizon_s: ... with the hold completed within this time from the start, s.
        host_high_m: HoST's criterion: the base height ever above this, m ...
        host_low_m: ... and never below this afterwards, m.
        fall_height_m: fallen when the pelvis is below this, m ...
        gate_threshold: ... or when the gate is on the recovery branch, |g_z + 1| > this (paper: 0.6).
    """

    settle_s: float = 1.5
    stand_height_m: float = 0.65
    stand_tilt_deg: float = 25.0
    stand_hold_s: float = 2.0
    stand_horizon_s: float = 10.0
    host_high_m: float = 0.7
    host_low_m: float = 0.5
    fall_height_m: float = 0.45
    gate_threshold: float = _gate.GATE_THRESHOLD


def fallen_mask(height_m: np.ndarray, gate: np.ndarray, cfg: CriteriaCfg = CriteriaCfg()) -> np.ndarray:
    """True where the robot is fallen: pelvis below ``fall_height_m`` or gate on the rec branch.

    Args:
        height_m: pelvis height, m. Shape: (T,).
        gate: |g_z + 1|. Shape: (T,).

    Returns:
        Bool. Shape: (T,).
    """
    return (np.asarray(height_m) < cfg.fall_height_m) | (np.asarray(gate) > cfg.gate_threshold)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True as (start, end_exclusive) index pairs."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    d = np.diff(m.astype(np.int8))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def standing(height_m: np.ndarray, tilt: np.ndarray, cfg: CriteriaCfg = CriteriaCfg()) -> np.ndarray:
    """True where the robot stands: pelvis height >= stand_height_m and tilt <= stand_tilt_deg.
    Shapes: (T,), (T,) rad -> (T,) bool."""
    return (np.asarray(height_m) >= cfg.stand_height_m) & (np.asarray(tilt) <= math.radians(cfg.stand_tilt_deg))


def seconds_to_stand(height_m: np.ndarray, tilt: np.ndarray, rate_hz: float,
                     cfg: CriteriaCfg = CriteriaCfg()) -> np.ndarray:
    """For each frame of a clip, how long the clip itself takes from that frame to stand, s.

    A frame stands for good when it and the frames after it are ``standing`` for
    stand_hold_s x rate_hz frames (or to the clip's end). That is one frame less than
    ``time_to_stand``'s hold, whose samples span stand_hold_s: 20 ms at 50 Hz, kept so that the
    window counts of resets.rsi_recovery_window_s stay as measured. Returns, per frame, the time to
    the first frame at or after it that stands for good: 0 where the frame does, inf where the clip
    never does again. Shapes: (M,) m, (M,) rad -> (M,) s.
    """
    ok = standing(height_m, tilt, cfg)
    m = ok.size
    hold = int(np.ceil(cfg.stand_hold_s * rate_hz - 1e-9))
    good = np.zeros(m, dtype=bool)
    for a, b in _runs(ok):
        good[a:b if b == m else max(a, b - hold + 1)] = True
    idx = np.append(np.flatnonzero(good), -1)  # -1: no good frame after this one
    nxt = idx[np.searchsorted(idx[:-1], np.arange(m))]
    return np.where(nxt >= 0, (nxt - np.arange(m)) / rate_hz, np.inf)


def time_to_stand(t_s: np.ndarray, height_m: np.ndarray, tilt: np.ndarray,
                  cfg: CriteriaCfg = CriteriaCfg(), start_s: float | None = None) -> float | None:
    """Time from ``start_s`` until the robot stands for good, s, or None (not a success).

    Standing: pelvis height >= stand_height_m and tilt <= stand_tilt_deg. Success: standing at
    every sample of [t_a, t_a + stand_hold_s] for some t_a with t_a + stand_hold_s <=
    start_s + stand_horizon_s. Returns t_a - start_s of the first such t_a.

    Args:
        t_s: times, s. Shape: (T,).
        height_m: pelvis height, m. Shape: (T,).
        tilt: tilt from vertical, rad. Shape: (T,).
        start_s: the trial's start, s (default: t_s[0]).
    """
    t_s = np.asarray(t_s, dtype=np.float64)
    if start_s is None:
        start_s = float(t_s[0])
    ok = standing(height_m, tilt, cfg) & (t_s >= start_s - 1e-9)
    eps = 1e-9
    for a, b in _runs(ok):
        t_a = t_s[a]
        if t_a + cfg.stand_hold_s > start_s + cfg.stand_horizon_s + eps:
            return None
        if t_s[b - 1] - t_a >= cfg.stand_hold_s - eps:
            return float(t_a - start_s)
    return None


def host_success(height_m: np.ndarray, cfg: CriteriaCfg = CriteriaCfg()) -> bool:
    """HoST's standing-up success: the base height is ever above host_high_m and never below
    host_low_m after the first time it is. Shape of height_m: (T,), m."""
    h = np.asarray(height_m)
    above = np.flatnonzero(h > cfg.host_high_m)
    return bool(above.size) and bool(np.all(h[above[0]:] >= cfg.host_low_m))


def tilt_of_gravity_z(gravity_z: np.ndarray) -> np.ndarray:
    """Tilt from vertical, rad, in [0, pi], of the unit gravity's z component in the pelvis frame
    (g_z = -1 upright: tilt 0). Shape: (T,) -> (T,)."""
    return np.arccos(np.clip(-np.asarray(gravity_z, dtype=np.float64), -1.0, 1.0))
