"""Get-up assistance: an upward pull at the torso that fades as the policy learns to stand up.

``GetUpAssistCfg`` (sdamp/config/env_cfg.py) says when the pull acts and why it exists. This
module holds the rule (``force_z``) and the level's curriculum (``GetUpAssist``); ``G1Env`` applies
the force through MuJoCo's ``xfrc_applied`` of the torso body in every substep of a policy step.
The level moves on a measurement, like the fall curriculum: the share of episodes that started
fallen and stood at some point, as an EMA over ended episodes.
"""

from __future__ import annotations

import math

import numpy as np

from sdamp.config.env_cfg import GetUpAssistCfg


def eligible(cfg: GetUpAssistCfg, since_fallen_s: np.ndarray, torso_up_z: np.ndarray, base_height: np.ndarray,
             base_height_target: float) -> np.ndarray:
    """(N,) bool: robots the pull acts on (fell within ``since_fallen_s``, torso within
    ``torso_tilt_max_deg`` of vertical, pelvis below ``release_height_frac`` of standing)."""
    return ((since_fallen_s <= cfg.since_fallen_s)
            & (torso_up_z >= math.cos(math.radians(cfg.torso_tilt_max_deg)))
            & (base_height < cfg.release_height_frac * base_height_target))


class GetUpAssist:
    """Level in [0, 1] and its curriculum; ``force_z`` gives each robot's upward force (N)."""

    def __init__(self, cfg: GetUpAssistCfg, body_weight_n: float) -> None:
        self.cfg = cfg
        self.body_weight_n = float(body_weight_n)
        self.level = float(cfg.initial_level) if cfg.enabled else 0.0
        self.success_ema = float("nan")
        self._steps = 0

    def force_z(self, since_fallen_s: np.ndarray, torso_up_z: np.ndarray, base_height: np.ndarray,
                base_height_target: float) -> np.ndarray:
        """(N,) upward force on the torso, N: level x force_body_weight x m g where ``eligible``, else 0."""
        if not self.cfg.enabled or self.level <= 0.0:
            return np.zeros(len(since_fallen_s))
        f = self.level * self.cfg.force_body_weight * self.body_weight_n
        return f * eligible(self.cfg, since_fallen_s, torso_up_z, base_height, base_height_target)

    def step(self, ended_fallen_start_stood: np.ndarray) -> None:
        """One policy step: fold the outcome of the fallen-start episodes that ended at it (bool
        (k,), True = stood at some point) into the EMA and, every ``update_interval_steps``, move
        the level."""
        cfg = self.cfg
        k = len(ended_fallen_start_stood)
        if k:
            w = cfg.ema_decay ** k
            x = float(np.mean(ended_fallen_start_stood))
            self.success_ema = x if np.isnan(self.success_ema) else w * self.success_ema + (1.0 - w) * x
        self._steps += 1
        if cfg.enabled and self._steps % cfg.update_interval_steps == 0 and not np.isnan(self.success_ema):
            if self.success_ema > cfg.success_to_lower:
                self.level = max(0.0, self.level - cfg.level_step)
            elif self.success_ema < cfg.success_to_raise:
                self.level = min(1.0, self.level + cfg.level_step)

    def state_dict(self) -> dict:
        return {"enabled": bool(self.cfg.enabled), "level": self.level, "success_ema": self.success_ema,
                "steps": self._steps}

    def load_state_dict(self, state: dict) -> None:
        """Restore ``state_dict()``; raises KeyError naming a missing key. The level is taken only
        from a state saved with the assist on and into an assist that is on: an assist turned on
        at a resume starts at ``initial_level``, one turned off stays at 0."""
        for k in ("enabled", "level", "success_ema", "steps"):
            if k not in state:
                raise KeyError(f"get-up assist state: missing {k!r}")
        if state["enabled"] and self.cfg.enabled:
            self.level = float(state["level"])
        self.success_ema = float(state["success_ema"])
        self._steps = int(state["steps"])
