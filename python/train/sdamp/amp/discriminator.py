"""AMP discriminator D(s_t, s_t+1 | c) with its own input normalizer and optimizer."""

from __future__ import annotations

import math

import torch
import torch.nn as nn
import torch.nn.functional as F
from rsl_rl.modules import MLP

from sdamp.amp.normalizer import SyncedNormalization

# -log(max(1 - D, 1e-4)) is capped at -log(1e-4).
STYLE_REWARD_MAX = -math.log(1e-4)


OBJECTIVES = ("logistic", "lsgan")
"""``logistic``: the paper's D = sigmoid(logit), BCE loss, r = -log(max(1 - D, 1e-4)).
``lsgan``: the original AMP's least-squares discriminator (Peng et al. 2021): targets +1 expert,
-1 policy, r = max(0, 1 - 0.25 (d - 1)^2), bounded in [0, 1]."""


def lsgan_style_reward(d: torch.Tensor) -> torch.Tensor:
    """r = max(0, 1 - 0.25 (d - 1)^2) of least-squares outputs d. Shape: same as ``d``."""
    return (1.0 - 0.25 * (d - 1.0).square()).clamp(min=0.0)


def style_reward_from_logits(logits: torch.Tensor) -> torch.Tensor:
    """AMP style reward r = -log(max(1 - D, 1e-4)) with D = sigmoid(logit).

    1 - sigmoid(l) = sigmoid(-l), so -log(1 - D) = softplus(l); the floor on 1 - D is a cap on r.
    Shape: same as ``logits``.
    """
    return F.softplus(logits).clamp(max=STYLE_REWARD_MAX)


