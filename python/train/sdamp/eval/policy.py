"""The bundle as the evaluation uses it: bundle.json (validated by sdamp.export.bundle), the ONNX
policy in onnxruntime, and an observation builder that reads every term's scale, clip, history
length and layout from the bundle (docs/bundle.md, the contract the C++ builder implements), so
any valid bundle runs. The raw terms are the training env's own functions
(sdamp.envs.observations.OBS_TERMS); only ``joint_pos_rel`` is taken relative to the bundle's
``default_pos`` through its ``motor_index``, as the contract says, which for this project's
bundles equals the env's term (tests/python/test_eval_policy.py checks both).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sdamp.envs.observations import OBS_TERMS, clock_advance
from sdamp.envs.observations import LowState as EnvLowState
from sdamp.robot import g1


class BundleError(ValueError):
    """A bundle that cannot be evaluated; the message names the file and field."""


def load_bundle_json(bundle_dir: str | Path) -> dict:
    """bundle.json of ``bundle_dir``, validated by the project's loader
    (sdamp.export.bundle.load_bundle: every field, sha256, selftest with onnxruntime).

    Raises:
        BundleError: naming the directory, file and field.
    """
    from sdamp.export.bundle import BundleError as ExportBundleError, load_bundle
    d = Path(bundle_dir)
    if not d.is_dir():
        raise BundleError(f"--bundle {d}: not a directory")
    try:
        return load_bundle(d)
    except ExportBundleError as e:
        raise BundleError(f"--bundle {d}: {e}") from None


@dataclass
class LowState:
    """What the robot reports (low_state_t), motor order = g1.JOINT_NAMES order.

    q, dq: (29,) rad, rad/s; imu_quat_wxyz: (4,) body to world; imu_gyro_b: (3,) rad/s.
    """

    q: np.ndarray
    dq: np.ndarray
    imu_quat_wxyz: np.ndarray
    imu_gyro_b: np.ndarray


class ObservationBuilder:
    """docs/bundle.md's observation from a low state, command and last action.

    Each term is computed, scaled element-wise, clipped; terms keep their own history
    (oldest first); the first call after ``reset`` fills every slot with the current frame.
    Output shape: (observation.dim,), float32.
    """

    def __init__(self, bundle: dict):
        self.terms = bundle["observation"]["terms"]
        self.layout = bundle["observation"]["history_layout"]
        self.dim = int(bundle["observation"]["dim"])
        names = bundle["joint_names"]
        self.motor_index = np.asarray(bundle.get("motor_index", [g1.JOINT_NAMES.index(n) for n in names]), dtype=np.int64)
        self.default_pos = np.asarray(bundle["joints"]["default_pos"], dtype=np.float64)
        self.policy_dt_s = float(bundle["timing"]["policy_dt_s"])
        clock = next((t for t in self.terms if t["name"] == "gait_phase"), None)
        self.clock = None if clock is None else (float(clock["period_s"]), clock.get("period_fast_s"),
                                                 clock.get("period_speeds_mps"))
        """(period_s, period_fast_s or None, period_speeds_mps or None) of the gait clock, or None."""
        self.hist: list[list[np.ndarray]] | None = None
        self.phase = 0.0
        """The gait clock's phase for the next call: 0 after ``reset``, then ``clock_advance`` by
        each call's command, as g1_fsm's builder does."""

    def reset(self) -> None:
        """Forget the history (next call fills it with the current frame) and restart the gait clock."""
        self.hist = None
        self.phase = 0.0

    def _term(self, name: str, s: LowState, env_state: EnvLowState) -> np.ndarray:
        if name == "joint_pos_rel":
            return np.asarray(s.q, dtype=np.float64)[self.motor_index] - self.default_pos
        if name == "joint_vel":
            return np.asarray(s.dq, dtype=np.float64)[self.motor_index]
        if name not in OBS_TERMS:
            raise BundleError(f"observation term {name!r} unknown (known: {sorted(OBS_TERMS)})")
        return np.asarray(OBS_TERMS[name].fn(env_state), dtype=np.float64)[0]

    def __call__(self, s: LowState, cmd: np.ndarray, last_action: np.ndarray) -> np.ndarray:
        """The observation. Args: low state (motor order), command (3,), last raw action (29,)."""
        env_state = EnvLowState(
            imu_quat_wxyz=np.asarray(s.imu_quat_wxyz, dtype=np.float64)[None],
            imu_gyro_b=np.asarray(s.imu_gyro_b, dtype=np.float64)[None],
            joint_pos=np.asarray(s.q, dtype=np.float64)[None], joint_vel=np.asarray(s.dq, dtype=np.float64)[None],
            commands=np.asarray(cmd, dtype=np.float64)[None], last_action=np.asarray(last_action, dtype=np.float64)[None],
            gait_phase=None if self.clock is None else np.array([self.phase]))
        if self.clock is not None:
            self.phase = float(clock_advance([self.phase], np.asarray(cmd)[None], self.policy_dt_s, *self.clock)[0])
        cur = []
        for t in self.terms:
            v = self._term(t["name"], s, env_state) * np.asarray(t["scale"], dtype=np.float64)
            if t.get("clip") is not None:
                v = np.clip(v, -t["clip"], t["clip"])
            cur.append(v)
        if self.hist is None:
            self.hist = [[v.copy() for _ in range(t["history_length"])] for v, t in zip(cur, self.terms)]
        else:
            for h, v in zip(self.hist, cur):
                h.pop(0)
                h.append(v)
        if self.layout == "frame_major":
            n = self.terms[0]["history_length"]
            out = np.concatenate([self.hist[j][k] for k in range(n) for j in range(len(self.terms))])
        else:
            out = np.concatenate([v for h in self.hist for v in h])
        return out.astype(np.float32)


class OnnxPolicy:
    """policy.onnx in onnxruntime, one thread: obs (obs_dim,) float32 -> actions (29,) float32."""

    def __init__(self, bundle_dir: str | Path, bundle: dict):
        import onnxruntime as ort
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        opts.inter_op_num_threads = 1
        self.sess = ort.InferenceSession(str(Path(bundle_dir) / bundle["onnx"]["file"]), sess_options=opts,
                                         providers=["CPUExecutionProvider"])
        self.inp = bundle["onnx"]["input_name"]
        self.out = bundle["onnx"]["output_name"]

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.sess.run([self.out], {self.inp: obs.reshape(1, -1).astype(np.float32)})[0][0]
