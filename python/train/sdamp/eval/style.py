"""Style against the clips: how far the policy's poses are from the reference clips', measured
on the poses themselves, not by the discriminators (docs/eval.md, "Style against the clips").

Everything is computed by ONE set of functions for a clip and for a rollout:

- features (``style_features``): per frame, the 29 joint angles (rad) and 29 joint velocities
  (rad/s) in motor order (``g1.JOINT_NAMES``), the pelvis height (world z, m) and the pelvis
  pitch and roll (rad, ZYX Euler angles, pitch > 0 leans forward);
- references (``clip_references``): per regime (walk, run, getup), the frames of one clip at the
  policy rate (the motion library's resampled clips, joints mapped to motor order by name);
- distance (``clip_distance``): per feature, the Wasserstein-1 distance between the policy's and
  the reference's 1-D empirical distributions divided by the reference's spread, averaged;
- gait figures (``gait_figures``): stride length, cadence, double support and flight shares,
  ranges of motion, arm swing, pelvis height, from foot contacts by ONE kinematic rule
  (``foot_contact``), never the simulator's touch sensors, so that clip and policy compare.

A walk or run trial is a window of a forward tracking trial; a get-up is the stretch of a trial
from the last fallen frame to standing (``getup_segments``). ``style_section`` gives
metrics.json's ``style`` section; ``style_trials`` picks the trials of a suite.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import mujoco
import numpy as np

from sdamp.eval.metrics import MIN_AIR_S, touchdowns
from sdamp.eval.rollout import Rollout
from sdamp.motions.dataset import RECOVERY_CLIP, RUN_CLIP, WALK_CLIP
from sdamp.motions.library import ClipData, MotionLibrary
from sdamp.motions.model import MODEL_PATH, load_model, model_info
from sdamp.motions.quat import projected_gravity
from sdamp.robot import g1
from sdamp.robot.gate import gate_signal
from sdamp.robot.standing import CriteriaCfg, fallen_mask, seconds_to_stand, tilt_of_gravity_z

REGIMES: tuple[str, ...] = ("walk", "run", "getup")
REGIME_CLIPS: dict[str, str] = {"walk": WALK_CLIP, "run": RUN_CLIP, "getup": RECOVERY_CLIP}

BASE_FEATURES: tuple[str, ...] = ("base_height", "base_pitch", "base_roll")
FEATURE_NAMES: tuple[str, ...] = (tuple(f"joint_pos:{j}" for j in g1.JOINT_NAMES)
                                  + tuple(f"joint_vel:{j}" for j in g1.JOINT_NAMES) + BASE_FEATURES)
"""Column names of ``style_features``: 29 joint angles, 29 joint velocities (motor order), base."""
NUM_FEATURES = len(FEATURE_NAMES)

SPREAD_FLOOR_RAD = math.radians(2.0)
"""Floor of a joint angle's or the pelvis pitch/roll's reference spread (rad): a feature the clip
holds within a couple of degrees still counts a policy 2 deg off as one spread off, not hundreds.
No feature of the three references is at its floor (the closest, the run reference's waist roll,
spreads 1.05 times it)."""
SPREAD_FLOOR_RPS = 0.1
"""Floor of a joint velocity's reference spread, rad/s."""
SPREAD_FLOOR_M = 0.01
"""Floor of the pelvis height's reference spread, m."""

FOOT_CONTACT_HEIGHT_M = 0.02
"""A foot is in contact when its sole's lowest point is below this height (m) ... Decision: the
retargeted clips put a standing sole within about 2 cm of the floor either way (1st percentile of
the lower sole: -0.021 m on the walk clip, -0.020 m on the run clip) while the simulated feet sink
about 3 mm; so 0 would miss clip stances. The walk clip's swing feet clear the floor by only
1-2 cm, which is why the speed test below is needed: by height alone the walk clip stands on both
feet 84-97 % of its forward frames."""
FOOT_CONTACT_SPEED_MPS = 1.0
"""... and the foot site's horizontal speed (central differences) is below this, m/s. Decision:
against the touch sensors on the shipped policy's forward tracking windows (quick suite, python
backend), the rule agrees on 93 % of the foot samples at 0.5 m/s, 98 % at 1.0-2.0 m/s and 94 %
at 3.0 m/s; on the clips it finds a flight phase only where they run (walk clip: none at any
speed; run clip, forward frames: 6 % of the time at 1.0-1.5 m/s, 16 % at 1.5-2.0, 26 % at
2.0-2.5, 33 % faster). It over-counts double support of a slow walk (the policy at 0.5 m/s:
0.37 by the rule, 0.24 by the sensors): an unloaded foot that skims the floor slowly counts."""

