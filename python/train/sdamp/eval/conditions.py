"""The plant conditions an evaluation trial runs under: ``nominal`` (the model as built) or
``randomized`` (per trial, drawn from the trial's seed: floor friction, link masses, the pelvis
mass and centre of mass, PD gain scales, motor strength, sensor noise and a measurement latency).

The ranges are training's own (``DomainRandCfg`` and the observation terms' noise of the default
``EnvCfg``), read here, never retyped, so the randomized condition is at least as wide as what
the policy was trained under; two items are wider or new:
- sensor noise is Gaussian with a standard deviation equal to training's uniform half-width (a
  std sqrt(3) times training's), on the joint angles, joint velocities and gyro;
- a measurement latency uniform in [0, ``LATENCY_MAX_S``] (training delays the action by 0-4
  substeps instead; the deploy path's low state arrives late, which training never saw).
Both backends apply the same draws: the python backend to its MjModel and sensor readout,
the cpp backend through g1_sim's ``RANDOMIZE`` control (docs/sim.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sdamp.config.env_cfg import DomainRandCfg, EnvCfg

CONDITIONS = ("nominal", "randomized")
LATENCY_MAX_S = 0.020
"""Largest measurement latency of the randomized condition, s (each backend rounds to whole
physics steps: 5 ms in the training sim, 2 ms in g1_sim)."""
CONDITIONS_STREAM = 0xC0DD1710
"""SeedSequence word that separates the conditions' draws from the trial's other draws."""

_NOISE_TERMS = {"joint_pos_rel": "noise_q", "joint_vel": "noise_dq", "base_ang_vel": "noise_gyro"}


@dataclass(frozen=True)
class PlantConditions:
    """One trial's plant. Nominal values leave the model as built.

    Attributes:
        name: ``nominal`` or ``randomized``.
        friction: sliding friction coefficient of every geom; None = the model's own.
        body_mass_scale: per body in model order (the world body's entry is 1): link masses and
            inertias are scaled; None = all 1.
        base_mass_add_kg: added to the pelvis (its inertia scaled in proportion), kg.
        base_com_offset_m: added to the pelvis centre of mass, body frame, m. Shape: (3,).
        kp_scale, kd_scale: the plant multiplies the commanded kp and kd by these.
        motor_strength: the plant multiplies every effort limit by this.
        noise_q, noise_dq, noise_gyro: std of zero-mean Gaussian noise on the measured joint
            angles (rad), joint velocities (rad/s) and gyro (rad/s).
        latency_s: measurement latency: the low state shows the plant this long ago, s.
        noise_seed: seed of the backend's noise generator for this trial.
    """

    name: str = "nominal"
    friction: float | None = None
    body_mass_scale: tuple[float, ...] | None = None
    base_mass_add_kg: float = 0.0
    base_com_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    kp_scale: float = 1.0
    kd_scale: float = 1.0
    motor_strength: float = 1.0
    noise_q: float = 0.0
    noise_dq: float = 0.0
    noise_gyro: float = 0.0
    latency_s: float = 0.0
    noise_seed: int = 0

    @property
    def nominal(self) -> bool:
        return self.name == "nominal"

    def to_json(self) -> dict:
        """The draws as a JSON-ready dict (per-body scales as a list)."""
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["body_mass_scale"] = None if self.body_mass_scale is None else list(self.body_mass_scale)
        d["base_com_offset_m"] = list(self.base_com_offset_m)
        return d


NOMINAL = PlantConditions()


def ranges() -> dict:
    """The randomized condition's ranges (for docs/eval.md and metrics.json's ``conditions``)."""
    dr = DomainRandCfg()
    noise = {_NOISE_TERMS[t.name]: float(t.noise) for t in EnvCfg().observations.terms if t.name in _NOISE_TERMS}
    return {
        "friction": list(dr.friction_range), "link_mass_scale": list(dr.link_mass_scale_range),
        "base_mass_add_kg": list(dr.base_mass_add_kg), "base_com_offset_m": list(dr.base_com_offset_m),
        "kp_scale": list(dr.kp_scale_range), "kd_scale": list(dr.kd_scale_range),
        "motor_strength": list(dr.motor_strength_range), "latency_s": [0.0, LATENCY_MAX_S],
        **{k: noise.get(k, 0.0) for k in ("noise_q", "noise_dq", "noise_gyro")},
    }


def draw(condition: str, trial_seed: int, num_bodies: int) -> PlantConditions:
    """The plant of one trial: NOMINAL, or the randomized draws of ``trial_seed``.

    Args:
        condition: ``nominal`` or ``randomized``.
        trial_seed: the trial's seed (``suites.trial_seed``).
        num_bodies: the model's body count (world included), for the per-body mass scales.
    """
    if condition not in CONDITIONS:
        raise ValueError(f"--conditions: unknown condition {condition!r}; choose from {','.join(CONDITIONS)}")
    if condition == "nominal":
        return NOMINAL
    r = ranges()
    rng = np.random.default_rng(np.random.SeedSequence([int(trial_seed), CONDITIONS_STREAM]))

    def u(key: str, size=None):
        lo, hi = r[key]
        return rng.uniform(lo, hi, size)

    scale = u("link_mass_scale", num_bodies)
    scale[0] = 1.0
    return PlantConditions(
        name="randomized", friction=float(u("friction")), body_mass_scale=tuple(float(x) for x in scale),
        base_mass_add_kg=float(u("base_mass_add_kg")),
        base_com_offset_m=tuple(float(x) for x in u("base_com_offset_m", 3)),
        kp_scale=float(u("kp_scale")), kd_scale=float(u("kd_scale")), motor_strength=float(u("motor_strength")),
        noise_q=r["noise_q"], noise_dq=r["noise_dq"], noise_gyro=r["noise_gyro"],
        latency_s=float(u("latency_s")), noise_seed=int(rng.integers(0, 2**31)))
