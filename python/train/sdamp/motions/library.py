"""The reference-motion library: the three clips as MuJoCo states, AMP features and transitions."""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import mujoco
import numpy as np

import sdamp
from sdamp.robot.gate import gate_signal
from sdamp.motions.dataset import CLIP_NAMES, clip_filename
from sdamp.motions.features import (FEATURE_DIM, FEATURE_LAYOUT, KEY_BODIES, feature_names, amp_features,
                                    key_body_pos_b)
from sdamp.motions.loader import LimitReport, load_csv
from sdamp.motions.model import MODEL_PATH, ModelInfo, load_model, model_info
from sdamp.motions.quat import projected_gravity
from sdamp.motions.resample import POLICY_RATE_HZ, to_motion

CACHE_SCHEMA_VERSION = 1
"""Bumped whenever features, resampling or the cache layout change (it is part of the cache key)."""


def default_data_dir() -> Path:
    """``$SDAMP_MOTIONS_DATA`` if set, else ``sdamp.MOTIONS_DATA_DIR`` (motions/data/)."""
    env = os.environ.get("SDAMP_MOTIONS_DATA")
    return Path(env) if env else sdamp.MOTIONS_DATA_DIR


@dataclass(frozen=True)
class ClipData:
    """One clip in the library (M frames at ``rate_hz``; N frames at the source rate).

    Attributes:
        name: clip name (file stem).
        rate_hz: rate of every per-frame array below.
        qpos: (M, 36) MuJoCo qpos (model joint order).
        qvel: (M, 35) MuJoCo qvel (linear WORLD, angular BODY).
        features: (M, F) ``amp_features`` of each frame.
        gate: (M,) gate signal |g_z + 1| of each frame.
        speed: (M,) planar root speed |v_xy| (world), m/s.
        source_gate: (N,) gate signal at the source rate (30 fps).
        limits: joint-limit violations of the source frames.
        sha256: SHA-256 of the CSV.
    """

    name: str
    rate_hz: float
    qpos: np.ndarray
    qvel: np.ndarray
    features: np.ndarray
    gate: np.ndarray
    speed: np.ndarray
    source_gate: np.ndarray
    limits: LimitReport
    sha256: str

    @property
    def num_frames(self) -> int:
        return self.qpos.shape[0]

    @property
    def duration_s(self) -> float:
        return (self.num_frames - 1) / self.rate_hz


class TransitionBatch(NamedTuple):
    """Expert transitions (s_t, s_t+1), both frames from the same clip. numpy arrays.

    state, next_state: (n, F) float32 features; gate: (n,) float32 |g_z + 1| of s_t;
    speed: (n,) float32 planar root speed at s_t (m/s); frame: (n,) int64 index t in the clip.
    """

    state: np.ndarray
    next_state: np.ndarray
    gate: np.ndarray
    speed: np.ndarray
    frame: np.ndarray


class StateBatch(NamedTuple):
    """Reference states for initialization. numpy float64 arrays in MuJoCo layout.

    qpos: (n, 36); qvel: (n, 35) (linear WORLD, angular BODY); frame: (n,) int64 index in the clip.
    """

    qpos: np.ndarray
    qvel: np.ndarray
    frame: np.ndarray


def load_clip(path: str | Path, model: mujoco.MjModel, info: ModelInfo, rate_hz: float = POLICY_RATE_HZ,
              clip_to_limits: bool = False, name: str | None = None) -> ClipData:
    """Load, validate, resample and featurize one CSV clip (see ``MotionLibrary``).

    Raises MotionFormatError naming file, row and column.
    """
    path = Path(path)
    name = path.stem if name is None else name
    src = load_csv(path, info, clip_to_limits=clip_to_limits)
    motion = to_motion(src, rate_hz)
    feats = amp_features(motion.qpos, motion.qvel, key_body_pos_b(model, motion.qpos))
    return ClipData(
        name=name, rate_hz=rate_hz, qpos=motion.qpos, qvel=motion.qvel, features=feats,
        gate=gate_signal(projected_gravity(motion.qpos[:, 3:7])[:, 2]),
        speed=np.linalg.norm(motion.qvel[:, 0:2], axis=1),
        source_gate=gate_signal(projected_gravity(src.qpos[:, 3:7])[:, 2]),
        limits=src.limits, sha256=src.sha256,
    )


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


