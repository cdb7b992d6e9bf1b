"""Writes and validates policy bundles (docs/bundle.md, schema version 1).

A bundle is a directory with ``policy.onnx`` (input ``obs`` float32 [1, obs_dim] -> output
``actions`` float32 [1, 29], the observation normalizer inside the graph) and ``bundle.json``.

Export decision: ``torch.onnx.export(..., dynamo=False, opset_version=17)``. Both exporters of
torch 2.13 give the same clean graph for an MLP policy (Sub, Div, Gemm, Elu, ...), but the dynamo
exporter writes IR version 10 / opset 20 and per-node metadata that Debian's libonnx 1.12 (IR 8,
opset 17) does not know; the TorchScript exporter at opset 17 writes IR 8, which 1.12 knows
exactly. ``write_bundle`` refuses a graph whose IR version is above 8.

Every per-joint array is in ``joint_names`` order; floats are written with ``json.dump``
(shortest repr, exact round trip).
"""

from __future__ import annotations

import copy
import datetime as _dt
import hashlib
import io
import json
import math
import os
import re
import stat
import subprocess
import warnings
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

import sdamp
from sdamp.robot import deploy, g1

SCHEMA_VERSION = 1
ONNX_FILE = "policy.onnx"
JSON_FILE = "bundle.json"
INPUT_NAME = "obs"
OUTPUT_NAME = "actions"
OPSET = 17
MAX_IR_VERSION = 8  # Debian libonnx 1.12
SELFTEST_TOL = 1e-5
FLOAT32_MAX = float(np.finfo(np.float32).max)
ROOT = sdamp.REPO_ROOT
MJCF = sdamp.ASSETS_DIR / "g1_29dof.xml"

TERM_DIMS: dict[str, int] = {
    "base_ang_vel": 3,
    "projected_gravity": 3,
    "velocity_commands": 3,
    "joint_pos_rel": g1.NUM_JOINTS,
    "joint_vel": g1.NUM_JOINTS,
    "last_action": g1.NUM_JOINTS,
    "gait_phase": 2,
}
"""Observation terms of the schema (docs/bundle.md) and their per-frame dims, the one place they
are typed: sdamp.envs.observations.OBS_TERMS takes its dims from here, and tools/make_cpp_headers.py
writes them into cpp/common/g1_obs_terms.h for the C++ registry (KnownObsTermDim)."""

HISTORY_LAYOUTS = ("frame_major", "term_major")
CLOCK_TERM = "gait_phase"
"""The one term with extra keys: ``period_s``, and optionally the pair ``period_fast_s`` and
``period_speeds_mps`` (the clock restarts when g1_fsm enters POLICY)."""
CLOCK_FAST_KEYS = ("period_fast_s", "period_speeds_mps")
SUPPORTED_OPERATORS = frozenset({
    "Gemm", "MatMul", "Add", "Sub", "Mul", "Div", "Relu", "Elu", "LeakyRelu", "Tanh", "Sigmoid", "Identity",
    "Flatten", "Reshape", "Concat", "Clip", "Constant", "Squeeze", "Unsqueeze", "Neg"})
"""The ONNX operators the C++ evaluator implements (cpp/policy/onnx_ops.cc's table; the tests check
``sdamp_cpp.supported_operators`` equals this set). ``load_bundle`` refuses any other, as C++ does."""


class BundleError(ValueError):
    """A bad bundle; the message is ``"<file>: <field>: <problem>"``."""


@dataclass
class ObsTermSpec:
    """One observation term: ``value = clip(scale * raw, -clip, clip)``; ``history_length`` frames."""

    name: str
    scale: float | Sequence[float] = 1.0
    clip: float | None = None
    history_length: int = 1
    period_s: float | None = None
    """``gait_phase`` only (and required there): the gait clock's period, s."""
    period_fast_s: float | None = None
    """``gait_phase`` only, optional: the period from a command speed of ``period_speeds_mps[1]``
    on, linear from ``period_s`` at ``period_speeds_mps[0]`` (``sdamp.envs.observations.clock_period``)."""
    period_speeds_mps: Sequence[float] | None = None
    """With ``period_fast_s``: (low, high) command speeds |v_cmd,xy| of the period's ramp, m/s."""

    @property
    def dim(self) -> int:
        return TERM_DIMS[self.name]

    def to_json(self) -> dict:
        out = {"name": self.name, "dim": self.dim, "scale": self.scale_list(),
               "clip": None if self.clip is None else float(self.clip), "history_length": int(self.history_length)}
        if self.name == CLOCK_TERM:
            if self.period_s is None:
                raise BundleError("observation term gait_phase: period_s not given")
            out["period_s"] = float(self.period_s)
            if (self.period_fast_s is None) != (self.period_speeds_mps is None):
                raise BundleError("observation term gait_phase: period_fast_s and period_speeds_mps go together")
            if self.period_fast_s is not None:
                out["period_fast_s"] = float(self.period_fast_s)
                out["period_speeds_mps"] = [float(v) for v in self.period_speeds_mps]
        return out

    def scale_list(self) -> list[float]:
        s = np.broadcast_to(np.asarray(self.scale, dtype=np.float64), (self.dim,))
        return [float(x) for x in s]


