"""Small env configurations for the env tests (few robots, one thread, chosen resets)."""
from __future__ import annotations

from pathlib import Path

import sdamp
from sdamp.config.env_cfg import EnvCfg
from sdamp.motions.dataset import CLIP_NAMES


def small_cfg(n: int = 4, *, dr: bool = False, noise: bool = False, standing: float = 1.0, fallen: float = 0.0,
              fallen_cache_path: str | None = None, seed: int = 0) -> EnvCfg:
    """EnvCfg with ``n`` robots, 1 thread, standing resets (or a fallen share), DR and noise off by default."""
    cfg = EnvCfg()
    cfg.sim.num_envs, cfg.sim.num_threads, cfg.sim.seed = n, 1, seed
    cfg.observations.add_noise = noise
    r = cfg.resets
    r.standing_fraction, r.rsi_locomotion_fraction, r.rsi_recovery_fraction, r.fallen_cache_fraction = standing, 0.0, 0.0, fallen
    if fallen_cache_path is not None:
        r.fallen_cache_path = fallen_cache_path
        r.fallen_cache_generate_count = 8
    d = cfg.domain_rand
    for flag in ("friction", "link_mass", "base_com", "kp_kd", "motor_strength", "imu_bias", "action_latency", "pushes"):
        setattr(d, flag, dr)
    return cfg


def real_clip_dir() -> Path | None:
    """The folder with the three reference clips (motions/data/, else ../shared's), or None."""
    for d in (sdamp.MOTIONS_DATA_DIR, sdamp.REPO_ROOT.parent / "shared" / "motions" / "lafan1_g1"):
        if all((d / f"{n}.csv").is_file() for n in CLIP_NAMES):
            return d
    return None