class MotionLibrary:
    """The reference clips at the policy rate with their AMP features.

    Usage::

        lib = MotionLibrary()                     # motions/data/ (or $SDAMP_MOTIONS_DATA)
        rng = np.random.default_rng(0)
        batch = lib.sample_transitions("run1_subject2", 4096, rng)     # expert (s, s') pairs
        init = lib.sample_states("walk1_subject1", 64, rng, speed_range=(0.0, 1.0))

    Arrays are numpy (convert with ``torch.from_numpy``). Transitions pair frame t with t + 1 of
    the SAME clip only. Features are ``sdamp.motions.features.amp_features`` of each frame, with
    key bodies from MuJoCo forward kinematics of the project MJCF.

    Args:
        data_dir: folder with ``NAME.csv`` for each clip (default ``default_data_dir()``).
        clips: clip names to load (default the three of the paper, ``CLIP_NAMES``).
        model_path: robot MJCF (default ``assets/g1/g1_29dof.xml``).
        rate_hz: resampling rate (default 50 Hz, the policy rate).
        clip_to_limits: clip joint angles into the model's ranges.
        cache: an npz written by ``save_cache`` (``tools/motions.py features``): loaded when its
            key (hash of the CSVs, the MJCF and the settings) matches; otherwise the clips are
            processed and the file is rewritten. None: no cache.
    Raises: MotionFormatError for a malformed clip; FileNotFoundError naming a missing clip.
    """

    def __init__(self, data_dir: str | Path | None = None, *, clips=CLIP_NAMES, model_path: str | Path | None = None,
                 rate_hz: float = POLICY_RATE_HZ, clip_to_limits: bool = False, cache: str | Path | None = None):
        self.data_dir = Path(data_dir) if data_dir is not None else default_data_dir()
        self.model_path = Path(model_path) if model_path is not None else MODEL_PATH
        self.model = load_model(self.model_path)
        self.info = model_info(self.model, self.model_path)
        self.rate_hz = float(rate_hz)
        self.clip_to_limits = bool(clip_to_limits)
        paths = {}
        for name in clips:
            p = self.data_dir / clip_filename(name)
            if not p.is_file():
                raise FileNotFoundError(f"{p}: clip {name!r} not found (run: python tools/motions.py fetch)")
            paths[name] = p
        self.cache_key = self._cache_key({n: _sha256(p) for n, p in paths.items()})
        self.loaded_from_cache = False
        self.clips: dict[str, ClipData] = {}
        if cache is not None and self._load_cache(Path(cache)):
            self.loaded_from_cache = True
        else:
            self.clips = {n: load_clip(p, self.model, self.info, self.rate_hz, self.clip_to_limits, n)
                          for n, p in paths.items()}
            if cache is not None:
                self.save_cache(cache)
        self.feature_layout: dict[str, slice] = dict(FEATURE_LAYOUT)
        self.feature_dim: int = FEATURE_DIM
        self.feature_names: tuple[str, ...] = feature_names(self.info.joint_names)

    @property
    def clip_names(self) -> tuple[str, ...]:
        return tuple(self.clips)

    def __getitem__(self, name: str) -> ClipData:
        try:
            return self.clips[name]
        except KeyError:
            raise KeyError(f"no clip {name!r}; loaded: {list(self.clips)}") from None

    def transitions(self, clip_name: str) -> TransitionBatch:
        """All (M - 1) transitions of one clip in frame order (float32 features)."""
        c = self[clip_name]
        t = np.arange(c.num_frames - 1)
        return self._batch(c, t)

    def sample_transitions(self, clip_name: str, n: int, generator: np.random.Generator,
                           speed_range: tuple[float, float] | None = None) -> TransitionBatch:
        """n transitions of one clip drawn uniformly with replacement (optionally only those whose
        s_t has planar speed in [lo, hi] m/s). Returns numpy arrays (see TransitionBatch)."""
        c = self[clip_name]
        t = self._eligible(c, speed_range, c.num_frames - 1)
        return self._batch(c, t[generator.integers(0, t.size, size=n)])

    def sample_states(self, clip_name: str, n: int, generator: np.random.Generator,
                      speed_range: tuple[float, float] | None = None, frames: np.ndarray | None = None) -> StateBatch:
        """n frames of one clip drawn uniformly with replacement (optionally with planar speed in
        [lo, hi] m/s, optionally only among the frame indices ``frames``), for reference-state
        initialization. Returns float64 qpos (n, 36), qvel (n, 35)."""
        c = self[clip_name]
        t = self._eligible(c, speed_range, c.num_frames)
        if frames is not None:
            t = np.intersect1d(t, np.asarray(frames, dtype=np.int64))
            if t.size == 0:
                raise ValueError(f"clip {c.name!r}: no frame among the {len(frames)} given is eligible")
        t = t[generator.integers(0, t.size, size=n)]
        return StateBatch(c.qpos[t].copy(), c.qvel[t].copy(), t)

    @staticmethod
    def _eligible(c: ClipData, speed_range, count: int) -> np.ndarray:
        t = np.arange(count)
        if speed_range is not None:
            lo, hi = speed_range
            t = t[(c.speed[:count] >= lo) & (c.speed[:count] <= hi)]
            if t.size == 0:
                raise ValueError(f"clip {c.name!r} has no frame with planar speed in [{lo}, {hi}] m/s")
        return t

    @staticmethod
    def _batch(c: ClipData, t: np.ndarray) -> TransitionBatch:
        return TransitionBatch(
            c.features[t].astype(np.float32), c.features[t + 1].astype(np.float32),
            c.gate[t].astype(np.float32), c.speed[t].astype(np.float32), t.astype(np.int64))

    def _cache_key(self, clip_sha: dict[str, str]) -> str:
        spec = {
            "schema_version": CACHE_SCHEMA_VERSION, "rate_hz": self.rate_hz, "clip_to_limits": self.clip_to_limits,
            "model_sha256": self.info.sha256, "clips": clip_sha, "key_bodies": list(KEY_BODIES),
            "feature_layout": {k: [s.start, s.stop] for k, s in FEATURE_LAYOUT.items()},
        }
        return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()

    _ARRAYS = ("qpos", "qvel", "features", "gate", "speed", "source_gate")

    def save_cache(self, path: str | Path) -> None:
        """Write the processed clips to an npz: the cache key (``cache_key``), the feature layout
        (JSON, term -> [start, stop]), feature names and, per clip, every array of ClipData."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {
            "cache_key": np.array(self.cache_key),
            "feature_layout_json": np.array(json.dumps({k: [s.start, s.stop] for k, s in FEATURE_LAYOUT.items()})),
            "feature_names": np.array(feature_names(self.info.joint_names)),
            "clip_names": np.array(list(self.clips)),
        }
        for name, c in self.clips.items():
            for k in self._ARRAYS:
                arrays[f"{name}/{k}"] = getattr(c, k)
            arrays[f"{name}/limits_frames_over"] = c.limits.frames_over
            arrays[f"{name}/limits_max_excess"] = c.limits.max_excess
            arrays[f"{name}/limits_frames_any"] = np.array(c.limits.frames_any)
            arrays[f"{name}/sha256"] = np.array(c.sha256)
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez(tmp, **arrays)
        os.replace(tmp, path)

    def _load_cache(self, path: Path) -> bool:
        if not path.is_file():
            return False
        try:
            with np.load(path, allow_pickle=False) as z:
                if str(z["cache_key"]) != self.cache_key:
                    return False
                clips = {}
                for name in (str(n) for n in z["clip_names"]):
                    a = {k: z[f"{name}/{k}"] for k in self._ARRAYS}
                    limits = LimitReport(self.info.joint_names, z[f"{name}/limits_frames_over"],
                                         z[f"{name}/limits_max_excess"], int(z[f"{name}/limits_frames_any"]),
                                         self.clip_to_limits)
                    clips[name] = ClipData(name=name, rate_hz=self.rate_hz, limits=limits,
                                           sha256=str(z[f"{name}/sha256"]), **a)
        except (OSError, KeyError, ValueError):
            return False
        self.clips = clips
        return True