SPEED_WINDOW_S = 1.0
"""Planar speeds are averaged over a centred window this long (about one stride), so that the
pelvis's sway within a step does not move a frame in and out of a speed band."""
FORWARD_MAX_DEG = 30.0
"""Walk and run frames move within this angle of the pelvis heading (no side or back steps:
the tracking trials they are compared with walk straight ahead)."""
WALK_MIN_SPEED_MPS = 0.2
"""Walk candidates: forward frames faster than this (below it the walk clip stands or shuffles)."""
RUN_MIN_SPEED_MPS = 1.5
"""Run candidates: forward frames faster than this, where the run clip's flight (16 % of the time
at 1.5-2.0 m/s by FOOT_CONTACT_SPEED_MPS's rule) outlasts its double support (0.3 %); at
1.0-1.5 m/s it has as much of one as of the other (6 %): jogging."""
SPEED_BAND = 0.3
"""Reference frames: candidates within +-30 % of the candidates' median smoothed speed, so that
the reference is one gait at one speed, comparable with one tracking trial."""
MIN_SEGMENT_S = 1.0
"""Walk and run reference frames come in contiguous stretches of at least this long."""
SELF_BLOCK_S = 2.0
"""``self_split`` deals a reference into interleaved blocks of this length (about two strides)."""
WORST_FEATURES = 8
"""Rows of the section's ``worst_features`` table."""

_ARM_KEYS = ("shoulder", "elbow", "wrist")
_LEG_KEYS = ("hip", "knee", "ankle")


def joint_group(joint: str) -> str:
    """``legs``, ``waist`` or ``arms`` of a joint name of ``g1.JOINT_NAMES``."""
    if any(k in joint for k in _LEG_KEYS):
        return "legs"
    if "waist" in joint:
        return "waist"
    if any(k in joint for k in _ARM_KEYS):
        return "arms"
    raise KeyError(f"joint {joint!r} is in no group")


ARM_JOINTS: tuple[str, ...] = tuple(j for j in g1.JOINT_NAMES if joint_group(j) == "arms")
GROUPS: tuple[str, ...] = ("joint_pos_legs", "joint_pos_waist", "joint_pos_arms", "joint_vel", "base")


def feature_group(name: str) -> str:
    """The group of a feature of FEATURE_NAMES (one of GROUPS)."""
    if name.startswith("joint_pos:"):
        return "joint_pos_" + joint_group(name.split(":", 1)[1])
    if name.startswith("joint_vel:"):
        return "joint_vel"
    if name in BASE_FEATURES:
        return "base"
    raise KeyError(f"no style feature {name!r}")


def _spread_floor(name: str) -> float:
    if name.startswith("joint_vel:"):
        return SPREAD_FLOOR_RPS
    return SPREAD_FLOOR_M if name == "base_height" else SPREAD_FLOOR_RAD


SPREAD_FLOORS = np.array([_spread_floor(n) for n in FEATURE_NAMES])
"""Per feature of FEATURE_NAMES: the floor of its reference spread (unit of the feature)."""


@dataclass(frozen=True)
class PoseTrack:
    """A contiguous stretch of poses, uniformly sampled.

    Attributes:
        rate_hz: sample rate of every array.
        base_pos_w: pelvis position, world, m. Shape: (T, 3).
        base_quat_wxyz: pelvis orientation, body to world. Shape: (T, 4).
        joint_pos: joint angles, motor order (``g1.JOINT_NAMES``), rad. Shape: (T, 29).
        joint_vel: joint velocities, motor order, rad/s. Shape: (T, 29).
    """

    rate_hz: float
    base_pos_w: np.ndarray
    base_quat_wxyz: np.ndarray
    joint_pos: np.ndarray
    joint_vel: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.base_pos_w)
        for f, shape in (("base_pos_w", (n, 3)), ("base_quat_wxyz", (n, 4)), ("joint_pos", (n, g1.NUM_JOINTS)),
                         ("joint_vel", (n, g1.NUM_JOINTS))):
            a = np.asarray(getattr(self, f), dtype=np.float64)
            if a.shape != shape:
                raise ValueError(f"PoseTrack: {f} has shape {a.shape}, expected {shape}")
            object.__setattr__(self, f, a)

    def __len__(self) -> int:
        return len(self.base_pos_w)

    def slice(self, start: int, stop: int) -> "PoseTrack":
        """Frames start <= k < stop."""
        return PoseTrack(self.rate_hz, self.base_pos_w[start:stop], self.base_quat_wxyz[start:stop],
                         self.joint_pos[start:stop], self.joint_vel[start:stop])

    def features(self) -> np.ndarray:
        """``style_features`` of the track. Shape: (T, NUM_FEATURES)."""
        return style_features(self.base_pos_w, self.base_quat_wxyz, self.joint_pos, self.joint_vel)[0]


def motor_order(joint_names: Sequence[str]) -> np.ndarray:
    """Index into an array in ``joint_names`` order of each joint of ``g1.JOINT_NAMES``: a[:, idx]
    is motor order. Shape: (29,). Raises KeyError naming a missing joint (never a zero)."""
    pos = {n: i for i, n in enumerate(joint_names)}
    missing = [n for n in g1.JOINT_NAMES if n not in pos]
    if missing:
        raise KeyError(f"joints {missing} are missing from the clip's joint names")
    return np.array([pos[n] for n in g1.JOINT_NAMES], dtype=np.int64)


