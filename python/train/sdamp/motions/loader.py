"""Load and validate one LAFAN1-G1 CSV clip into MuJoCo's qpos layout (model joint order).

Rows and columns in messages count from 1, like a spreadsheet: row r is line r of the file
(there is no header), column c is field c of that line (``COLUMN_NAMES[c - 1]``).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sdamp.robot.gate import GATE_THRESHOLD, gate_signal
from sdamp.motions.dataset import COLUMN_NAMES, DATASET_JOINT_NAMES, NUM_COLUMNS, SOURCE_FPS
from sdamp.motions.model import ModelInfo
from sdamp.motions.quat import make_continuous, projected_gravity, quat_conjugate, quat_log, quat_mul, xyzw_to_wxyz

QUAT_NORM_TOL = 1e-3
"""Largest accepted | |q| - 1 | of a stored quaternion (the files round to 6 digits: ~1e-6)."""
MAX_ROOT_SPEED = 10.0
"""m/s: a root displacement faster than this between two frames is a jump (clips peak at 3.9)."""
MAX_ROOT_ANG_SPEED = 30.0
"""rad/s: an orientation change faster than this between two frames is a jump (clips peak at 9.7)."""
UPRIGHT_HEIGHT = 0.6
"""m: a pelvis this high is standing or crouching, so in most such frames it cannot be tilted past
the gate (|g_z + 1| > 0.6, a 66 deg tilt); used to spot a quaternion stored in the wrong order."""
MAX_TILTED_HIGH_FRACTION = 0.2
"""Largest plausible fraction of high frames (root z > UPRIGHT_HEIGHT) with |g_z + 1| > 0.6
(measured on the three clips: 0, 0 and 0.013; the same clips stored w,x,y,z and read as x,y,z,w:
0.65, 0.66 and 0.80)."""


class MotionFormatError(ValueError):
    """A clip file is malformed; ``str(err)`` names the file, row and column (1-based)."""

    def __init__(self, path, message: str, row: int | None = None, column: int | None = None):
        self.path, self.row, self.column = Path(path), row, column
        where = str(path)
        if row is not None:
            where += f": row {row}"
        if column is not None:
            label = COLUMN_NAMES[column - 1] if column <= len(COLUMN_NAMES) else "beyond the last column"
            where += ("," if row is not None else ":") + f" column {column} ({label})"
        super().__init__(f"{where}: {message}")


@dataclass(frozen=True)
class LimitReport:
    """Joint-limit violations of one clip, per joint in MODEL order.

    Attributes:
        joint_names: (29,) model order.
        frames_over: (29,) number of frames beyond the joint's range.
        max_excess: (29,) largest distance beyond the range, rad (0 where none).
        frames_any: number of frames with at least one joint beyond its range.
        clipped: whether the angles were clipped into the range.
    """

    joint_names: tuple[str, ...]
    frames_over: np.ndarray
    max_excess: np.ndarray
    frames_any: int
    clipped: bool

    @property
    def joints_over(self) -> int:
        """Joints with at least one violation."""
        return int(np.count_nonzero(self.frames_over))

    def lines(self) -> list[str]:
        """One line per violated joint: name, frames, max excess in rad."""
        return [f"{n}: {int(c)} frames, max excess {float(e)!r} rad" for n, c, e in
                zip(self.joint_names, self.frames_over, self.max_excess) if c > 0]


@dataclass(frozen=True)
class SourceClip:
    """A validated clip at its source rate, in MuJoCo's layout.

    Attributes:
        name: file stem.
        path: file it was read from.
        fps: source frame rate (30).
        qpos: (N, 36) pelvis position (world, m), quaternion w x y z (normalized, sign-continuous),
            29 joint angles in MODEL order (rad).
        limits: joint-limit violations before any clipping.
        sha256: SHA-256 of the file bytes.
    """

    name: str
    path: Path
    fps: float
    qpos: np.ndarray
    limits: LimitReport
    sha256: str = field(default="")


def parse_csv(path: str | Path) -> np.ndarray:
    """Parse a clip file to a float64 array (N, 36) in FILE column order. Raises MotionFormatError
    naming row and column for a wrong field count, an unparsable or a non-finite value."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise MotionFormatError(path, f"cannot read: {e}") from None
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        raise MotionFormatError(path, "file is empty")
    rows = []
    for r, line in enumerate(lines, start=1):
        fields = line.split(",")
        if len(fields) != NUM_COLUMNS:
            col = len(fields) + 1 if len(fields) < NUM_COLUMNS else NUM_COLUMNS + 1
            raise MotionFormatError(path, f"{len(fields)} columns, expected {NUM_COLUMNS}", r, col)
        try:
            rows.append([float(f) for f in fields])
        except ValueError:
            for c, f in enumerate(fields, start=1):
                try:
                    float(f)
                except ValueError:
                    raise MotionFormatError(path, f"value {f.strip()!r} is not a number", r, c) from None
    data = np.array(rows, dtype=np.float64)
    bad = ~np.isfinite(data)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise MotionFormatError(path, f"value {float(data[r, c])!r} is not finite", int(r) + 1, int(c) + 1)
    return data


