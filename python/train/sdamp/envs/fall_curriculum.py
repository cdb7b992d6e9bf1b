"""Fall curriculum: locomotion first, falls and getting up brought in as the policy stays up.

At level 0 few episodes start fallen and a fallen robot's episode ends after a short time; at
level 1 the reset mix is ``ResetCfg``'s own and the limit is the long one. The level moves on a
measurement, never on a step count: the fall rate of the robots whose episode started upright (a
standing or locomotion-clip start), falls per robot and second, as an exponential moving average,
compared every ``update_interval_steps`` policy steps with ``falls_per_s_to_advance`` /
``falls_per_s_to_retreat``. A rate, not the fallen share: the share grows with the limit itself
(a robot that cannot get up lies for the whole limit), so at a higher level the same policy
would look worse and be sent back (measured: a curriculum on the fallen share goes up and down
between levels 0 and 0.1 for that reason).

Why: with the paper's mix and a 10 s limit from the start, 93 % of robot time is spent on the
floor and in 5.6 M steps the policy learns to sit, not to stand (docs/env.md). A fallen
start only teaches getting up when the policy can also stand at the end of it.
"""

from __future__ import annotations

import numpy as np

from sdamp.config.env_cfg import FallCurriculumCfg, ResetCfg

UPRIGHT_KINDS = (0, 1)
"""Reset kinds (``G1Env._initial_states``) that start upright: standing, locomotion-clip frame."""
FALLEN_KINDS = (2, 3)
"""Reset kinds that start fallen (mostly): recovery-clip frame, fallen cache."""


class FallCurriculum:
    """Level in [0, 1]; the reset mix and the fallen-time limit of that level."""

    def __init__(self, cfg: FallCurriculumCfg, resets: ResetCfg, long_down_s: float | None) -> None:
        self.cfg = cfg
        self.resets = resets
        self.default_long_down_s = long_down_s
        self.level = float(cfg.initial_level)
        self.fall_rate_ema = float("nan")
        self._steps = 0

    def _lerp(self, r: tuple[float, float]) -> float:
        return float(r[0] + (r[1] - r[0]) * self.level)

    @property
    def long_down_s(self) -> float | None:
        """Fallen time (s) after which an episode ends: the level's, or the env's own when off."""
        return self._lerp(self.cfg.long_down_s) if self.cfg.enabled else self.default_long_down_s

    def reset_fractions(self) -> np.ndarray:
        """(standing, locomotion clip, recovery clip, fallen cache) shares of new episodes.

        Off: ``ResetCfg``'s. On: a fallen share (recovery clip + fallen cache) of
        ``lerp(fallen_start_fraction, level)``, each side split in ``ResetCfg``'s proportions.
        """
        rc = self.resets
        base = np.array([rc.standing_fraction, rc.rsi_locomotion_fraction, rc.rsi_recovery_fraction,
                         rc.fallen_cache_fraction], dtype=np.float64)
        if not self.cfg.enabled:
            return base
        fallen = self._lerp(self.cfg.fallen_start_fraction)
        out = np.empty(4)
        for side, share in ((slice(0, 2), 1.0 - fallen), (slice(2, 4), fallen)):
            part = base[side]
            out[side] = share * (part / part.sum() if part.sum() > 0 else np.full(2, 0.5))
        return out

    def step(self, fell: np.ndarray, started_upright: np.ndarray, dt: float) -> None:
        """One policy step of ``dt`` seconds: update the fall rate of upright starts (``fell``: (N,)
        bool, the robots that went from upright to fallen at this step) and, every
        ``update_interval_steps``, the level."""
        cfg = self.cfg
        sel = started_upright
        if sel.any():
            f = float(fell[sel].mean()) / dt
            self.fall_rate_ema = f if np.isnan(self.fall_rate_ema) else cfg.ema_decay * self.fall_rate_ema + (1 - cfg.ema_decay) * f
        self._steps += 1
        if cfg.enabled and self._steps % cfg.update_interval_steps == 0 and not np.isnan(self.fall_rate_ema):
            if self.fall_rate_ema < cfg.falls_per_s_to_advance:
                self.level = min(1.0, self.level + cfg.level_step)
            elif self.fall_rate_ema > cfg.falls_per_s_to_retreat:
                self.level = max(0.0, self.level - cfg.level_step)

    def state_dict(self) -> dict:
        return {"level": self.level, "fall_rate_ema": self.fall_rate_ema, "steps": self._steps}

    def load_state_dict(self, state: dict) -> None:
        """Restore ``state_dict()``; raises KeyError naming a missing key."""
        for k in ("level", "steps"):
            if k not in state:
                raise KeyError(f"fall curriculum state: missing {k!r}")
        self.level = float(state["level"])
        # A state without "fall_rate_ema" (one that held a fallen-share EMA) restarts the rate measurement.
        self.fall_rate_ema = float(state.get("fall_rate_ema", float("nan")))
        self._steps = int(state["steps"])
