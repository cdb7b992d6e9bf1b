"""The unified G1 training environment (walk, run, fall, get up) for rsl-rl-lib's VecEnv."""
from sdamp.envs.cfg_check import check_env_cfg
from sdamp.envs.g1_env import G1Env

__all__ = ["G1Env", "check_env_cfg"]