@dataclass
class BundleSpec:
    """Everything in bundle.json except the ONNX facts, selftest and provenance.

    Per-joint arrays: shape (29,), ``joint_names`` order, SI units. Command ranges:
    ``{"vx": (lo, hi), "vy": (lo, hi), "wz": (lo, hi)}`` in m/s, m/s, rad/s.
    """

    name: str
    source: str
    joint_names: Sequence[str]
    motor_index: Sequence[int]
    policy_dt_s: float
    sim_dt_s: float
    decimation: int
    kp: Sequence[float]
    kd: Sequence[float]
    effort_limit: Sequence[float]
    default_pos: Sequence[float]
    action_scale: Sequence[float]
    action_offset: Sequence[float]
    pos_lower: Sequence[float]
    pos_upper: Sequence[float]
    action_clip: float | None
    stand_kp: Sequence[float]
    stand_kd: Sequence[float]
    stand_duration_s: float
    damping_kd: Sequence[float]
    terms: Sequence[ObsTermSpec]
    commands_normal: dict[str, tuple[float, float]]
    commands_fast: dict[str, tuple[float, float]]
    history_layout: str = "frame_major"
    extra_versions: dict[str, str] = field(default_factory=dict)

    @property
    def obs_dim(self) -> int:
        return sum(t.dim * t.history_length for t in self.terms)


def mjcf_joint_facts(mjcf: Path = MJCF) -> dict[str, np.ndarray]:
    """Joint limits (rad) and actuator effort limits (N m) of the compiled MJCF, g1.JOINT_NAMES order.

    Returns ``{"pos_lower", "pos_upper", "effort_limit"}``, each shape (29,).
    """
    import mujoco

    if not mjcf.exists():
        raise FileNotFoundError(f"{mjcf}: missing; generate it with tools/make_g1_mjcf.py")
    model = mujoco.MjModel.from_xml_path(str(mjcf))
    lower, upper, effort = [], [], []
    for name in g1.JOINT_NAMES:
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        a = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        if j < 0 or a < 0:
            raise KeyError(f"{mjcf}: joint or actuator {name!r} missing")
        lower.append(float(model.jnt_range[j, 0]))
        upper.append(float(model.jnt_range[j, 1]))
        effort.append(float(model.actuator_ctrlrange[a, 1]))
    return {"pos_lower": np.array(lower), "pos_upper": np.array(upper), "effort_limit": np.array(effort)}


def g1_bundle_spec(
    *,
    name: str,
    source: str,
    terms: Sequence[ObsTermSpec],
    sim_dt_s: float,
    decimation: int,
    commands_normal: dict[str, tuple[float, float]],
    commands_fast: dict[str, tuple[float, float]],
    history_layout: str = "frame_major",
    action_clip: float | None = None,
    mjcf: Path = MJCF,
) -> BundleSpec:
    """A spec for a policy trained in this repo: joint facts from g1.py, limits from the MJCF.

    Joint order = g1.JOINT_NAMES = motor order (motor_index = 0..28); q_des = default + scale * a.
    """
    facts = mjcf_joint_facts(mjcf)
    return BundleSpec(
        name=name,
        source=source,
        joint_names=list(g1.JOINT_NAMES),
        motor_index=list(range(g1.NUM_JOINTS)),
        policy_dt_s=float(sim_dt_s) * int(decimation),
        sim_dt_s=float(sim_dt_s),
        decimation=int(decimation),
        kp=g1.KP,
        kd=g1.KD,
        effort_limit=facts["effort_limit"],
        default_pos=g1.DEFAULT_JOINT_POS,
        action_scale=g1.ACTION_SCALE,
        action_offset=g1.DEFAULT_JOINT_POS,
        pos_lower=facts["pos_lower"],
        pos_upper=facts["pos_upper"],
        action_clip=action_clip,
        stand_kp=g1.STAND_KP,
        stand_kd=g1.STAND_KD,
        stand_duration_s=g1.STAND_DURATION_S,
        damping_kd=g1.DAMPING_KD,
        terms=list(terms),
        commands_normal=commands_normal,
        commands_fast=commands_fast,
        history_layout=history_layout,
    )


def spec_from_env_info(info: dict, *, name: str, source: str) -> BundleSpec:
    """A spec from the training env's ``bundle_info()`` (the live term configs and the compiled
    training model: timing, observation, commands, action_clip, joints) plus the robot facts the
    env does not hold (stand and damping gains from g1.py). Joint order = motor order."""
    obs, j = info["observation"], info["joints"]
    terms = [ObsTermSpec(t["name"], tuple(t["scale"]), t["clip"], int(t["history_length"]), t.get("period_s"),
                         t.get("period_fast_s"), t.get("period_speeds_mps")) for t in obs["terms"]]
    for t, given in zip(terms, obs["terms"]):
        if t.dim != given["dim"]:
            raise BundleError(f"env bundle_info: observation term {t.name!r} has dim {given['dim']}, schema says {t.dim}")
    spec = BundleSpec(
        name=name, source=source, joint_names=list(g1.JOINT_NAMES), motor_index=list(range(g1.NUM_JOINTS)),
        policy_dt_s=info["timing"]["policy_dt_s"], sim_dt_s=info["timing"]["sim_dt_s"],
        decimation=info["timing"]["decimation"],
        kp=j["kp"], kd=j["kd"], effort_limit=j["effort_limit"], default_pos=j["default_pos"],
        action_scale=j["action_scale"], action_offset=j["action_offset"], pos_lower=j["pos_lower"],
        pos_upper=j["pos_upper"], action_clip=info["action_clip"],
        stand_kp=g1.STAND_KP, stand_kd=g1.STAND_KD, stand_duration_s=g1.STAND_DURATION_S, damping_kd=g1.DAMPING_KD,
        terms=terms, commands_normal=info["commands"]["normal"], commands_fast=info["commands"]["fast"],
        history_layout=obs["history_layout"],
    )
    if spec.obs_dim != obs["dim"]:
        raise BundleError(f"env bundle_info: observation.dim {obs['dim']} != sum of terms {spec.obs_dim}")
    return spec