def track_of_qpos(qpos: np.ndarray, qvel: np.ndarray, joint_names: Sequence[str], rate_hz: float) -> PoseTrack:
    """A PoseTrack from MuJoCo states whose hinges are in ``joint_names`` order, mapped by name.

    Shapes: qpos (T, 36) (pelvis position, quaternion w x y z, 29 hinges), qvel (T, 35) (hinges
    from column 6) -> PoseTrack of T frames.
    """
    idx = motor_order(joint_names)
    return PoseTrack(rate_hz, qpos[:, 0:3], qpos[:, 3:7], qpos[:, 7:][:, idx], qvel[:, 6:][:, idx])


def track_of_clip(clip: ClipData, joint_names: Sequence[str]) -> PoseTrack:
    """The whole clip as a PoseTrack (``joint_names``: the library's model order,
    ``MotionLibrary.info.joint_names``)."""
    return track_of_qpos(clip.qpos, clip.qvel, joint_names, clip.rate_hz)


def track_of_rollout(r: Rollout, t0_s: float = -math.inf, t1_s: float = math.inf) -> PoseTrack | None:
    """The samples t0_s <= t < t1_s of a rollout; None where it has no joint_pos / joint_vel or
    fewer than two samples there."""
    if r.joint_pos is None or r.joint_vel is None:
        return None
    m = (r.t_s >= t0_s - 1e-9) & (r.t_s < t1_s - 1e-9)
    if m.sum() < 2:
        return None
    return PoseTrack(1.0 / r.dt_s, r.base_pos_w[m], r.base_quat_wxyz[m], r.joint_pos[m], r.joint_vel[m])


