"""One recorded trial, backend-independent: what the metrics read.

Every array is sampled at the policy rate of the backend (50 Hz for the bundles of this project),
row k at time ``t_s[k]`` measured from the start of the trial (the moment the policy took over).
Frames: ``_w`` world (z up), ``_b`` pelvis body frame. Units: SI.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

MODE_NORMAL = 0
MODE_FAST = 1


@dataclass
class Rollout:
    """A trial's ground truth plus what the controller was asked and did.

    Attributes:
        name: scenario name, e.g. ``track_fast_vx2.5``.
        t_s: sample times, s. Shape: (T,).
        base_pos_w: pelvis position, m. Shape: (T, 3).
        base_quat_wxyz: pelvis orientation, body to world. Shape: (T, 4).
        base_lin_vel_w: pelvis linear velocity, world frame, m/s. Shape: (T, 3).
        base_ang_vel_b: pelvis angular velocity, body frame, rad/s. Shape: (T, 3).
        foot_contact: left, right foot touching the ground. Shape: (T, 2), bool.
        foot_pos_w: left, right foot site position, m. Shape: (T, 2, 3).
        cmd: command given to the policy (after the mode's clamp): vx, vy (m/s, body frame),
            wz (rad/s). Shape: (T, 3).
        cmd_requested: the operator's command before clamping and rate limiting. Shape: (T, 3).
        mode: MODE_NORMAL or MODE_FAST per sample. Shape: (T,), int.
        fsm_state: g1lcm.fsm_status_t state per sample (3 POLICY, 4 FAST, 5 DAMP ...); the
            python backend writes POLICY/FAST. Shape: (T,), int.
        events: (t_s, text) of discrete events (push applied, mode change) for plots.
        support_substeps: foot contact at the physics rate, over the physics steps between the
            previous sample and this one (row 0: whatever preceded the first sample; nothing on
            the python backend): [steps, steps with the left foot in contact, with the right,
            with both]. Shape: (T, 4), int; None where a backend cannot give it.
        joint_pos: joint angles, motor order (``g1.JOINT_NAMES``), the plant's truth (no sensor
            noise or latency), rad. Shape: (T, 29); None where a backend cannot give it.
        joint_vel: joint velocities, motor order, truth, rad/s. Shape: (T, 29); None likewise.
        joint_tau: motor torques applied at the sample's instant (the PD's output after the
            effort clamp), motor order, N m. Shape: (T, 29); None likewise.
        nonfoot_force_max_n: the largest normal force of a floor contact on any robot body but
            the two ankle-roll (foot) links, over the physics steps since the previous sample, N.
            Shape: (T,); None likewise.
    """

    name: str
    t_s: np.ndarray
    base_pos_w: np.ndarray
    base_quat_wxyz: np.ndarray
    base_lin_vel_w: np.ndarray
    base_ang_vel_b: np.ndarray
    foot_contact: np.ndarray
    foot_pos_w: np.ndarray
    cmd: np.ndarray
    cmd_requested: np.ndarray
    mode: np.ndarray
    fsm_state: np.ndarray
    events: list = field(default_factory=list)
    support_substeps: np.ndarray | None = None
    joint_pos: np.ndarray | None = None
    joint_vel: np.ndarray | None = None
    joint_tau: np.ndarray | None = None
    nonfoot_force_max_n: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.t_s)
        shapes = {
            "base_pos_w": (n, 3), "base_quat_wxyz": (n, 4), "base_lin_vel_w": (n, 3),
            "base_ang_vel_b": (n, 3), "foot_contact": (n, 2), "foot_pos_w": (n, 2, 3),
            "cmd": (n, 3), "cmd_requested": (n, 3), "mode": (n,), "fsm_state": (n,), "support_substeps": (n, 4),
            "joint_pos": (n, 29), "joint_vel": (n, 29), "joint_tau": (n, 29), "nonfoot_force_max_n": (n,),
        }
        for f in fields(self):
            if f.name in shapes and getattr(self, f.name) is not None:
                a = np.asarray(getattr(self, f.name))
                if a.shape != shapes[f.name]:
                    raise ValueError(f"Rollout {self.name!r}: {f.name} has shape {a.shape}, expected {shapes[f.name]}")
                setattr(self, f.name, a)

    @property
    def dt_s(self) -> float:
        """Sample period, s (median of the time steps)."""
        return float(np.median(np.diff(self.t_s))) if len(self.t_s) > 1 else 0.0

    def slice(self, t0_s: float, t1_s: float) -> "Rollout":
        """The samples with t0_s <= t < t1_s, same fields; events inside the interval."""
        m = (self.t_s >= t0_s) & (self.t_s < t1_s)
        kw = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                kw[f.name] = v[m]
        return Rollout(name=self.name, events=[e for e in self.events if t0_s <= e[0] < t1_s], **kw)

