"""The held-out start-pose bank of the evaluation's get-up trials (issue 27).

Training starts its fallen robots near a few fixed poses (``sdamp.envs.resets``: laid flat with
small noise, or dropped; the recovery clip's frames); the evaluation's fixed starts
(``sdamp.envs.startpose``) are the centre of that distribution. The bank draws start poses that
training has not seen, from an evaluation seed only (``sdamp.robot.seeds.EVAL_SEED_SETS``), in
seven families (``FAMILIES``; the procedures are ``_DRAW``'s functions, the numbers ``BankCfg``):

- ``flat_prone``, ``flat_supine``, ``flat_side``: lying flat (training's ``resets.lying_quat``;
  side: the left or right flank, one draw), yaw U[-pi, pi), tilted by U(+-tilt_noise_rad) about
  world x and y; joints ``g1.DEFAULT_JOINT_POS`` + U(+-joint_noise_rad), a multiple of the flat
  noise of training's cache.
- ``drop``: an orientation uniform on SO(3), every joint uniform over the central
  ``drop_range_fraction`` of its range, lowest point lifted U(drop_lift_m) above the floor; it
  falls during the trial's limp phase.
- ``sitting``, ``kneeling``: hand-made joint templates (``SITTING``, ``KNEELING``) + the same joint
  and tilt noise, yaw U[-pi, pi).
- ``clip_lying``: a frame of the recovery clip in which the robot is down (``standing.fallen_mask``
  of the clip's pelvis height and gate), drawn by the rng, joints mapped to motor order by name
  and clamped into range, turned about world z by U[-pi, pi).

Every family except ``drop`` is placed with its lowest point ``clearance_m`` above the floor.

Draws: pose ``index`` of ``family`` comes from ``numpy.random.SeedSequence([seed, EVAL_STREAM,
BANK_WORD, FAMILY_IDS[family], index])``; a rejected candidate is redrawn from the same
generator, so a bank is a function of (seed, per_family, BankCfg, model, clip). A candidate is
rejected when two of the robot's own geoms overlap by more than ``max_self_penetration_m`` or,
for ``clip_lying``, when the placed pose is not down; ``Pose.redraws`` counts the rejections.

File (``save_bank`` / ``load_bank``): JSON with ``schema_version``, ``seed``, ``seed_set``,
``joint_names`` (the order of every ``joint_pos``), ``procedure`` (the parameters of the draws)
and ``poses`` (``Pose.to_dict``), floats exact (``json.dump``).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np

from sdamp import ASSETS_DIR
from sdamp.config.env_cfg import ResetCfg
from sdamp.envs import resets
from sdamp.envs.startpose import axis_angle, penetration_m, place_on_floor, quat_mul, set_pose
from sdamp.eval.suites import EVAL_STREAM
from sdamp.motions.dataset import RECOVERY_CLIP, clip_filename
from sdamp.motions.library import default_data_dir, load_clip
from sdamp.motions.model import model_info
from sdamp.motions.quat import projected_gravity
from sdamp.robot import g1
from sdamp.robot.gate import gate_signal
from sdamp.robot.seeds import EVAL_SEED_SETS, seed_set
from sdamp.robot.standing import CriteriaCfg, fallen_mask

SCHEMA_VERSION = 1
BANK_WORD = 0x0B0A5E5B
"""The bank's word in its SeedSequence, after EVAL_STREAM: keeps its draws apart from the trials'."""

FAMILIES = ("flat_prone", "flat_supine", "flat_side", "drop", "sitting", "kneeling", "clip_lying")
FAMILY_IDS = {name: i + 1 for i, name in enumerate(FAMILIES)}

SITTING = {"hip_pitch": -1.3, "knee": 0.3, "ankle_pitch": 0.0, "shoulder_pitch": 0.8, "elbow": 1.3}
"""Joint template of a G1 sitting on the floor, rad, both sides (other joints: the default pose),
with the pelvis pitched SITTING_PITCH_RAD: hips flexed 1.3 rad (hip pitch < 0 swings the thigh
forward) and the torso leaning back 0.3 rad, so the thighs lie on the floor pointing forward; knees
bent 0.3 rad (knee > 0 bends), feet square to the shins; arms swung back (shoulder pitch > 0) and
nearly straight (the G1's elbow is bent 90 deg at 0 and straightens as it grows), hands down beside
the hips. Placed, the pelvis is about 0.24 m above the floor (checked by rendering the pose)."""
SITTING_PITCH_RAD = -0.3
"""Pitch of the sitting pelvis about its y axis, rad (< 0: leaning back)."""

KNEELING = {"hip_pitch": 0.0, "knee": 1.95, "ankle_pitch": -0.2}
"""Joint template of a G1 kneeling upright, rad, both sides (other joints: the default pose), pelvis
upright: thighs vertical (hip pitch 0), knees bent 1.95 rad so the knees rest on the floor and the
shins rise 0.4 rad behind them, ankles flexed 0.2 rad toes-up (ankle pitch < 0) with the toes
tucked under just above the floor (the ankle's 0.52 rad of plantar flexion cannot lay the foot
flat); arms at the default pose. Placed, the pelvis is about 0.49 m above the floor (checked by
rendering the pose)."""
KNEELING_PITCH_RAD = 0.0


TRAINING_FLAT_JOINT_NOISE_RAD = resets.FLAT_JOINT_NOISE_RAD
TRAINING_FLAT_TILT_NOISE_RAD = resets.FLAT_TILT_NOISE_RAD
TRAINING_FLAT_CLEARANCE_M = resets.FLAT_CLEARANCE_M


@dataclass(frozen=True)
class BankCfg:
    """The numbers of the bank's procedures.

    Attributes:
        joint_noise_factor: joint noise of the flat, sitting and kneeling families as a multiple of
            training's flat joint noise (``TRAINING_FLAT_JOINT_NOISE_RAD``): 3x, so most of their
            joint draws lie outside what training's cache holds.
        tilt_noise_factor: tilt noise (about world x and y, each) as a multiple of training's flat
            tilt noise: 1.5x, wider than training's and still lying.
        clearance_m: lowest point above the floor of every family but ``drop``, m (training's flat
            starts' clearance, as g1_sim's).
        drop_range_fraction: ``drop`` joints are uniform over this central share of each range.
        drop_lift_m: ``drop``'s lowest point lies U(lo, hi) above the floor, m.
        max_self_penetration_m: deepest allowed overlap of two of the robot's own geoms, m
            (training's limit for its clip starts, ``ResetCfg.rsi_max_self_penetration_m``).
        max_redraws: a pose that needs more rejections than this is an error.
    """

    joint_noise_factor: float = 3.0
    tilt_noise_factor: float = 1.5
    clearance_m: float = TRAINING_FLAT_CLEARANCE_M
    drop_range_fraction: float = 0.8
    drop_lift_m: tuple[float, float] = (0.2, 0.5)
    max_self_penetration_m: float = ResetCfg().rsi_max_self_penetration_m
    max_redraws: int = 200

    @property
    def joint_noise_rad(self) -> float:
        return self.joint_noise_factor * TRAINING_FLAT_JOINT_NOISE_RAD

    @property
    def tilt_noise_rad(self) -> float:
        return self.tilt_noise_factor * TRAINING_FLAT_TILT_NOISE_RAD

    def procedure(self) -> dict:
        """The parameters written into a bank file."""
        crit = CriteriaCfg()
        return {
            **dataclasses.asdict(self), "drop_lift_m": list(self.drop_lift_m),
            "joint_noise_rad": self.joint_noise_rad, "tilt_noise_rad": self.tilt_noise_rad,
            "training_flat_joint_noise_rad": TRAINING_FLAT_JOINT_NOISE_RAD,
            "training_flat_tilt_noise_rad": TRAINING_FLAT_TILT_NOISE_RAD,
            "eval_stream": EVAL_STREAM, "bank_word": BANK_WORD, "family_ids": dict(FAMILY_IDS),
            "sitting": {"joints": dict(SITTING), "pitch_rad": SITTING_PITCH_RAD},
            "kneeling": {"joints": dict(KNEELING), "pitch_rad": KNEELING_PITCH_RAD},
            "clip": RECOVERY_CLIP, "fall_height_m": crit.fall_height_m, "gate_threshold": crit.gate_threshold,
        }


class PoseBankError(ValueError):
    """A bank file is malformed; the message names the file and the field."""


@dataclass(frozen=True)
class Pose:
    """One start pose, placed on the floor (or, ``drop``, above it), at rest.

    Attributes:
        family: one of ``FAMILIES``.
        index: its index within the family.
        base_pos_w: pelvis position, world frame, m (x = y = 0). Shape: (3,).
        base_quat_wxyz: pelvis orientation, world frame, unit (w, x, y, z). Shape: (4,).
        joint_pos: hinge angles in motor order (``g1.JOINT_NAMES``), rad. Shape: (29,).
        redraws: candidates rejected before this one.
    """

    family: str
    index: int
    base_pos_w: tuple[float, ...]
    base_quat_wxyz: tuple[float, ...]
    joint_pos: tuple[float, ...]
    redraws: int = 0

    def __post_init__(self):
        for name, n in (("base_pos_w", 3), ("base_quat_wxyz", 4), ("joint_pos", g1.NUM_JOINTS)):
            v = tuple(float(x) for x in getattr(self, name))
            if len(v) != n:
                raise ValueError(f"Pose.{name}: {len(v)} values, expected {n}")
            object.__setattr__(self, name, v)

    def to_dict(self) -> dict:
        return {"family": self.family, "index": self.index, "redraws": self.redraws,
                "base_pos_w": list(self.base_pos_w), "base_quat_wxyz": list(self.base_quat_wxyz),
                "joint_pos": list(self.joint_pos)}

    @classmethod
    def from_dict(cls, d: dict, where: str = "pose") -> "Pose":
        """Inverse of ``to_dict``; raises PoseBankError naming ``where``.field for a missing field,
        a wrong length, a non-finite number, an unknown family or a quaternion that is not unit
        (joint ranges are ``load_bank``'s to check)."""
        return _parse_pose(d, where)


class _Model:
    """What the draws read from the compiled scene: joint ranges in motor order and scratch data."""

    def __init__(self, model: mujoco.MjModel):
        if not np.any(model.geom_bodyid == 0):
            raise ValueError("make_bank: the model has no floor (no geom on the world body); give the scene, "
                             f"e.g. {ASSETS_DIR / 'scene.xml'}")
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in g1.JOINT_NAMES]
        missing = [n for n, j in zip(g1.JOINT_NAMES, ids) if j < 0]
        if missing:
            raise ValueError(f"make_bank: the model has no joints {missing}")
        self.model = model
        self.data = mujoco.MjData(model)
        self.lo = np.array([model.jnt_range[j][0] for j in ids])
        self.hi = np.array([model.jnt_range[j][1] for j in ids])


def default_model() -> mujoco.MjModel:
    """The evaluation's scene (assets/g1/scene.xml), the python backend's model."""
    return mujoco.MjModel.from_xml_path(str(ASSETS_DIR / "scene.xml"))


def joint_ranges(model: mujoco.MjModel | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) joint limits in motor order, rad. Shapes: (29,), (29,)."""
    m = _Model(model if model is not None else default_model())
    return m.lo.copy(), m.hi.copy()


def template_joints(template: dict[str, float]) -> np.ndarray:
    """Motor-order joints of a template keyed by the joint name without side and ``_joint``
    (``knee``: both knees); other joints keep ``g1.DEFAULT_JOINT_POS``. Shape: (29,), rad."""
    q = g1.DEFAULT_JOINT_POS.copy()
    keys = [n.removeprefix("left_").removeprefix("right_").removesuffix("_joint") for n in g1.JOINT_NAMES]
    unknown = set(template) - set(keys)
    if unknown:
        raise ValueError(f"template_joints: {sorted(unknown)} name no joint of g1.JOINT_NAMES")
    for i, k in enumerate(keys):
        q[i] = template.get(k, q[i])
    return q


Candidate = tuple[np.ndarray, np.ndarray, float]
"""(base_quat_wxyz (4,), joint_pos (29,) motor order rad, lowest point above the floor m)."""


@dataclass
class _Ctx:
    cfg: BankCfg
    m: _Model
    clip_joints: np.ndarray | None = None
    """(F, 29) motor-order joints of the recovery clip's down frames."""
    clip_quat: np.ndarray | None = None
    """(F, 4) pelvis orientations (w, x, y, z) of those frames."""


def _noisy(ctx: _Ctx, q: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    noise = ctx.cfg.joint_noise_rad * rng.uniform(-1.0, 1.0, g1.NUM_JOINTS)
    return np.clip(q + noise, ctx.m.lo, ctx.m.hi)


def _flat(lying: Callable[[np.random.Generator], int]):
    """A flat family: ``lying(rng)`` indexes ``resets.LYING_POSES``."""
    def draw(ctx: _Ctx, rng: np.random.Generator) -> Candidate:
        pose = lying(rng)
        yaw = rng.uniform(-math.pi, math.pi)
        quat = resets.lying_quat(np.array([pose]), np.array([yaw]), ctx.cfg.tilt_noise_rad, rng)[0]
        return quat, _noisy(ctx, g1.DEFAULT_JOINT_POS, rng), ctx.cfg.clearance_m
    return draw


def _template(joints: dict[str, float], pitch_rad: float):
    """A hand-made family: the template's joints and pelvis pitch, tilted, turned, with noise."""
    q0 = template_joints(joints)

    def draw(ctx: _Ctx, rng: np.random.Generator) -> Candidate:
        yaw = rng.uniform(-math.pi, math.pi)
        tx, ty = rng.uniform(-ctx.cfg.tilt_noise_rad, ctx.cfg.tilt_noise_rad, 2)
        quat = quat_mul(axis_angle(0, 0, 1, yaw), quat_mul(axis_angle(1, 0, 0, tx), quat_mul(
            axis_angle(0, 1, 0, ty), axis_angle(0, 1, 0, pitch_rad))))
        return quat, _noisy(ctx, q0, rng), ctx.cfg.clearance_m
    return draw


def _drop(ctx: _Ctx, rng: np.random.Generator) -> Candidate:
    quat = resets.random_quat(1, rng)[0]
    mid, span = 0.5 * (ctx.m.lo + ctx.m.hi), ctx.m.hi - ctx.m.lo
    q = mid + ctx.cfg.drop_range_fraction * span * rng.uniform(-0.5, 0.5, g1.NUM_JOINTS)
    return quat, np.clip(q, ctx.m.lo, ctx.m.hi), float(rng.uniform(*ctx.cfg.drop_lift_m))


def _clip_lying(ctx: _Ctx, rng: np.random.Generator) -> Candidate:
    f = int(rng.integers(len(ctx.clip_joints)))
    yaw = rng.uniform(-math.pi, math.pi)
    quat = quat_mul(axis_angle(0, 0, 1, yaw), ctx.clip_quat[f])
    return quat, np.clip(ctx.clip_joints[f], ctx.m.lo, ctx.m.hi), ctx.cfg.clearance_m


_DRAW: dict[str, Callable[[_Ctx, np.random.Generator], Candidate]] = {
    "flat_prone": _flat(lambda rng: resets.LYING_POSES.index("prone")),
    "flat_supine": _flat(lambda rng: resets.LYING_POSES.index("supine")),
    "flat_side": _flat(lambda rng: resets.LYING_POSES.index(("left", "right")[int(rng.integers(2))])),
    "drop": _drop,
    "sitting": _template(SITTING, SITTING_PITCH_RAD),
    "kneeling": _template(KNEELING, KNEELING_PITCH_RAD),
    "clip_lying": _clip_lying,
}
assert tuple(_DRAW) == FAMILIES


def is_down(base_pos_w, base_quat_wxyz) -> bool:
    """The criteria's fallen rule on one pose: pelvis below ``fall_height_m`` or the gate on the
    rec branch (``standing.fallen_mask``)."""
    q = np.asarray(base_quat_wxyz, dtype=np.float64)
    g_z = float(projected_gravity(q[None])[0, 2])
    return bool(fallen_mask(np.array([base_pos_w[2]]), gate_signal(np.array([g_z])))[0])


def load_clip_down_frames(model: mujoco.MjModel, clip_dir: str | Path | None = None) -> tuple[np.ndarray, np.ndarray, str]:
    """The recovery clip's frames in which the robot is down (``standing.fallen_mask`` of the
    clip's pelvis height and gate), at the policy rate.

    Returns:
        joints (F, 29) motor order rad (mapped by name), pelvis orientations (F, 4) (w, x, y, z),
        the CSV's sha256.
    Raises: FileNotFoundError naming the missing clip.
    """
    path = Path(clip_dir if clip_dir is not None else default_data_dir()) / clip_filename(RECOVERY_CLIP)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: clip {RECOVERY_CLIP!r} not found (run: python tools/motions.py fetch)")
    info = model_info(model)
    clip = load_clip(path, model, info, name=RECOVERY_CLIP)
    down = fallen_mask(clip.qpos[:, 2], clip.gate)
    if not down.any():
        raise ValueError(f"{path}: no frame of {RECOVERY_CLIP} is down")
    motor = info.index_of(g1.JOINT_NAMES)
    joints = clip.qpos[down][:, 7:][:, motor]
    return joints, clip.qpos[down, 3:7], clip.sha256


def _place(ctx: _Ctx, cand: Candidate) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The candidate written into the scratch data, started below the floor (so it penetrates)
    and raised until its lowest point is the candidate's height above it. Returns (base_pos_w,
    base_quat_wxyz, joint_pos motor order, robot-robot penetration m)."""
    m, d = ctx.m.model, ctx.m.data
    quat, joints, height = cand
    set_pose(m, d, (0.0, 0.0, -1.0), quat, joints)
    place_on_floor(m, d, height)
    mujoco.mj_forward(m, d)
    floor_pen, self_pen = penetration_m(m, d)
    if floor_pen > 0.0:
        raise RuntimeError(f"make_bank: a placed pose penetrates the floor by {floor_pen} m")
    return d.qpos[0:3].copy(), d.qpos[3:7] / np.linalg.norm(d.qpos[3:7]), np.clip(joints, ctx.m.lo, ctx.m.hi), self_pen


def _draw_pose(ctx: _Ctx, seed: int, family: str, index: int) -> Pose:
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), EVAL_STREAM, BANK_WORD, FAMILY_IDS[family], int(index)]))
    for redraws in range(ctx.cfg.max_redraws + 1):
        pos, quat, joints, self_pen = _place(ctx, _DRAW[family](ctx, rng))
        if self_pen > ctx.cfg.max_self_penetration_m:
            continue
        if family == "clip_lying" and not is_down(pos, quat):
            continue
        return Pose(family, index, tuple(pos), tuple(quat), tuple(joints), redraws)
    raise RuntimeError(f"make_bank: {family} pose {index} of seed {seed}: no valid candidate in "
                       f"{ctx.cfg.max_redraws + 1} draws")


def check_eval_seed(seed: int, what: str = "seed") -> str:
    """The seed set (dev or release) of an evaluation seed; a ValueError naming ``what``, the
    seed and the ranges for any other."""
    name = seed_set(seed) if isinstance(seed, int) and not isinstance(seed, bool) else None
    if name is None:
        ranges = ", ".join(f"{n} [{r.start}, {r.stop})" for n, r in EVAL_SEED_SETS.items())
        raise ValueError(f"{what}: {seed!r} is not an evaluation seed (the bank is drawn only from {ranges})")
    return name


def make_bank(seed: int, per_family: int, model: mujoco.MjModel | None = None, *, cfg: BankCfg = BankCfg(),
              families: tuple[str, ...] = FAMILIES, clip_dir: str | Path | None = None,
              progress: Callable[[int, int], None] | None = None) -> list[Pose]:
    """The bank: ``per_family`` poses of each family, in ``families`` order, then by index.

    Args:
        seed: an evaluation seed (``seeds.EVAL_SEED_SETS``); any other is a ValueError.
        per_family: poses per family, >= 1.
        model: the scene with the floor (default ``default_model()``).
        clip_dir: folder of the recovery clip's CSV (default ``motions.library.default_data_dir()``).
        progress: called with (poses done, total) after each pose.
    """
    check_eval_seed(seed)
    if not isinstance(per_family, int) or isinstance(per_family, bool) or per_family < 1:
        raise ValueError(f"make_bank: per_family {per_family!r} must be an integer >= 1")
    unknown = [f for f in families if f not in FAMILY_IDS]
    if unknown:
        raise ValueError(f"make_bank: unknown families {unknown} (known: {', '.join(FAMILIES)})")
    ctx = _Ctx(cfg, _Model(model if model is not None else default_model()))
    if "clip_lying" in families:
        ctx.clip_joints, ctx.clip_quat, _ = load_clip_down_frames(ctx.m.model, clip_dir)
    poses, total = [], len(families) * per_family
    for family in families:
        for index in range(per_family):
            poses.append(_draw_pose(ctx, seed, family, index))
            if progress is not None:
                progress(len(poses), total)
    return poses


def save_bank(path: str | Path, poses: list[Pose], seed: int, cfg: BankCfg = BankCfg()) -> Path:
    """Writes the bank's JSON (see the module docstring); ``cfg`` is the one ``make_bank`` drew
    the poses with. Returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {"schema_version": SCHEMA_VERSION, "seed": int(seed), "seed_set": check_eval_seed(seed),
           "joint_names": list(g1.JOINT_NAMES), "procedure": cfg.procedure(),
           "poses": [p.to_dict() for p in poses]}
    with open(path, "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")
    return path


def _number_list(d: dict, key: str, n: int, where: str) -> list[float]:
    v = d[key]
    if not isinstance(v, list) or len(v) != n:
        raise PoseBankError(f"{where}.{key}: expected a list of {n} numbers, got "
                            f"{len(v) if isinstance(v, list) else type(v).__name__}")
    if not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v):
        raise PoseBankError(f"{where}.{key}: not all finite numbers: {v}")
    return [float(x) for x in v]


_POSE_FIELDS = ("family", "index", "redraws", "base_pos_w", "base_quat_wxyz", "joint_pos")
QUAT_NORM_TOL = 1e-6


def _parse_pose(d, where: str) -> Pose:
    if not isinstance(d, dict):
        raise PoseBankError(f"{where}: expected an object, got {type(d).__name__}")
    missing = [k for k in _POSE_FIELDS if k not in d]
    if missing:
        raise PoseBankError(f"{where}.{missing[0]}: missing")
    if d["family"] not in FAMILY_IDS:
        raise PoseBankError(f"{where}.family: {d['family']!r} is not one of {', '.join(FAMILIES)}")
    for key in ("index", "redraws"):
        if not isinstance(d[key], int) or isinstance(d[key], bool) or d[key] < 0:
            raise PoseBankError(f"{where}.{key}: {d[key]!r} is not an integer >= 0")
    pos = _number_list(d, "base_pos_w", 3, where)
    quat = _number_list(d, "base_quat_wxyz", 4, where)
    norm = math.sqrt(sum(x * x for x in quat))
    if abs(norm - 1.0) > QUAT_NORM_TOL:
        raise PoseBankError(f"{where}.base_quat_wxyz: norm {norm} is not 1 (tolerance {QUAT_NORM_TOL})")
    joints = _number_list(d, "joint_pos", g1.NUM_JOINTS, where)
    return Pose(d["family"], d["index"], pos, quat, joints, d["redraws"])


def load_bank(path: str | Path, model: mujoco.MjModel | None = None) -> tuple[int, list[Pose]]:
    """Reads a bank file; returns (seed, poses).

    Raises PoseBankError naming the file and the field: not JSON, another schema_version, a
    missing field, a seed outside the evaluation's sets, joint_names other than
    ``g1.JOINT_NAMES``, a wrong length, a non-finite number, an unknown family, a quaternion norm
    off 1 by more than QUAT_NORM_TOL, a joint outside ``model``'s range (default: the scene's).
    """
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise PoseBankError(f"{path}: not a readable JSON file: {e}") from None
    try:
        return _parse_bank(doc, model)
    except PoseBankError as e:
        raise PoseBankError(f"{path}: {e}") from None


def _parse_bank(doc, model) -> tuple[int, list[Pose]]:
    if not isinstance(doc, dict):
        raise PoseBankError(f"top level: expected an object, got {type(doc).__name__}")
    for key in ("schema_version", "seed", "joint_names", "procedure", "poses"):
        if key not in doc:
            raise PoseBankError(f"{key}: missing")
    if doc["schema_version"] != SCHEMA_VERSION:
        raise PoseBankError(f"schema_version: {doc['schema_version']!r}, this reader knows {SCHEMA_VERSION}")
    try:
        check_eval_seed(doc["seed"])
    except ValueError as e:
        raise PoseBankError(str(e)) from None
    if doc["joint_names"] != list(g1.JOINT_NAMES):
        raise PoseBankError("joint_names: not g1.JOINT_NAMES (the motor order)")
    if not isinstance(doc["procedure"], dict):
        raise PoseBankError("procedure: expected an object")
    if not isinstance(doc["poses"], list):
        raise PoseBankError("poses: expected a list")
    lo, hi = joint_ranges(model)
    poses = []
    for i, d in enumerate(doc["poses"]):
        p = _parse_pose(d, f"poses[{i}]")
        q = np.array(p.joint_pos)
        bad = np.flatnonzero((q < lo) | (q > hi))
        if bad.size:
            j = int(bad[0])
            raise PoseBankError(f"poses[{i}].joint_pos[{j}] ({g1.JOINT_NAMES[j]}): {q[j]} outside the "
                                f"model's range [{lo[j]}, {hi[j]}]")
        poses.append(p)
    return int(doc["seed"]), poses