def terms_from_env_cfg(obs_cfg: Any) -> list[ObsTermSpec]:
    """ObsTermSpecs from the env's ``ObservationCfg`` (terms with name/scale/clip, one
    frame-major ``history_length``). Noise is a training-only setting and is not exported."""
    terms = [ObsTermSpec(t.name, t.scale, t.clip, int(obs_cfg.history_length)) for t in obs_cfg.terms]
    if getattr(obs_cfg, "gait_clock", False):
        fast = getattr(obs_cfg, "gait_period_fast_s", None)
        terms.append(ObsTermSpec(CLOCK_TERM, 1.0, None, int(obs_cfg.history_length), float(obs_cfg.gait_period_s),
                                 fast, None if fast is None else tuple(obs_cfg.gait_period_speeds_mps)))
    return terms


class _ExportModule:
    """Builds the torch module that becomes policy.onnx: actions = actor(normalizer(obs))."""

    @staticmethod
    def build(actor, obs_normalizer):
        import torch

        class Policy(torch.nn.Module):
            def __init__(self):
                super().__init__()
                self.normalizer = copy.deepcopy(obs_normalizer) if obs_normalizer is not None else torch.nn.Identity()
                self.actor = copy.deepcopy(actor)

            def forward(self, obs):
                return self.actor(self.normalizer(obs))

        return Policy().to("cpu").eval()