def pitch_roll(base_quat_wxyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pitch and roll (rad) of R = Rz(yaw) Ry(pitch) Rx(roll), from the projected gravity
    g_b = R^T (0, 0, -1) = (sin p, -cos p sin r, -cos p cos r): pitch = asin(g_x) (> 0: the body x
    axis points down, leaning forward), roll = atan2(-g_y, -g_z). Both independent of the heading.
    Shape: (T, 4) -> (T,), (T,)."""
    g = projected_gravity(np.asarray(base_quat_wxyz, dtype=np.float64))
    return np.arcsin(np.clip(g[:, 0], -1.0, 1.0)), np.arctan2(-g[:, 1], -g[:, 2])


def style_features(base_pos_w: np.ndarray, base_quat_wxyz: np.ndarray, joint_pos: np.ndarray,
                   joint_vel: np.ndarray) -> tuple[np.ndarray, tuple[str, ...]]:
    """Per-frame style features, the same for a clip and a rollout.

    Args:
        base_pos_w: pelvis position, world, m. Shape: (T, 3).
        base_quat_wxyz: pelvis orientation, body to world (normalized here). Shape: (T, 4).
        joint_pos: joint angles, motor order (``g1.JOINT_NAMES``), rad. Shape: (T, 29).
        joint_vel: joint velocities, motor order, rad/s. Shape: (T, 29).

    Returns:
        (features, names): features (T, 61) = joint angles (rad), joint velocities (rad/s), pelvis
        height (world z, m), pelvis pitch, roll (rad, ``pitch_roll``); names = FEATURE_NAMES.
    """
    q = np.asarray(base_quat_wxyz, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    pitch, roll = pitch_roll(q)
    f = np.concatenate([np.asarray(joint_pos, dtype=np.float64), np.asarray(joint_vel, dtype=np.float64),
                        np.asarray(base_pos_w, dtype=np.float64)[:, 2:3], pitch[:, None], roll[:, None]], axis=1)
    if f.shape[1] != NUM_FEATURES:
        raise ValueError(f"style_features: joint_pos and joint_vel need 29 columns each, got {f.shape[1] - 3} in all")
    return f, FEATURE_NAMES


def wasserstein1(x: np.ndarray, y: np.ndarray) -> float:
    """Wasserstein-1 distance of two 1-D empirical distributions (equal weights per sample):
    W1 = integral over u in (0, 1) of |Fx^-1(u) - Fy^-1(u)| du, exactly: both quantile functions
    are steps at u = i/n and j/m, so the integral is a sum over the merged steps.
    Shapes: (n,), (m,) -> float, unit of x. Raises ValueError on an empty sample."""
    x = np.sort(np.asarray(x, dtype=np.float64).ravel())
    y = np.sort(np.asarray(y, dtype=np.float64).ravel())
    n, m = x.size, y.size
    if n == 0 or m == 0:
        raise ValueError("wasserstein1: empty sample")
    u = np.union1d(np.arange(1, n + 1) / n, np.arange(1, m + 1) / m)  # right ends of the steps; i/n == j/m merge
    du = np.diff(u, prepend=0.0)
    mid = u - 0.5 * du  # strictly inside each step: distinct fractions differ by >= 1/(n m)
    return float(np.sum(np.abs(x[np.floor(mid * n).astype(np.int64)] - y[np.floor(mid * m).astype(np.int64)]) * du))


def reference_spread(features_clip: np.ndarray) -> np.ndarray:
    """Per feature: max(standard deviation over the clip's frames, SPREAD_FLOORS). Shape: (N, F) -> (F,)."""
    return np.maximum(np.std(np.asarray(features_clip, dtype=np.float64), axis=0), SPREAD_FLOORS)


def feature_distances(features_policy: np.ndarray, features_clip: np.ndarray) -> np.ndarray:
    """Per feature: W1(policy column, clip column) / reference_spread(clip). Unitless: 1 = the
    policy's distribution is one clip standard deviation away (e.g. shifted by one).
    Shapes: (n, F), (m, F) -> (F,)."""
    fp = np.asarray(features_policy, dtype=np.float64)
    fc = np.asarray(features_clip, dtype=np.float64)
    if fp.ndim != 2 or fc.ndim != 2 or fp.shape[1] != fc.shape[1]:
        raise ValueError(f"feature_distances: need (n, F) and (m, F), got {fp.shape} and {fc.shape}")
    w = np.array([wasserstein1(fp[:, k], fc[:, k]) for k in range(fp.shape[1])])
    return w / reference_spread(fc)


def clip_distance(features_policy: np.ndarray, features_clip: np.ndarray) -> float:
    """Mean over features of ``feature_distances``: 0 for identical distributions.
    Shapes: (n, F), (m, F) -> float."""
    return float(np.mean(feature_distances(features_policy, features_clip)))


def group_means(per_feature: np.ndarray, names: Sequence[str] = FEATURE_NAMES) -> dict[str, float]:
    """Mean of per-feature distances within each of GROUPS (legs, waist, arms angles; joint
    velocities; base). Shape: (F,) -> {group: float}."""
    per_feature = np.asarray(per_feature, dtype=np.float64)
    g = np.array([feature_group(n) for n in names])
    return {k: float(per_feature[g == k].mean()) for k in GROUPS if np.any(g == k)}


class FootKinematics:
    """Foot sites by MuJoCo forward kinematics (mj_kinematics) of the G1 MJCF.

    The foot site of each foot is the one site on ``g1.FEET_BODIES[i]`` (``left_foot`` /
    ``right_foot``): a box whose mid-plane is the sole (the bottoms of the heel and toe collision
    capsules), half-sizes ``site_size[:2]`` along the foot.
    """

    def __init__(self, model_path=None):
        path = MODEL_PATH if model_path is None else model_path
        self.model = load_model(path)
        self.data = mujoco.MjData(self.model)
        info = model_info(self.model, path)
        self.qadr = 7 + info.index_of(g1.JOINT_NAMES)
        sites = []
        for b in g1.FEET_BODIES:
            bid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, b)
            on = np.flatnonzero(self.model.site_bodyid == bid)
            if bid < 0 or on.size != 1:
                raise ValueError(f"{path}: expected one foot site on body {b!r}, found {on.size}")
            sites.append(int(on[0]))
        self.sites = np.array(sites)
        self.half = self.model.site_size[self.sites, :2].copy()

    def __call__(self, track: PoseTrack) -> tuple[np.ndarray, np.ndarray]:
        """(sole_height_m (T, 2), site_pos_w (T, 2, 3)) of left, right foot: the site position
        and the height of the lowest corner of its sole rectangle, z - |R_zx| a - |R_zy| b
        (R the site's rotation, a, b its half-sizes), world, m."""
        m, d = self.model, self.data
        n = len(track)
        pos = np.zeros((n, 2, 3))
        sole = np.zeros((n, 2))
        d.qvel[:] = 0.0
        for k in range(n):
            d.qpos[0:3] = track.base_pos_w[k]
            d.qpos[3:7] = track.base_quat_wxyz[k]
            d.qpos[self.qadr] = track.joint_pos[k]
            mujoco.mj_kinematics(m, d)
            pos[k] = d.site_xpos[self.sites]
            rz = d.site_xmat[self.sites].reshape(2, 3, 3)[:, 2, :2]
            sole[k] = pos[k, :, 2] - np.sum(np.abs(rz) * self.half, axis=1)
        return sole, pos


def foot_contact(sole_height_m: np.ndarray, site_pos_w: np.ndarray, rate_hz: float) -> np.ndarray:
    """The kinematic contact rule: sole height < FOOT_CONTACT_HEIGHT_M and horizontal site speed
    (central differences, one-sided at the ends) < FOOT_CONTACT_SPEED_MPS.
    Shapes: (T, 2) m, (T, 2, 3) m -> (T, 2) bool."""
    if len(sole_height_m) < 2:
        return np.asarray(sole_height_m) < FOOT_CONTACT_HEIGHT_M
    v = np.linalg.norm(np.gradient(np.asarray(site_pos_w)[:, :, :2], 1.0 / rate_hz, axis=0), axis=2)
    return (np.asarray(sole_height_m) < FOOT_CONTACT_HEIGHT_M) & (v < FOOT_CONTACT_SPEED_MPS)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True as (start, stop) pairs, stop exclusive."""
    d = np.diff(np.concatenate([[0], np.asarray(mask, dtype=np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def smoothed_planar_velocity(base_pos_w: np.ndarray, rate_hz: float, window_s: float = SPEED_WINDOW_S) -> np.ndarray:
    """Pelvis horizontal velocity (world, m/s): central differences of the positions, averaged
    over a centred window of ``window_s`` (shorter at the ends). Shape: (T, 3) -> (T, 2)."""
    p = np.asarray(base_pos_w, dtype=np.float64)[:, :2]
    if len(p) < 2:
        return np.zeros((len(p), 2))
    v = np.gradient(p, 1.0 / rate_hz, axis=0)
    h = int(round(0.5 * window_s * rate_hz))
    c = np.concatenate([np.zeros((1, 2)), np.cumsum(v, axis=0)])
    k = np.arange(len(v))
    lo, hi = np.maximum(k - h, 0), np.minimum(k + h + 1, len(v))
    return (c[hi] - c[lo]) / (hi - lo)[:, None]


def heading_velocity(base_pos_w: np.ndarray, base_quat_wxyz: np.ndarray, rate_hz: float) -> np.ndarray:
    """``smoothed_planar_velocity`` in the heading frame (world rotated by the pelvis yaw):
    forward, left, m/s. Shape: (T, 2)."""
    v = smoothed_planar_velocity(base_pos_w, rate_hz)
    w, x, y, z = np.asarray(base_quat_wxyz, dtype=np.float64).T
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1]], axis=1)


def locomotion_segments(track: PoseTrack, min_speed_mps: float) -> tuple[list[tuple[int, int]], float]:
    """The frames of a clip that walk (or run) forward at one speed, as contiguous segments.

    Candidates: smoothed speed (``heading_velocity``) >= min_speed_mps, moving within
    FORWARD_MAX_DEG of the heading. Reference frames: candidates within SPEED_BAND of the
    candidates' median smoothed speed, in runs of at least MIN_SEGMENT_S.

    Returns:
        (segments as (start, stop) frame pairs, the candidates' median speed in m/s).
    """
    vh = heading_velocity(track.base_pos_w, track.base_quat_wxyz, track.rate_hz)
    speed = np.linalg.norm(vh, axis=1)
    fwd = np.abs(np.degrees(np.arctan2(vh[:, 1], vh[:, 0]))) < FORWARD_MAX_DEG
    cand = fwd & (speed >= min_speed_mps)
    if not cand.any():
        return [], math.nan
    med = float(np.median(speed[cand]))
    band = cand & (speed >= (1.0 - SPEED_BAND) * med) & (speed <= (1.0 + SPEED_BAND) * med)
    min_len = int(math.ceil(MIN_SEGMENT_S * track.rate_hz - 1e-9))
    return [(a, b) for a, b in _runs(band) if b - a >= min_len], med


def getup_segments(height_m: np.ndarray, gravity_z: np.ndarray, rate_hz: float,
                   cfg: CriteriaCfg = CriteriaCfg()) -> list[tuple[int, int]]:
    """The get-ups of a trajectory: from the last fallen frame to the first frame that stands for
    good (both included), for every time it stands for good after having been fallen.

    Fallen: ``standing.fallen_mask`` (pelvis below cfg.fall_height_m or |g_z + 1| above the gate
    threshold). Stands for good: ``standing.seconds_to_stand`` is 0 (standing, and held for
    cfg.stand_hold_s or to the end).

    Args:
        height_m: pelvis height, m. Shape: (T,).
        gravity_z: z of the unit gravity in the pelvis frame. Shape: (T,).
        rate_hz: sample rate.

    Returns:
        (start, stop) frame pairs, stop exclusive.
    """
    h = np.asarray(height_m, dtype=np.float64)
    gz = np.asarray(gravity_z, dtype=np.float64)
    fallen = fallen_mask(h, gate_signal(gz), cfg)
    good = seconds_to_stand(h, tilt_of_gravity_z(gz), rate_hz, cfg) == 0.0
    out, since = [], 0
    for a, b in _runs(good):
        f = np.flatnonzero(fallen[since:a])
        if f.size:
            out.append((since + int(f[-1]), a + 1))
        since = b
    return out


def getup_tracks(track: PoseTrack, cfg: CriteriaCfg = CriteriaCfg()) -> list[PoseTrack]:
    """``getup_segments`` of a track, as tracks."""
    g = projected_gravity(track.base_quat_wxyz / np.linalg.norm(track.base_quat_wxyz, axis=1, keepdims=True))
    return [track.slice(a, b) for a, b in getup_segments(track.base_pos_w[:, 2], g[:, 2], track.rate_hz, cfg)]


FIGURE_KEYS: tuple[str, ...] = (
    "speed_mps", "stride_length_m", "stride_time_s", "cadence_spm", "double_support_fraction", "flight_fraction",
    "knee_rom_left_rad", "knee_rom_right_rad", "hip_pitch_rom_left_rad", "hip_pitch_rom_right_rad",
    "arm_swing_left_rad", "arm_swing_right_rad", "pelvis_height_mean_m", "samples", "strides", "segments",
    "segment_duration_mean_s",
)


def _p95_p5(x: np.ndarray) -> float:
    return float(np.percentile(x, 95) - np.percentile(x, 5))


def gait_figures(tracks: Sequence[PoseTrack], fk: FootKinematics) -> dict:
    """Interpretable figures of a set of tracks, pooled over them (the same for clip and policy).

    speed_mps: median smoothed planar pelvis speed (``smoothed_planar_velocity``). Foot contact by
    ``foot_contact`` (kinematics, not touch sensors); double_support_fraction, flight_fraction:
    shares of frames with both / no foot in contact. Strides: per foot, consecutive touchdowns
    within a track (``metrics.touchdowns`` after MIN_AIR_S in the air): stride_time_s,
    stride_length_m (horizontal distance of the foot site between them) are means over all
    strides of both feet, cadence_spm = 120 / stride_time_s. Ranges of motion, rad, per side:
    p95 - p5 over the frames of the knee, the hip pitch and (arm swing) the shoulder pitch.
    pelvis_height_mean_m: mean world z. Counts: samples, strides, segments, and the mean segment
    duration (s). Values that need strides are None with fewer than one stride; everything is
    None but the counts for no frames.
    """
    out: dict = {k: None for k in FIGURE_KEYS}
    tracks = [t for t in tracks if len(t) >= 2]
    out.update(samples=int(sum(len(t) for t in tracks)), strides=0, segments=len(tracks))
    if not tracks:
        return out
    rate = tracks[0].rate_hz
    contact, speeds, st, sl = [], [], [], []
    for t in tracks:
        sole, pos = fk(t)
        c = foot_contact(sole, pos, t.rate_hz)
        contact.append(c)
        speeds.append(np.linalg.norm(smoothed_planar_velocity(t.base_pos_w, t.rate_hz), axis=1))
        ts = np.arange(len(t)) / t.rate_hz
        for f in range(2):
            td = touchdowns(c[:, f], ts, MIN_AIR_S)
            st.append(np.diff(ts[td]))
            sl.append(np.linalg.norm(np.diff(pos[td, f, :2], axis=0), axis=1))
    c = np.concatenate(contact)
    st, sl = np.concatenate(st), np.concatenate(sl)
    jp = np.concatenate([t.joint_pos for t in tracks])
    col = {n: jp[:, i] for i, n in enumerate(g1.JOINT_NAMES)}
    out.update(
        speed_mps=float(np.median(np.concatenate(speeds))),
        double_support_fraction=float(np.mean(c[:, 0] & c[:, 1])),
        flight_fraction=float(np.mean(~c[:, 0] & ~c[:, 1])),
        strides=int(st.size),
        stride_time_s=float(st.mean()) if st.size else None,
        stride_length_m=float(sl.mean()) if sl.size else None,
        cadence_spm=float(120.0 / st.mean()) if st.size else None,
        pelvis_height_mean_m=float(np.mean(np.concatenate([t.base_pos_w[:, 2] for t in tracks]))),
        segment_duration_mean_s=float(np.mean([(len(t) - 1) / rate for t in tracks])),
    )
    for side in ("left", "right"):
        out[f"knee_rom_{side}_rad"] = _p95_p5(col[f"{side}_knee_joint"])
        out[f"hip_pitch_rom_{side}_rad"] = _p95_p5(col[f"{side}_hip_pitch_joint"])
        out[f"arm_swing_{side}_rad"] = _p95_p5(col[f"{side}_shoulder_pitch_joint"])
    return out


@dataclass(frozen=True)
class StyleReference:
    """The clip frames one regime is compared with.

    Attributes:
        regime: walk, run or getup.
        clip: clip name.
        tracks: the reference's contiguous stretches of the clip, at the policy rate.
        features: ``style_features`` of all their frames, in order. Shape: (N, NUM_FEATURES).
        speed_mps: median smoothed planar pelvis speed of the frames, m/s (the evaluator compares
            walk and run with the tracking trial commanded nearest to it).
        figures: ``gait_figures`` of the tracks.
    """

    regime: str
    clip: str
    tracks: tuple[PoseTrack, ...]
    features: np.ndarray
    speed_mps: float
    figures: dict

    @property
    def samples(self) -> int:
        return int(self.features.shape[0])


def make_reference(regime: str, clip: str, tracks: Sequence[PoseTrack], fk: FootKinematics) -> StyleReference:
    """A StyleReference of the given tracks (``speed_mps`` is their figures' speed_mps)."""
    tracks = tuple(tracks)
    if not tracks:
        raise ValueError(f"style reference {regime!r}: clip {clip!r} has no frame of the regime")
    fig = gait_figures(tracks, fk)
    return StyleReference(regime, clip, tracks, np.concatenate([t.features() for t in tracks]), fig["speed_mps"], fig)


def clip_references(library: MotionLibrary | None = None, fk: FootKinematics | None = None,
                    cfg: CriteriaCfg = CriteriaCfg()) -> dict[str, StyleReference]:
    """The three references from the motion library's clips at its rate (default: the 50 Hz
    policy rate; joints mapped to motor order by name).

    walk: ``locomotion_segments`` of walk1_subject1 with candidates above WALK_MIN_SPEED_MPS;
    run: of run1_subject2 above RUN_MIN_SPEED_MPS; getup: ``getup_segments`` of
    fallAndGetUp2_subject2. docs/eval.md lists the frame counts and speeds.
    """
    lib = MotionLibrary() if library is None else library
    fk = FootKinematics() if fk is None else fk
    out = {}
    for regime, clip in REGIME_CLIPS.items():
        whole = track_of_clip(lib[clip], lib.info.joint_names)
        if regime == "getup":
            tracks = getup_tracks(whole, cfg)
        else:
            lo = WALK_MIN_SPEED_MPS if regime == "walk" else RUN_MIN_SPEED_MPS
            tracks = [whole.slice(a, b) for a, b in locomotion_segments(whole, lo)[0]]
        out[regime] = make_reference(regime, clip, tracks, fk)
    return out


def self_split(tracks: Sequence[PoseTrack], block_s: float = SELF_BLOCK_S) -> tuple[list[PoseTrack], list[PoseTrack]]:
    """Deal tracks into two interleaved halves: each track is cut into blocks of ``block_s`` (the
    last block of a track takes the remainder), blocks go alternately to A and B in time order.
    Scoring A against B measures how far one stretch of a clip is from another of the same clip."""
    a, b = [], []
    n = 0
    for t in tracks:
        size = max(1, int(round(block_s * t.rate_hz)))
        cuts = list(range(0, len(t), size))
        if len(cuts) > 1 and len(t) - cuts[-1] < size:
            cuts.pop()
        cuts.append(len(t))
        for lo, hi in zip(cuts[:-1], cuts[1:]):
            (a if n % 2 == 0 else b).append(t.slice(lo, hi))
            n += 1
    return a, b


def policy_tracks(regime: str, trials: Sequence[tuple[Rollout, tuple[float, float] | None]],
                  cfg: CriteriaCfg = CriteriaCfg()) -> tuple[list[PoseTrack], list[str]]:
    """The usable policy tracks of a regime and the names of the rollouts they come from.

    walk, run: the window [t0, t1) of each (rollout, window) (None: the whole rollout); a window
    without joint_pos / joint_vel, shorter than two samples, or with a fallen sample
    (``standing.fallen_mask``) is not used. getup: the ``getup_tracks`` within the window.
    """
    tracks, names = [], []
    for r, w in trials:
        t0, t1 = (-math.inf, math.inf) if w is None else w
        t = track_of_rollout(r, t0, t1)
        if t is None:
            continue
        if regime == "getup":
            got = getup_tracks(t, cfg)
        else:
            g = projected_gravity(t.base_quat_wxyz / np.linalg.norm(t.base_quat_wxyz, axis=1, keepdims=True))
            got = [] if fallen_mask(t.base_pos_w[:, 2], gate_signal(g[:, 2]), cfg).any() else [t]
        if got:
            tracks += got
            names.append(r.name)
    return tracks, names


def _median_cmd_vx(pairs) -> float | None:
    """Median commanded vx (m/s) over the samples of the (rollout, window) pairs; None if none."""
    vx = [r.cmd[(r.t_s >= t0 - 1e-9) & (r.t_s < t1 - 1e-9), 0]
          for r, w in pairs for t0, t1 in [(-math.inf, math.inf) if w is None else w]]
    vx = np.concatenate(vx) if vx else np.zeros(0)
    return float(np.median(vx)) if vx.size else None


def _null_or(x):
    return None if x is None or not math.isfinite(x) else float(x)


def regime_section(ref: StyleReference, tracks: Sequence[PoseTrack], fk: FootKinematics,
                   worst: int = WORST_FEATURES, trials: Sequence[str] = (), cmd_vx_mps: float | None = None) -> dict:
    """One regime's entry of the section (see ``style_section``) for policy tracks against a
    reference; null values where there is no track."""
    a, b = self_split(ref.tracks)
    out = {"clip": ref.clip, "clip_speed_mps": float(ref.speed_mps), "clip_samples": ref.samples,
           "clip_self_distance": (clip_distance(np.concatenate([t.features() for t in a]),
                                                np.concatenate([t.features() for t in b])) if a and b else None),
           "trials": list(trials), "cmd_vx_mps": _null_or(cmd_vx_mps), "samples": int(sum(len(t) for t in tracks)),
           "clip_distance": None, "per_group": None, "worst_features": [],
           "figures": {"policy": None, "clip": dict(ref.figures)}}
    tracks = [t for t in tracks if len(t) >= 2]
    if not tracks:
        out["samples"] = 0
        return out
    fp = np.concatenate([t.features() for t in tracks])
    per = feature_distances(fp, ref.features)
    spread = reference_spread(ref.features)
    order = np.argsort(-per, kind="stable")[:worst]
    out.update(
        clip_distance=float(per.mean()), per_group=group_means(per),
        worst_features=[{"name": FEATURE_NAMES[k], "distance": float(per[k]),
                         "policy_median": float(np.median(fp[:, k])), "clip_median": float(np.median(ref.features[:, k])),
                         "clip_spread": float(spread[k])} for k in order],
        figures={"policy": gait_figures(tracks, fk), "clip": dict(ref.figures)})
    return out


def style_section(trials: Mapping[str, Sequence[tuple[Rollout, tuple[float, float] | None]]],
                  refs: Mapping[str, StyleReference] | None = None, cfg: CriteriaCfg = CriteriaCfg(),
                  fk: FootKinematics | None = None, worst: int = WORST_FEATURES) -> dict:
    """metrics.json's ``style`` section.

    Args:
        trials: per regime (walk, run, getup; a missing regime counts as none), the policy's
            (rollout, (t0_s, t1_s) or None) pairs (``style_trials`` picks them from a suite).
        refs: ``clip_references()`` (built when None).

    Returns:
        {regime: {clip, clip_speed_mps, clip_samples, clip_self_distance (the clip scored against
        itself, ``self_split``: the floor of the scale), trials (names of the rollouts used),
        cmd_vx_mps (median commanded forward speed over the policy's samples), samples (policy
        frames), clip_distance (mean per-feature W1 / clip spread), per_group {GROUPS: mean},
        worst_features [{name, distance, policy_median, clip_median, clip_spread}] (largest first,
        ``worst`` rows), figures {policy, clip} (``gait_figures``)}}. No usable rollout:
        clip_distance, per_group, cmd_vx_mps and figures.policy are null, samples 0,
        worst_features []. Exact floats, never NaN.
    """
    fk = FootKinematics() if fk is None else fk
    refs = clip_references(fk=fk, cfg=cfg) if refs is None else refs
    out = {}
    for regime in REGIMES:
        pairs = list(trials.get(regime, ()))
        tracks, names = policy_tracks(regime, pairs, cfg)
        cmd = _median_cmd_vx([(r, w) for r, w in pairs if r.name in names]) if regime != "getup" else None
        out[regime] = regime_section(refs[regime], tracks, fk, worst, names, cmd)
    return out


def style_picks(scenarios, refs: Mapping[str, StyleReference],
                cfg: CriteriaCfg = CriteriaCfg()) -> dict[str, list[tuple[int, tuple[float, float] | None]]]:
    """Which trials of a suite ``style_section`` scores, as (index into scenarios, window).

    walk: the straight forward tracking trials (vy = wz = 0, vx > 0) in normal mode at the command
    nearest to the walk reference's speed_mps (the lower of a tie; every repeat of it); run: the
    same in fast mode for
    the run reference; window: the tracking window after cfg.settle_s (as the gait section).
    getup: every recovery trial, whole (window None).
    """
    out: dict[str, list] = {k: [] for k in REGIMES}
    for regime, mode in (("walk", "normal"), ("run", "fast")):
        cands = [(i, s.windows[0]) for i, s in enumerate(scenarios) if s.kind == "tracking" and s.windows
                 and s.windows[0].mode == mode and s.windows[0].target[0] > 0.0
                 and s.windows[0].target[1] == 0.0 and s.windows[0].target[2] == 0.0]
        if cands:
            vx = min((w.target[0] for _, w in cands), key=lambda v: abs(v - refs[regime].speed_mps))
            out[regime] = [(i, (w.t0_s + cfg.settle_s, w.t1_s)) for i, w in cands if w.target[0] == vx]
    out["getup"] = [(i, None) for i, s in enumerate(scenarios) if s.kind == "recovery"]
    return out


def style_trials(scenarios, rollouts: Sequence[Rollout], refs: Mapping[str, StyleReference],
                 cfg: CriteriaCfg = CriteriaCfg()) -> dict[str, list[tuple[Rollout, tuple[float, float] | None]]]:
    """``style_picks`` as (rollout, window) pairs for ``style_section``; rollouts[i] is the
    trial of scenarios[i]."""
    return {k: [(rollouts[i], w) for i, w in v] for k, v in style_picks(scenarios, refs, cfg).items()}