class Discriminator(nn.Module):
    """MLP on [norm(s_t), norm(s_t+1), c] -> one logit (expert = 1, policy = 0).

    The normalizer holds the statistics of one state's features and normalizes both states with
    them; it is fed raw features only (``update_normalization``). The condition c (v_hat in [0, 1]
    for D_loco, nothing for D_rec) is passed through unnormalized.

    Loss (on inputs blurred by ``instance_noise_std`` of Gaussian noise in normalized units, 0: none):
    BCE (``objective`` logistic; lsgan: the least-squares loss, reported under the same key)
    + 0.5 * gp_weight * E_expert ||d logit / d x||^2 (x = the normalized input the BCE
    sees) + logit_reg_weight * ||W_last||^2.
    """

    def __init__(
        self,
        feature_dim: int,
        cond_dim: int,
        hidden_dims: tuple[int, ...] | list[int] = (1024, 512),
        activation: str = "relu",
        learning_rate: float = 1e-4,
        gp_weight: float = 5.0,
        logit_reg_weight: float = 0.0,
        weight_decay: float = 0.0,
        objective: str = "logistic",
        instance_noise_std: float = 0.0,
        device: str = "cpu",
    ) -> None:
        super().__init__()
        if objective not in OBJECTIVES:
            raise ValueError(f"amp.disc.objective must be one of {OBJECTIVES}, got {objective!r}")
        self.objective = objective
        if not instance_noise_std >= 0.0:
            raise ValueError(f"amp.disc.instance_noise_std must be >= 0, got {instance_noise_std}")
        self.instance_noise_std = float(instance_noise_std)
        self.feature_dim = int(feature_dim)
        self.cond_dim = int(cond_dim)
        self.gp_weight = float(gp_weight)
        self.logit_reg_weight = float(logit_reg_weight)
        self.normalizer = SyncedNormalization(shape=[self.feature_dim], until=int(1e9))
        self.trunk = MLP(2 * self.feature_dim + self.cond_dim, 1, list(hidden_dims), activation)
        self.to(device)
        self.optimizer = torch.optim.Adam(self.trunk.parameters(), lr=learning_rate, weight_decay=weight_decay)

    def normalized_input(self, s: torch.Tensor, s_next: torch.Tensor, cond: torch.Tensor | None) -> torch.Tensor:
        """[norm(s), norm(s'), c]. Shapes: s, s_next (B, feature_dim); cond (B, cond_dim) -> (B, input_dim)."""
        parts = [self.normalizer(s), self.normalizer(s_next)]
        if self.cond_dim > 0:
            parts.append(cond.reshape(-1, self.cond_dim))
        return torch.cat(parts, dim=-1)

    def logits_of_input(self, x: torch.Tensor) -> torch.Tensor:
        """Logit of an already normalized input. Shape: (B, input_dim) -> (B,)."""
        return self.trunk(x).squeeze(-1)

    def forward(self, s: torch.Tensor, s_next: torch.Tensor, cond: torch.Tensor | None = None) -> torch.Tensor:
        """Logit of raw transitions. Shapes: (B, feature_dim) x2, (B, cond_dim) -> (B,)."""
        return self.logits_of_input(self.normalized_input(s, s_next, cond))

    @torch.no_grad()
    def style_reward(self, s: torch.Tensor, s_next: torch.Tensor, cond: torch.Tensor | None = None) -> torch.Tensor:
        """Per transition: -log(max(1 - D(s, s' | c), 1e-4)) in [0, 9.21] (logistic), or
        max(0, 1 - 0.25 (d - 1)^2) in [0, 1] (lsgan). Shape: (B,)."""
        out = self.forward(s, s_next, cond)
        return lsgan_style_reward(out) if self.objective == "lsgan" else style_reward_from_logits(out)

    def compute_loss(
        self,
        expert: tuple[torch.Tensor, torch.Tensor, torch.Tensor | None],
        policy: tuple[torch.Tensor, torch.Tensor, torch.Tensor | None],
        generator: torch.Generator | None = None,
    ) -> tuple[torch.Tensor, dict[str, float]]:
        """Discriminator loss on an expert batch and a policy batch of raw (s, s', c).

        Returns the scalar loss and diagnostics (bce, gp, logit_reg, expert/policy accuracy, mean
        logits). Accuracy: expert correct when logit > 0, policy correct when logit < 0.
        """
        x_e = self.normalized_input(*expert).detach()
        x_p = self.normalized_input(*policy).detach()
        if self.instance_noise_std > 0.0:
            # Instance noise (Sonderby et al. 2017): both batches blurred alike, so D cannot be more
            # certain than the overlap of the blurred distributions allows. The style reward is
            # computed on clean inputs.
            x_e = x_e + self.instance_noise_std * torch.randn(x_e.shape, generator=generator, device=x_e.device)
            x_p = x_p + self.instance_noise_std * torch.randn(x_p.shape, generator=generator, device=x_p.device)
        x_e.requires_grad_(True)
        logit_e = self.logits_of_input(x_e)
        logit_p = self.logits_of_input(x_p)
        if self.objective == "lsgan":
            bce = 0.5 * ((logit_e - 1.0).square().mean() + (logit_p + 1.0).square().mean())
        else:
            bce = 0.5 * (
                F.binary_cross_entropy_with_logits(logit_e, torch.ones_like(logit_e))
                + F.binary_cross_entropy_with_logits(logit_p, torch.zeros_like(logit_p))
            )
        # Gradient penalty on expert samples, w.r.t. the same normalized input the BCE sees.
        grad = torch.autograd.grad(logit_e.sum(), x_e, create_graph=True)[0]
        gp = grad.square().sum(dim=-1).mean()
        loss = bce + 0.5 * self.gp_weight * gp
        logit_reg = self.last_layer_weight().square().sum()
        if self.logit_reg_weight > 0.0:
            loss = loss + self.logit_reg_weight * logit_reg
        info = {
            "bce": bce.item(),
            "gp": gp.item(),
            "logit_reg": logit_reg.item(),
            "acc_expert": (logit_e > 0).float().mean().item(),
            "acc_policy": (logit_p < 0).float().mean().item(),
            "logit_expert": logit_e.mean().item(),
            "logit_policy": logit_p.mean().item(),
        }
        return loss, info

    def last_layer_weight(self) -> torch.Tensor:
        """Weight of the output layer (the logit), shape (1, hidden)."""
        return [m for m in self.trunk.modules() if isinstance(m, nn.Linear)][-1].weight

    def update_normalization(self, states: torch.Tensor) -> None:
        """Feed raw state features (B, feature_dim); B may be 0 (every rank must call it)."""
        self.normalizer.update(states)
