"""The env's half of config validation: the term names of an ``EnvCfg`` against the registries
that implement them (``observations.OBS_TERMS``, ``rewards.REWARD_TERMS``).

``EnvCfg.validate`` checks every field it can without the registries (the config room sits below
the env room and does not import it); ``check_env_cfg`` is the full check, used by ``G1Env``, the
training glue and ``run.py``.
"""

from __future__ import annotations

from sdamp.config.env_cfg import ConfigError, EnvCfg
from sdamp.envs.observations import OBS_TERMS
from sdamp.envs.rewards import REWARD_TERMS


def check_env_cfg(cfg: EnvCfg) -> EnvCfg:
    """``cfg.validate()``, then every observation term and reward weight named by a registered
    term, and each per-dimension observation scale as long as its term. Raises ConfigError naming
    the first bad field. Returns ``cfg``."""
    cfg.validate()
    for i, t in enumerate(cfg.observations.terms):
        if t.name not in OBS_TERMS:
            raise ConfigError(f"observations.terms[{i}].name: unknown term {t.name!r}; known: {sorted(OBS_TERMS)}")
        dim = OBS_TERMS[t.name].dim
        if not isinstance(t.scale, (int, float)) and len(t.scale) != dim:
            raise ConfigError(f"observations.terms[{i}].scale ({t.name}): {len(t.scale)} values for a {dim}-d term")
    for name in cfg.rewards.weights:
        if name not in REWARD_TERMS:
            raise ConfigError(f"rewards.weights[{name!r}]: unknown reward term; known: {sorted(REWARD_TERMS)}")
    return cfg