def _versions(extra: dict[str, str]) -> dict[str, str]:
    out = {}
    for dist in ("torch", "rsl-rl-lib", "mujoco", "onnx", "onnxruntime", "numpy"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    out.update(extra)
    return out


def _git_commit() -> str:
    try:
        sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
        return sha + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _floats(x: Iterable[float] | np.ndarray) -> list[float]:
    """Python floats (exact float64 values; json.dump writes their shortest round-trip repr)."""
    return [float(v) for v in np.asarray(x, dtype=np.float64).ravel()]


def _ort_session(onnx_bytes: bytes):
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    return ort.InferenceSession(onnx_bytes, sess_options=opts, providers=["CPUExecutionProvider"])


def export_onnx(module, obs_dim: int) -> bytes:
    """ONNX bytes of ``module`` (obs [1, obs_dim] -> actions [1, 29]), opset 17, IR <= 8,
    dynamic batch dim. Raises BundleError if the graph is not what the C++ evaluator reads."""
    import onnx
    import torch

    buf = io.BytesIO()
    # The TorchScript exporter is deprecated in torch 2.13 but is the one that writes IR 8 (above).
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(
            module, (torch.zeros(1, obs_dim),), buf, dynamo=False, opset_version=OPSET, export_params=True,
            do_constant_folding=True, input_names=[INPUT_NAME], output_names=[OUTPUT_NAME],
            dynamic_axes={INPUT_NAME: {0: "batch"}, OUTPUT_NAME: {0: "batch"}},
        )
    data = buf.getvalue()
    model = onnx.load_from_string(data)
    onnx.checker.check_model(model)
    if model.ir_version > MAX_IR_VERSION:
        raise BundleError(f"{ONNX_FILE}: IR version {model.ir_version} > {MAX_IR_VERSION} (Debian libonnx 1.12)")
    return data


def write_bundle(out_dir: str | os.PathLike, spec: BundleSpec, actor, obs_normalizer=None, *,
                 seed: int = 0, parity_samples: int = 1000) -> Path:
    """Exports ``actor(obs_normalizer(obs))`` and the spec as a bundle in ``out_dir``.

    Args:
        actor: torch module, obs [B, obs_dim] (normalized) -> actions [B, 29] (the deterministic
            action, e.g. the mean of the Gaussian; rsl-rl's ``model.as_onnx(False)`` already holds
            its normalizer: pass it with ``obs_normalizer=None``).
        obs_normalizer: torch module obs -> normalized obs (e.g. rsl-rl EmpiricalNormalization) or None.
        seed: seeds the selftest observation and the parity inputs.
        parity_samples: random inputs on which onnxruntime must equal torch within 1e-5.

    The selftest observation is N(0, 1) float32 of shape (obs_dim,) drawn from ``seed``; its action
    is computed with onnxruntime (one thread). Files are written to temp names and renamed.
    Returns the bundle directory. Raises BundleError if the export disagrees with torch.
    """
    import torch

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    obs_dim = spec.obs_dim
    module = _ExportModule.build(actor, obs_normalizer)
    data = export_onnx(module, obs_dim)
    sess = _ort_session(data)

    rng = np.random.default_rng(seed)
    x = rng.standard_normal((parity_samples, obs_dim)).astype(np.float32)
    with torch.no_grad():
        ref = module(torch.from_numpy(x)).numpy()
    got = np.concatenate([sess.run([OUTPUT_NAME], {INPUT_NAME: x[i:i + 1]})[0] for i in range(parity_samples)])
    if ref.shape != (parity_samples, g1.NUM_JOINTS):
        raise BundleError(f"{ONNX_FILE}: actions have shape {ref.shape[1:]}, expected ({g1.NUM_JOINTS},)")
    err = float(np.max(np.abs(got - ref)))
    if not err <= SELFTEST_TOL:
        raise BundleError(f"{ONNX_FILE}: onnxruntime differs from torch by {err} > {SELFTEST_TOL}")

    selftest_obs = rng.standard_normal((1, obs_dim)).astype(np.float32)
    selftest_act = sess.run([OUTPUT_NAME], {INPUT_NAME: selftest_obs})[0]

    doc = {
        "schema_version": SCHEMA_VERSION,
        "name": spec.name,
        "robot": g1.ROBOT_NAME,
        "joint_names": list(spec.joint_names),
        "motor_index": [int(i) for i in spec.motor_index],
        "timing": {"policy_dt_s": float(spec.policy_dt_s), "sim_dt_s": float(spec.sim_dt_s),
                   "decimation": int(spec.decimation)},
        "joints": {
            "kp": _floats(spec.kp), "kd": _floats(spec.kd), "effort_limit": _floats(spec.effort_limit),
            "default_pos": _floats(spec.default_pos), "action_scale": _floats(spec.action_scale),
            "action_offset": _floats(spec.action_offset), "pos_lower": _floats(spec.pos_lower),
            "pos_upper": _floats(spec.pos_upper),
        },
        "action_clip": None if spec.action_clip is None else float(spec.action_clip),
        "stand": {"kp": _floats(spec.stand_kp), "kd": _floats(spec.stand_kd),
                  "duration_s": float(spec.stand_duration_s)},
        "damping": {"kd": _floats(spec.damping_kd)},
        "observation": {
            "history_layout": spec.history_layout,
            "terms": [t.to_json() for t in spec.terms],
            "dim": obs_dim,
        },
        "commands": {
            "normal": {k: [float(v) for v in spec.commands_normal[k]] for k in ("vx", "vy", "wz")},
            "fast": {k: [float(v) for v in spec.commands_fast[k]] for k in ("vx", "vy", "wz")},
        },
        "onnx": {"file": ONNX_FILE, "sha256": hashlib.sha256(data).hexdigest(), "input_name": INPUT_NAME,
                 "output_name": OUTPUT_NAME, "input_dim": obs_dim, "output_dim": g1.NUM_JOINTS},
        "selftest": {"obs": _floats(selftest_obs.astype(np.float64)),
                     "actions": _floats(selftest_act.astype(np.float64))},
        "provenance": {
            "git_commit": _git_commit(),
            "created_utc": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "versions": _versions(spec.extra_versions),
            "source": spec.source,
        },
    }
    validate(doc, data)  # the writer never writes what the reader refuses
    _atomic_write(out / ONNX_FILE, data)
    _atomic_write(out / JSON_FILE, (json.dumps(doc, indent=1) + "\n").encode())
    return out


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


class _Checker:
    """Field checks with the C++ loader's messages ("bundle.json: <field>: <problem>")."""

    def fail(self, field_: str, problem: str):
        raise BundleError(f"{JSON_FILE}: {field_}: {problem}")

    def obj(self, j, path: str, keys: Sequence[str]) -> dict:
        if not isinstance(j, dict):
            self.fail(path or "(top level)", f"expected an object, got {_type(j)}")
        for k in keys:
            if k not in j:
                self.fail(f"{path}.{k}" if path else k, "missing")
        for k in sorted(j):
            if k not in keys:
                self.fail(f"{path}.{k}" if path else k, "unknown field")
        return j

    def num(self, v, f: str) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(f, f"expected a number, got {_type(v)}")
        if not math.isfinite(v):
            self.fail(f, "not finite")
        return float(v)

    def pos(self, v, f: str) -> float:
        x = self.num(v, f)
        if not x > 0:
            self.fail(f, f"expected > 0, got {json.dumps(x)}")
        return x

    def int_(self, v, f: str) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(f, f"expected an integer, got {_type(v)}")
        return v

    def str_(self, v, f: str) -> str:
        if not isinstance(v, str):
            self.fail(f, f"expected a string, got {_type(v)}")
        if not v:
            self.fail(f, "empty string")
        return v

    def nums(self, v, f: str, n: int) -> list[float]:
        if not isinstance(v, list) or len(v) != n:
            self.fail(f, f"expected {n} numbers, got {len(v) if isinstance(v, list) else _type(v)}")
        return [self.num(x, f"{f}[{i}]") for i, x in enumerate(v)]

    def floats32(self, v, f: str, n: int) -> list[float]:
        xs = self.nums(v, f, n)
        for i, x in enumerate(xs):
            if abs(x) > FLOAT32_MAX:
                self.fail(f"{f}[{i}]", "out of float32 range")
        return xs

    def joints(self, v, f: str, sign: str = "any") -> list[float]:
        xs = self.nums(v, f, g1.NUM_JOINTS)
        for i, x in enumerate(xs):
            if sign == "nonneg" and x < 0:
                self.fail(f"{f}[{i}]", f"expected >= 0, got {json.dumps(x)}")
            if sign == "pos" and not x > 0:
                self.fail(f"{f}[{i}]", f"expected > 0, got {json.dumps(x)}")
        return xs


def _type(v) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, int):
        return "an integer"
    if isinstance(v, float):
        return "a number"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, list):
        return f"an array of {len(v)}"
    return "an object"