def _check_quaternions(path: Path, q_xyzw: np.ndarray) -> None:
    norm = np.linalg.norm(q_xyzw, axis=1)
    bad = np.abs(norm - 1.0) > QUAT_NORM_TOL
    if bad.any():
        r = int(np.argmax(bad))
        raise MotionFormatError(
            path, f"quaternion (columns 4-7) has norm {float(norm[r])!r}, expected 1 within {QUAT_NORM_TOL}", r + 1, 4)


def _check_quat_order(path: Path, root_z: np.ndarray, q_xyzw: np.ndarray) -> None:
    high = root_z > UPRIGHT_HEIGHT
    if np.count_nonzero(high) < 10:
        return
    tilted = lambda q_wxyz: float(np.mean(gate_signal(projected_gravity(q_wxyz[high])[:, 2]) > GATE_THRESHOLD))
    as_xyzw = tilted(xyzw_to_wxyz(q_xyzw))
    as_wxyz = tilted(q_xyzw)
    if as_xyzw > MAX_TILTED_HIGH_FRACTION and as_wxyz < as_xyzw:
        raise MotionFormatError(
            path, f"implausible gravity: read as x,y,z,w, {as_xyzw:.0%} of the frames with the pelvis above "
            f"{UPRIGHT_HEIGHT} m are tilted past the gate |g_z + 1| > {GATE_THRESHOLD} ({as_wxyz:.0%} if read as w,x,y,z); the quaternion "
            "looks stored in w,x,y,z order (load it with quat_order='wxyz' if it is)", None, 4)


def _check_jumps(path: Path, pos: np.ndarray, q_wxyz: np.ndarray, fps: float) -> None:
    if pos.shape[0] < 2:
        return
    step = np.abs(np.diff(pos, axis=0))
    dist = np.linalg.norm(step, axis=1)
    r = int(np.argmax(dist))
    if dist[r] * fps > MAX_ROOT_SPEED:
        c = int(np.argmax(step[r])) + 1
        raise MotionFormatError(path, f"root jumps {float(dist[r])!r} m from the previous row "
                                f"({dist[r] * fps:.1f} m/s > {MAX_ROOT_SPEED} m/s)", r + 2, c)
    angle = np.linalg.norm(quat_log(quat_mul(quat_conjugate(q_wxyz[:-1]), q_wxyz[1:])), axis=1)
    r = int(np.argmax(angle))
    if angle[r] * fps > MAX_ROOT_ANG_SPEED:
        raise MotionFormatError(path, f"root orientation jumps {float(angle[r])!r} rad from the previous row "
                                f"({angle[r] * fps:.1f} rad/s > {MAX_ROOT_ANG_SPEED} rad/s)", r + 2, 4)


def load_csv(path: str | Path, info: ModelInfo, *, clip_to_limits: bool = False, quat_order: str = "xyzw",
             fps: float = SOURCE_FPS) -> SourceClip:
    """Read, validate and convert one clip file.

    Args:
        path: the CSV (36 columns: root xyz, quaternion, 29 joints in dataset order).
        info: model layout (``sdamp.motions.model.model_info``); joints are mapped BY NAME from the
            dataset order (``DATASET_JOINT_NAMES``) into ``info.joint_names`` order.
        clip_to_limits: clip joint angles into the model's ranges (they are always reported).
        quat_order: the file's quaternion order, "xyzw" (the dataset) or "wxyz" (an explicit
            override for files known to be scalar-first; a scalar-first file read as "xyzw" is
            detected and rejected).
        fps: the file's frame rate.

    Returns: SourceClip with qpos (N, 36) in MuJoCo layout.
    Raises: MotionFormatError naming file, row and column.
    """
    path = Path(path)
    raw = parse_csv(path)
    if raw.shape[0] < 2:
        raise MotionFormatError(path, f"{raw.shape[0]} row; a clip needs at least 2 frames")
    pos = raw[:, 0:3]
    q_file = raw[:, 3:7]
    if quat_order == "xyzw":
        _check_quaternions(path, q_file)
        _check_quat_order(path, pos[:, 2], q_file)
        quat = xyzw_to_wxyz(q_file)
    elif quat_order == "wxyz":
        _check_quaternions(path, q_file)
        quat = q_file.copy()
    else:
        raise ValueError(f"quat_order must be 'xyzw' or 'wxyz', got {quat_order!r}")
    quat = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    _check_jumps(path, pos, quat, fps)
    quat = make_continuous(quat)
    joints = np.empty((raw.shape[0], len(info.joint_names)))
    joints[:, info.index_of(DATASET_JOINT_NAMES)] = raw[:, 7:]
    lo, hi = info.joint_range[:, 0], info.joint_range[:, 1]
    excess = np.maximum(lo - joints, 0.0) + np.maximum(joints - hi, 0.0)
    limits = LimitReport(info.joint_names, np.count_nonzero(excess > 0.0, axis=0), excess.max(axis=0),
                         int(np.count_nonzero((excess > 0.0).any(axis=1))), clip_to_limits)
    if clip_to_limits:
        joints = np.clip(joints, lo, hi)
    qpos = np.concatenate([pos, quat, joints], axis=1)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    return SourceClip(path.stem, path, fps, qpos, limits, digest)
