"""The PPO optimizer with the critic on its own, fixed learning rate.

rsl-rl-lib 5.5.1 trains actor and critic with one Adam, and its KL-adaptive schedule writes the
actor's learning rate into every parameter group. The schedule can hold that rate at its floor
(1e-5 to 5e-5 in training with the gait clock), and then the critic, which has no KL to respect,
learns at the actor's floor too. ``PpoCfg.critic_learning_rate`` gives the critic its own Adam
at a fixed rate while the actor keeps rsl-rl's schedule; what it changes is measured in
policies/g1_unified/training_log.md.

``ActorCriticOptimizer`` looks like the one optimizer rsl-rl expects: ``param_groups`` are the
actor's (what the schedule writes), ``zero_grad``/``step`` act on both, and ``state_dict`` is the
actor's with the critic's under one extra key, so ``param_groups[0]["lr"]`` still reads the
actor's rate. ``load_state_dict`` also takes rsl-rl's single-optimizer state (a checkpoint saved
without the split): the actor's parameters come first in it, the critic's moments are dropped.
"""

from __future__ import annotations

import torch

CRITIC_KEY = "critic_optimizer"


class ActorCriticOptimizer:
    """Actor Adam (schedule-driven lr) + critic Adam (fixed lr), stepped together."""

    def __init__(self, actor_params, critic_params, lr: float, critic_lr: float) -> None:
        if not critic_lr > 0.0:
            raise ValueError(f"ppo.critic_learning_rate must be > 0, got {critic_lr}")
        self.actor = torch.optim.Adam(list(actor_params), lr=lr)
        self.critic = torch.optim.Adam(list(critic_params), lr=critic_lr)

    @property
    def param_groups(self) -> list[dict]:
        return self.actor.param_groups

    def zero_grad(self, set_to_none: bool = True) -> None:
        self.actor.zero_grad(set_to_none=set_to_none)
        self.critic.zero_grad(set_to_none=set_to_none)

    def step(self) -> None:
        self.actor.step()
        self.critic.step()

    def state_dict(self) -> dict:
        sd = self.actor.state_dict()
        sd[CRITIC_KEY] = self.critic.state_dict()
        return sd

    def load_state_dict(self, sd: dict) -> None:
        sd = dict(sd)
        critic = sd.pop(CRITIC_KEY, None)
        n_actor = len(self.actor.param_groups[0]["params"])
        if critic is None:
            # rsl-rl's single Adam over chain(actor, critic): keep the actor's part.
            group = dict(sd["param_groups"][0])
            ids = set(group["params"][:n_actor])
            group["params"] = group["params"][:n_actor]
            sd = {"state": {i: s for i, s in sd["state"].items() if i in ids}, "param_groups": [group]}
        self.actor.load_state_dict(sd)
        if critic is not None:
            critic_lr = self.critic.param_groups[0]["lr"]
            self.critic.load_state_dict(critic)
            for g in self.critic.param_groups:   # the configured rate wins over the saved one
                g["lr"] = critic_lr