TOP_KEYS = ("schema_version", "name", "robot", "joint_names", "motor_index", "timing", "joints", "action_clip",
            "stand", "damping", "observation", "commands", "onnx", "selftest", "provenance")


def validate(doc: dict, onnx_bytes: bytes | None) -> None:
    """Checks every field of a parsed bundle.json (and the sha256 of ``onnx_bytes`` when given)
    as cpp/common/bundle.cc does. Raises BundleError naming the field."""
    c = _Checker()
    c.obj(doc, "", TOP_KEYS)
    v = c.int_(doc["schema_version"], "schema_version")
    if v != SCHEMA_VERSION:
        c.fail("schema_version", f"expected {SCHEMA_VERSION}, got {v}")
    c.str_(doc["name"], "name")
    if c.str_(doc["robot"], "robot") != g1.ROBOT_NAME:
        c.fail("robot", f'expected "{g1.ROBOT_NAME}", got "{doc["robot"]}"')
    names = doc["joint_names"]
    if not isinstance(names, list) or len(names) != g1.NUM_JOINTS:
        c.fail("joint_names", f"expected {g1.NUM_JOINTS} strings, got {len(names) if isinstance(names, list) else _type(names)}")
    seen: set = set()
    for i, n in enumerate(names):
        c.str_(n, f"joint_names[{i}]")
        if n not in g1.JOINT_NAMES:
            c.fail(f"joint_names[{i}]", f'"{n}" is not a joint of the G1 motor table')
        if n in seen:
            c.fail(f"joint_names[{i}]", f'duplicate joint "{n}"')
        seen.add(n)
    motors = doc["motor_index"]
    if not isinstance(motors, list) or len(motors) != g1.NUM_JOINTS:
        c.fail("motor_index", f"expected {g1.NUM_JOINTS} integers, got {len(motors) if isinstance(motors, list) else _type(motors)}")
    used: set = set()
    for i, m in enumerate(motors):
        c.int_(m, f"motor_index[{i}]")
        if not 0 <= m < g1.NUM_JOINTS:
            c.fail(f"motor_index[{i}]", f"expected 0..{g1.NUM_JOINTS - 1}, got {m}")
        if m in used:
            c.fail(f"motor_index[{i}]", f"motor {m} used twice (not a permutation)")
        used.add(m)
        if names[i] != g1.JOINT_NAMES[m]:
            c.fail(f"motor_index[{i}]", f'motor {m} drives "{g1.JOINT_NAMES[m]}", but joint_names[{i}] is "{names[i]}"')
    t = c.obj(doc["timing"], "timing", ("policy_dt_s", "sim_dt_s", "decimation"))
    pdt = c.pos(t["policy_dt_s"], "timing.policy_dt_s")
    sdt = c.pos(t["sim_dt_s"], "timing.sim_dt_s")
    dec = c.int_(t["decimation"], "timing.decimation")
    if dec < 1:
        c.fail("timing.decimation", f"expected >= 1, got {dec}")
    if abs(sdt * dec - pdt) > 1e-9 * pdt + 1e-12:
        c.fail("timing.decimation", f"policy_dt_s {pdt} != sim_dt_s * decimation = {sdt * dec}")
    j = c.obj(doc["joints"], "joints", ("kp", "kd", "effort_limit", "default_pos", "action_scale", "action_offset",
                                         "pos_lower", "pos_upper"))
    c.joints(j["kp"], "joints.kp", "nonneg")
    c.joints(j["kd"], "joints.kd", "nonneg")
    eff = c.joints(j["effort_limit"], "joints.effort_limit", "pos")
    dflt = c.joints(j["default_pos"], "joints.default_pos")
    c.joints(j["action_scale"], "joints.action_scale")
    c.joints(j["action_offset"], "joints.action_offset")
    lo = c.joints(j["pos_lower"], "joints.pos_lower")
    hi = c.joints(j["pos_upper"], "joints.pos_upper")
    for i in range(g1.NUM_JOINTS):
        peak = float(g1.EFFORT_LIMIT[motors[i]])
        if eff[i] > peak:
            c.fail(f"joints.effort_limit[{i}]", f"{eff[i]} N m exceeds the motor's peak {peak} N m ({names[i]})")
        if not lo[i] < hi[i]:
            c.fail(f"joints.pos_upper[{i}]", f"expected > pos_lower {lo[i]}, got {hi[i]}")
        if not lo[i] <= dflt[i] <= hi[i]:
            c.fail(f"joints.default_pos[{i}]", f"{dflt[i]} outside [pos_lower, pos_upper] = [{lo[i]}, {hi[i]}]")
    if doc["action_clip"] is not None:
        c.pos(doc["action_clip"], "action_clip")
    s = c.obj(doc["stand"], "stand", ("kp", "kd", "duration_s"))
    c.joints(s["kp"], "stand.kp", "nonneg")
    c.joints(s["kd"], "stand.kd", "nonneg")
    c.pos(s["duration_s"], "stand.duration_s")
    c.joints(c.obj(doc["damping"], "damping", ("kd",))["kd"], "damping.kd", "nonneg")
    o = c.obj(doc["observation"], "observation", ("history_layout", "terms", "dim"))
    layout = c.str_(o["history_layout"], "observation.history_layout")
    if layout not in HISTORY_LAYOUTS:
        c.fail("observation.history_layout", f'expected "frame_major" or "term_major", got "{layout}"')
    terms = o["terms"]
    if not isinstance(terms, list) or not terms:
        c.fail("observation.terms", f"expected a non-empty array, got {_type(terms)}")
    total, seen_terms, hist0 = 0, set(), None
    for k, term in enumerate(terms):
        p = f"observation.terms[{k}]"
        clock = isinstance(term, dict) and term.get("name") == CLOCK_TERM
        fast = clock and any(k in term for k in CLOCK_FAST_KEYS)
        c.obj(term, p, ("name", "dim", "scale", "clip", "history_length") + (("period_s",) if clock else ())
              + (CLOCK_FAST_KEYS if fast else ()))
        name = c.str_(term["name"], f"{p}.name")
        if name not in TERM_DIMS:
            c.fail(f"{p}.name", f'unknown observation term "{name}"')
        if name in seen_terms:
            c.fail(f"{p}.name", f'duplicate term "{name}"')
        seen_terms.add(name)
        dim = c.int_(term["dim"], f"{p}.dim")
        if dim != TERM_DIMS[name]:
            c.fail(f"{p}.dim", f'term "{name}" has dim {TERM_DIMS[name]}, got {dim}')
        c.floats32(term["scale"], f"{p}.scale", dim)
        if term["clip"] is not None and c.pos(term["clip"], f"{p}.clip") > FLOAT32_MAX:
            c.fail(f"{p}.clip", "out of float32 range")
        h = c.int_(term["history_length"], f"{p}.history_length")
        if not 1 <= h <= 1000:
            c.fail(f"{p}.history_length", f"expected 1..1000, got {h}")
        if layout == "frame_major" and hist0 is not None and h != hist0:
            c.fail(f"{p}.history_length", f"frame_major needs one history length for all terms: {h} != {hist0}")
        hist0 = h if hist0 is None else hist0
        if clock:
            c.pos(term["period_s"], f"{p}.period_s")
        if fast:
            c.pos(term["period_fast_s"], f"{p}.period_fast_s")
            lo_hi = c.nums(term["period_speeds_mps"], f"{p}.period_speeds_mps", 2)
            if not 0 <= lo_hi[0] < lo_hi[1]:
                c.fail(f"{p}.period_speeds_mps", f"expected 0 <= low < high, got [{json.dumps(lo_hi[0])}, {json.dumps(lo_hi[1])}]")
        total += dim * h
    if c.int_(o["dim"], "observation.dim") != total:
        c.fail("observation.dim", f"expected the sum of dim * history_length over terms = {total}, got {o['dim']}")
    cm = c.obj(doc["commands"], "commands", ("normal", "fast"))
    for mode in ("normal", "fast"):
        r = c.obj(cm[mode], f"commands.{mode}", ("vx", "vy", "wz"))
        for ax in ("vx", "vy", "wz"):
            lo_hi = c.nums(r[ax], f"commands.{mode}.{ax}", 2)
            if lo_hi[0] > lo_hi[1]:
                c.fail(f"commands.{mode}.{ax}", f"expected [lo, hi] with lo <= hi, got {lo_hi}")
    x = c.obj(doc["onnx"], "onnx", ("file", "sha256", "input_name", "output_name", "input_dim", "output_dim"))
    f = c.str_(x["file"], "onnx.file")
    if f.startswith("/") or ".." in f:
        c.fail("onnx.file", f'expected a file name inside the bundle directory, got "{f}"')
    sha = c.str_(x["sha256"], "onnx.sha256")
    if len(sha) != 64 or any(ch not in "0123456789abcdef" for ch in sha):
        c.fail("onnx.sha256", f'expected 64 lowercase hex digits, got "{sha}"')
    c.str_(x["input_name"], "onnx.input_name")
    c.str_(x["output_name"], "onnx.output_name")
    if c.int_(x["input_dim"], "onnx.input_dim") != total:
        c.fail("onnx.input_dim", f"expected observation.dim = {total}, got {x['input_dim']}")
    if c.int_(x["output_dim"], "onnx.output_dim") != g1.NUM_JOINTS:
        c.fail("onnx.output_dim", f"expected {g1.NUM_JOINTS}, got {x['output_dim']}")
    st = c.obj(doc["selftest"], "selftest", ("obs", "actions"))
    c.floats32(st["obs"], "selftest.obs", total)
    c.floats32(st["actions"], "selftest.actions", g1.NUM_JOINTS)
    pv = c.obj(doc["provenance"], "provenance", ("git_commit", "created_utc", "versions", "source"))
    for k in ("git_commit", "created_utc", "source"):
        c.str_(pv[k], f"provenance.{k}")
    if not isinstance(pv["versions"], dict):
        c.fail("provenance.versions", f"expected an object, got {_type(pv['versions'])}")
    for k, val in pv["versions"].items():
        c.str_(val, f"provenance.versions.{k}")
    if onnx_bytes is not None:
        digest = hashlib.sha256(onnx_bytes).hexdigest()
        if digest != sha:
            c.fail("onnx.sha256", f"does not match {f} (the file's sha256 is {digest})")


