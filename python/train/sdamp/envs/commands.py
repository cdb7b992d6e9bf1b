"""Velocity commands: normal and fast ranges, a share of zero commands, per-robot resampling
every few seconds (so episodes contain walk-to-run and run-to-walk changes), and a curriculum
that opens the fast range when normal-range tracking is good (measured, not counted in steps).
"""

from __future__ import annotations

import numpy as np


class CommandManager:
    """Commands of N robots (``CommandCfg``).

    Attributes:
        commands: (N, 3) float32 vx, vy (m/s, body frame), wz (rad/s).
        fast: (N,) bool, True where the current command was drawn from the fast range.
        level: curriculum level in [0, 1].
    """

    def __init__(self, cfg, num_envs: int, policy_dt_s: float, rng: np.random.Generator):
        self.cfg = cfg
        self.num_envs = num_envs
        self.dt = policy_dt_s
        self.rng = rng
        self.commands = np.zeros((num_envs, 3), dtype=np.float32)
        self.fast = np.zeros(num_envs, dtype=bool)
        self.time_left_s = np.zeros(num_envs)
        self.level = float(cfg.curriculum.initial_level) if cfg.curriculum.enabled else 0.0
        self.error_ema = float("nan")
        self._steps = 0
        self._lo = {m: np.array([getattr(cfg, m).vx[0], getattr(cfg, m).vy[0], getattr(cfg, m).wz[0]]) for m in ("normal", "fast")}
        self._hi = {m: np.array([getattr(cfg, m).vx[1], getattr(cfg, m).vy[1], getattr(cfg, m).wz[1]]) for m in ("normal", "fast")}

    @property
    def fast_probability(self) -> float:
        return self.level * self.cfg.curriculum.fast_probability_max if self.cfg.curriculum.enabled else 0.0

    def resample(self, ids: np.ndarray) -> None:
        """Draw new commands for robots ``ids``: fast range with probability ``fast_probability``,
        else normal; a ``fast_top_fraction`` share of fast commands takes vx from ``fast_top_vx``,
        a ``fast_back_fraction`` share (never the same commands) from ``fast_back_vx``;
        a ``zero_fraction`` share is exactly zero; |vx|, |vy| below
        ``small_to_zero_mps`` become 0. Also draws each robot's next resampling time."""
        n = len(ids)
        if n == 0:
            return
        c = self.cfg
        fast = self.rng.random(n) < self.fast_probability
        lo = np.where(fast[:, None], self._lo["fast"], self._lo["normal"])
        hi = np.where(fast[:, None], self._hi["fast"], self._hi["normal"])
        cmd = lo + (hi - lo) * self.rng.random((n, 3))
        if c.fast_top_fraction > 0.0 or c.fast_back_fraction > 0.0:  # drawn only when on, so the
            # default keeps its random stream; one draw u per robot picks the band: top where
            # u < top share, back where top share <= u < top + back share (so with the back band off
            # the top band draws exactly as before it existed)
            u = self.rng.random(n)
            top = fast & (u < c.fast_top_fraction)
            back = fast & (u >= c.fast_top_fraction) & (u < c.fast_top_fraction + c.fast_back_fraction)
            for sel, (b_lo, b_hi) in ((top, c.fast_top_vx), (back, c.fast_back_vx)):
                cmd[sel, 0] = b_lo + (b_hi - b_lo) * self.rng.random(int(sel.sum()))  # none drawn for an empty band
        cmd[:, :2] *= np.abs(cmd[:, :2]) >= c.small_to_zero_mps
        cmd *= (self.rng.random(n) >= c.zero_fraction)[:, None]
        self.commands[ids] = cmd
        self.fast[ids] = fast
        lo_t, hi_t = c.resample_interval_s
        self.time_left_s[ids] = self.rng.uniform(lo_t, hi_t, size=n)

    def step(self, vx_error: np.ndarray, upright: np.ndarray) -> np.ndarray:
        """Advance one policy step: update the tracking statistics and curriculum, resample the
        robots whose time is up. Returns the resampled ids.

        Args:
            vx_error: (N,) |vx_cmd - vx| of the step, m/s.
            upright: (N,) bool, robots counted in the tracking statistics.
        """
        cu = self.cfg.curriculum
        sel = upright & ~self.fast
        if sel.any():
            e = float(vx_error[sel].mean())
            self.error_ema = e if np.isnan(self.error_ema) else cu.ema_decay * self.error_ema + (1 - cu.ema_decay) * e
        self._steps += 1
        if cu.enabled and self._steps % cu.update_interval_steps == 0 and not np.isnan(self.error_ema):
            if self.error_ema < cu.error_to_advance_mps:
                self.level = min(1.0, self.level + cu.level_step)
            elif self.error_ema > cu.error_to_retreat_mps:
                self.level = max(0.0, self.level - cu.level_step)
        self.time_left_s -= self.dt
        ids = np.flatnonzero(self.time_left_s <= 0.0)
        self.resample(ids)
        return ids

    def state_dict(self) -> dict:
        """Curriculum state for checkpoints (level, tracking EMA, step counter)."""
        return {"level": self.level, "error_ema": self.error_ema, "steps": self._steps}

    def load_state_dict(self, state: dict) -> None:
        """Restore ``state_dict()``; raises KeyError naming a missing key."""
        for k in ("level", "error_ema", "steps"):
            if k not in state:
                raise KeyError(f"command curriculum state: missing {k!r}")
        self.level = float(state["level"])
        self.error_ema = float(state["error_ema"])
        self._steps = int(state["steps"])
