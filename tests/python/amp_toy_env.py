"""A small VecEnv for testing the AMP algorithm (the algorithm is under test, not this env).

State per robot: tilt angle theta (rad) and a 3-vector x. Features (the ``amp`` group):
[sin(theta), 0, -cos(theta), x0, x1, x2] so feature 2 is g_z and |g_z + 1| = 1 - cos(theta).
Dynamics: theta += 0.2 * tilt_scale * a0 (tilt_scale = 0: never tilts, never routed to rec), x = 0.9 x + 0.1 a[1:4]. Task reward: -(x0 - v_cmd)^2 (not dt-scaled).
Episodes time out after ``max_episode_length`` steps (``time_outs``) or end when |theta| > 3;
the true pre-reset features of ended robots are in ``extras["amp_terminal"]``.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict

from rsl_rl.env import VecEnv

from sdamp.amp.expert import ExpertSampler
from sdamp.amp.interface import AmpInterface

FEATURE_DIM = 6
GZ_INDEX = 2


def features(theta: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """(N,), (N, 3) -> (N, 6) toy AMP features."""
    return torch.cat([torch.sin(theta)[:, None], torch.zeros_like(theta)[:, None], -torch.cos(theta)[:, None], x], -1)


class ToyEnv(VecEnv):
    def __init__(self, num_envs: int = 8, max_episode_length: int = 10, seed: int = 0, num_actions: int = 4,
                 tilt_scale: float = 1.0):
        self.num_envs = num_envs
        self.num_actions = num_actions
        self.max_episode_length = max_episode_length
        self.device = "cpu"
        self.cfg = {}
        self.step_dt = 0.02
        self.tilt_scale = tilt_scale
        self.gen = torch.Generator().manual_seed(seed)
        self.theta = torch.zeros(num_envs)
        self.x = torch.zeros(num_envs, 3)
        self.commands = torch.zeros(num_envs, 3)
        self.episode_length_buf = torch.zeros(num_envs, dtype=torch.long)
        self._reset(torch.arange(num_envs))

    def _reset(self, ids: torch.Tensor) -> None:
        n = ids.numel()
        self.theta[ids] = (torch.rand(n, generator=self.gen) - 0.5) * 3.0 * self.tilt_scale
        self.x[ids] = torch.randn(n, 3, generator=self.gen) * 0.1
        self.commands[ids, 0] = torch.rand(n, generator=self.gen) * 4.0 - 1.0
        self.episode_length_buf[ids] = 0

    def get_observations(self) -> TensorDict:
        f = features(self.theta, self.x)
        pol = torch.cat([f, self.commands], -1)
        return TensorDict({"policy": pol, "critic": pol.clone(), "amp": f}, batch_size=[self.num_envs])

    def step(self, actions: torch.Tensor):
        a = actions.clamp(-3, 3)
        self.theta = self.theta + 0.2 * self.tilt_scale * a[:, 0]
        self.x = 0.9 * self.x + 0.1 * a[:, 1:4]
        self.episode_length_buf += 1
        reward = -(self.x[:, 0] - self.commands[:, 0]).square()
        time_outs = self.episode_length_buf >= self.max_episode_length
        terminated = self.theta.abs() > 3.0
        dones = time_outs | terminated
        extras = {"time_outs": time_outs.float(), "log": {"/toy/x0_err": (self.x[:, 0] - self.commands[:, 0]).abs().mean()}}
        terminal = features(self.theta, self.x)
        ids = dones.nonzero().squeeze(-1)
        if ids.numel() > 0:
            extras["amp_terminal"] = terminal.clone()
            self._reset(ids)
        return self.get_observations(), reward, dones.float(), extras

    def state_dict(self) -> dict:
        return {"gen": self.gen.get_state(), "theta": self.theta.clone(), "x": self.x.clone(),
                "commands": self.commands.clone(), "ep": self.episode_length_buf.clone()}

    def load_state_dict(self, s: dict) -> None:
        self.gen.set_state(s["gen"])
        self.theta, self.x = s["theta"].clone(), s["x"].clone()
        self.commands, self.episode_length_buf = s["commands"].clone(), s["ep"].clone()


def toy_clip_sampler(clip_name: str, n: int, generator: torch.Generator):
    """Expert (s, s') of three toy 'clips': walk (x0 ~ 0.5), run (x0 ~ 2), rec (theta ~ 1.5)."""
    theta = torch.full((n,), 1.5 if clip_name == "rec" else 0.0)
    level = {"walk": 0.5, "run": 2.0, "rec": 0.0}[clip_name]
    x = torch.randn(n, 3, generator=generator) * 0.05
    x[:, 0] += level
    x2 = 0.9 * x
    return features(theta, x), features(theta, x2)


CLIP_TAGS = {"rec": 0.0, "walk": 1.0, "run": 2.0}


def tagged_clip_sampler(clip_name: str, n: int, generator: torch.Generator, calls: list | None = None):
    """``toy_clip_sampler``'s shapes with every value set to the clip's tag (CLIP_TAGS), so a test
    can tell which clip each row came from; appends the clip name to ``calls`` when given."""
    if calls is not None:
        calls.append(clip_name)
    s, s_next = toy_clip_sampler(clip_name, n, generator)
    tag = CLIP_TAGS[clip_name]
    return torch.full_like(s, tag), torch.full_like(s_next, tag)


def toy_interface(env: ToyEnv, sample_fn=toy_clip_sampler, task_reward_dt_scaled: bool = False) -> AmpInterface:
    return AmpInterface(
        obs_group="amp",
        feature_dim=FEATURE_DIM,
        gravity_z_index=GZ_INDEX,
        forward_command=lambda: env.commands[:, 0],
        terminal_features=lambda extras, dones: extras["amp_terminal"],
        expert=ExpertSampler(sample_fn, "rec", "walk", "run"),
        step_dt=env.step_dt,
        task_reward_dt_scaled=task_reward_dt_scaled,
    )


def toy_train_cfg(**amp_overrides) -> dict:
    from sdamp.config.train_cfg import smoke, to_rsl_rl_dict
    cfg = smoke()
    cfg.runner.num_steps_per_env = 8
    cfg.runner.save_interval = 2
    cfg.policy.actor_hidden_dims = (32,)
    cfg.policy.critic_hidden_dims = (32,)
    cfg.amp.disc.hidden_dims = (32, 32)
    cfg.amp.disc_batch_size = 64
    cfg.amp.replay_capacity = 500
    for k, v in amp_overrides.items():
        setattr(cfg.amp, k, v)
    return to_rsl_rl_dict(cfg)