class _NonFinite:
    """A NaN / Infinity / -Infinity token of the JSON text (json.loads accepts them; strict JSON
    and the C++ parser do not): kept as a marker so the error names its field."""

    def __init__(self, token: str):
        self.token = token


def _file_kind(mode: int) -> str:
    for test, kind in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return kind
    return "not a plain file"


def read_bundle_file(bundle_dir: str | os.PathLike, name: str, max_bytes: int) -> bytes:
    """The bytes of ``bundle_dir/name``, read as cpp/common/bundle.cc's ReadBundleFile reads them:
    the path with its symlinks resolved must lie inside the resolved bundle directory, be a
    regular file (a FIFO or a device is refused without blocking) and hold at most ``max_bytes``
    (``sdamp.robot.deploy.BUNDLE_JSON_MAX_BYTES`` / ``BUNDLE_ONNX_MAX_BYTES``).
    Raises BundleError ``"<name>: <problem>"``."""
    d = Path(bundle_dir)
    path = d / name
    try:
        real_dir = Path(os.path.realpath(d, strict=True))
        real = Path(os.path.realpath(path, strict=True))
    except OSError as e:
        raise BundleError(f"{name}: cannot read file {path} ({e.strerror})") from None
    if real == real_dir or real_dir not in real.parents:
        raise BundleError(f"{name}: resolves to {real}, outside the bundle directory {real_dir}")
    try:
        fd = os.open(real, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW | os.O_CLOEXEC)
    except OSError as e:
        raise BundleError(f"{name}: cannot read file {path} ({e.strerror})") from None
    with os.fdopen(fd, "rb", buffering=0) as f:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise BundleError(f"{name}: not a regular file ({_file_kind(st.st_mode)})")
        if st.st_size > max_bytes:
            raise BundleError(f"{name}: {st.st_size} bytes is more than the limit of {max_bytes} bytes")
        data = f.read(st.st_size)
        if f.read(1):
            raise BundleError(f"{name}: changed while it was read ({path})")
    return data


_STRING = re.compile(r'"(?:[^"\\]|\\.)*"', re.DOTALL)


def _max_depth(text: str) -> int:
    """Deepest nesting of arrays and objects in a JSON text (strings skipped)."""
    b = np.frombuffer(_STRING.sub('""', text).encode(), dtype=np.uint8)
    step = np.isin(b, (ord("["), ord("{"))).astype(np.int64) - np.isin(b, (ord("]"), ord("}")))
    return int(np.cumsum(step).max()) if step.size else 0


def _first_nonfinite(node, path: str = ""):
    """(field, token) of the first non-finite number in document order, or None."""
    if isinstance(node, _NonFinite):
        return path or "(top level)", node.token
    if isinstance(node, float) and not math.isfinite(node):
        return path or "(top level)", "overflow"
    if isinstance(node, dict):
        for k, v in node.items():
            hit = _first_nonfinite(v, f"{path}.{k}" if path else k)
            if hit:
                return hit
    if isinstance(node, list):
        for i, v in enumerate(node):
            hit = _first_nonfinite(v, f"{path}[{i}]")
            if hit:
                return hit
    return None


def parse_bundle_json(text: str) -> Any:
    """bundle.json text -> document, strictly as the C++ parser reads it: nesting deeper than
    ``deploy.BUNDLE_JSON_MAX_DEPTH`` and any NaN, Infinity or number beyond the double range are
    refused naming the field ("bundle.json: joints.kp[3]: not finite"). Raises BundleError."""
    limit = deploy.BUNDLE_JSON_MAX_DEPTH
    if _max_depth(text) > limit:
        raise BundleError(f"{JSON_FILE}: (top level): arrays and objects nested deeper than {limit} levels")
    try:
        doc = json.loads(text, parse_constant=_NonFinite)
    except (ValueError, RecursionError) as e:
        raise BundleError(f"{JSON_FILE}: not valid JSON: {e}") from None
    hit = _first_nonfinite(doc)
    if hit:
        raise BundleError(f"{JSON_FILE}: {hit[0]}: not finite ({hit[1]})")
    return doc


def _dim_str(d) -> str:
    return str(d.dim_value) if d.HasField("dim_value") else f"'{d.dim_param}'"


def check_onnx_graph(data: bytes, doc: dict) -> None:
    """The graph checks of cpp/policy/onnx_model.cc, with its messages: one float32 input named
    ``onnx.input_name`` of shape [batch 1 or symbolic, input_dim] (or [input_dim]), one output
    named ``onnx.output_name``, the ai.onnx domain, and operators only from SUPPORTED_OPERATORS
    (the output's size: ``load_bundle``). Raises BundleError ``"<onnx file>: <problem>"``."""
    import onnx
    from google.protobuf.message import DecodeError

    x = doc["onnx"]
    label = x["file"]

    def fail(msg: str):
        raise BundleError(f"{label}: {msg}")

    if not data:
        fail("empty file")
    model = onnx.ModelProto()
    try:
        model.ParseFromString(data)
    except (DecodeError, ValueError, RuntimeError):
        fail("not a valid ONNX protobuf (corrupt or truncated)")
    if not model.HasField("graph"):
        fail("model has no graph")
    if not any(o.domain in ("", "ai.onnx") for o in model.opset_import):
        fail("model imports no ai.onnx opset")
    g = model.graph
    inits = {t.name for t in g.initializer}
    inputs = [i for i in g.input if i.name not in inits]
    if len(inputs) != 1:
        fail(f"expected one graph input, got {len(inputs)}")
    inp, want = inputs[0], int(x["input_dim"])
    who = f"input '{inp.name}'"
    if inp.name != x["input_name"]:
        fail(f"input name is '{inp.name}', expected '{x['input_name']}'")
    if not inp.type.HasField("tensor_type") or inp.type.tensor_type.elem_type != onnx.TensorProto.FLOAT:
        fail(f"{who} is not a float32 tensor")
    dims = inp.type.tensor_type.shape.dim
    if not 1 <= len(dims) <= 2:
        fail(f"{who} must be [batch, {want}], got rank {len(dims)}")
    if not dims[-1].HasField("dim_value") or dims[-1].dim_value != want:
        fail(f"{who} has dim {_dim_str(dims[-1])}, expected {want}")
    if len(dims) == 2 and dims[0].HasField("dim_value") and dims[0].dim_value != 1:
        fail(f"{who} batch dim is {dims[0].dim_value}, expected 1 or symbolic")
    if len(g.output) != 1:
        fail(f"expected one graph output, got {len(g.output)}")
    out = g.output[0]
    if out.name != x["output_name"]:
        fail(f"output name is '{out.name}', expected '{x['output_name']}'")
    for k, node in enumerate(g.node):
        where = f"node {k}" + (f" '{node.name}'" if node.name else "") + f" ({node.op_type})"
        if node.domain not in ("", "ai.onnx"):
            fail(f"{where}: unsupported operator {node.domain}:{node.op_type}")
        if node.op_type not in SUPPORTED_OPERATORS:
            fail(f"{where}: unsupported operator {node.op_type}")


def _check_output(data: bytes, doc: dict, computed_shape: Sequence[int] | None) -> None:
    """The output checks of cpp/policy/onnx_model.cc: the computed output (onnxruntime's, when
    given) holds 29 values, then its declared last dim (if any) is 29."""
    import onnx

    name, label = doc["onnx"]["output_name"], doc["onnx"]["file"]
    if computed_shape is not None and int(np.prod(computed_shape)) != g1.NUM_JOINTS:
        shape = "[" + ", ".join(str(int(d)) for d in computed_shape) + "]"
        raise BundleError(f"{label}: output '{name}' has shape {shape}, expected {g1.NUM_JOINTS} values")
    out = onnx.load_from_string(data).graph.output[0]
    if out.type.HasField("tensor_type") and out.type.tensor_type.HasField("shape"):
        od = out.type.tensor_type.shape.dim
        if len(od) and od[-1].HasField("dim_value") and od[-1].dim_value != g1.NUM_JOINTS:
            raise BundleError(f"{label}: output '{name}' declares dim {od[-1].dim_value}, expected {g1.NUM_JOINTS}")


def load_bundle(bundle_dir: str | os.PathLike, *, check_selftest: bool = True) -> dict:
    """Reads and validates a bundle as the C++ loader does: the files (``read_bundle_file``), the
    JSON text (``parse_bundle_json``), every field, the sha256, the ONNX graph
    (``check_onnx_graph``) and, by default, the selftest pair re-run with onnxruntime within
    1e-5. Returns the parsed bundle.json (plain dict). Every failure raises BundleError naming
    the file and field."""
    d = Path(bundle_dir)
    raw = read_bundle_file(d, JSON_FILE, deploy.BUNDLE_JSON_MAX_BYTES)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise BundleError(f"{JSON_FILE}: not valid JSON: not UTF-8 at byte {e.start}") from None
    doc = parse_bundle_json(text)
    onnx_file = doc.get("onnx", {}).get("file") if isinstance(doc, dict) and isinstance(doc.get("onnx"), dict) else None
    validate(doc, None)
    data = read_bundle_file(d, onnx_file, deploy.BUNDLE_ONNX_MAX_BYTES)
    validate(doc, data)
    check_onnx_graph(data, doc)
    if not check_selftest:
        _check_output(data, doc, None)
    else:
        try:
            sess = _ort_session(data)
            obs = np.asarray(doc["selftest"]["obs"], dtype=np.float32)[None]
            got = sess.run([doc["onnx"]["output_name"]], {doc["onnx"]["input_name"]: obs})[0]
        except Exception as e:  # onnxruntime raises its own exception types
            raise BundleError(f"{onnx_file}: onnxruntime cannot run it: {e}") from None
        _check_output(data, doc, got.shape)
        err = float(np.max(np.abs(got.ravel() - np.asarray(doc["selftest"]["actions"], dtype=np.float32))))
        if not err <= SELFTEST_TOL:
            raise BundleError(f"{JSON_FILE}: selftest.actions: onnxruntime differs by {err} > {SELFTEST_TOL}")
    return doc
