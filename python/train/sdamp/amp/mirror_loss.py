"""rsl-rl-lib's mirror loss without its redundant half (issue 29).

rsl-rl-lib 5.5.1's ``Symmetry.compute_loss`` appends the mirrored observations to the mini-batch
and runs the actor forward and backward on both halves, although the loss uses the first half's
action means only as a detached target: ``mse(actor(mirror(o)), mirror(actor(o)).detach())``.
``actor(o)`` is the mean PPO's own forward has just computed on the same observations with the
same parameters (``PPO.update`` calls ``self.actor(batch.observations, stochastic_output=True)``
and then only the critic before ``compute_loss``), so ``MirrorLoss`` takes it from there and runs
the actor on the mirrored half alone. Same loss, same gradient (the target was detached), half the
mirror loss's actor work: about a quarter of the PPO update with the presets' networks
(docs/training.md, Throughput, change 6). tests/python/test_mirror_loss.py checks the parity.
"""

from __future__ import annotations

import torch.nn.functional as F
from rsl_rl.extensions import Symmetry


class MirrorLoss(Symmetry):
    """``Symmetry`` whose mirror loss reuses PPO's forward on the original observations."""

    def compute_loss(self, actor, batch, original_batch_size: int):
        if self.use_data_augmentation:
            return super().compute_loss(actor, batch, original_batch_size)
        mean = actor.output_distribution_params[0]
        if mean.shape[0] != original_batch_size:
            raise RuntimeError(f"MirrorLoss: the actor's last output holds {mean.shape[0]} rows, not the mini-batch's "
                               f"{original_batch_size}: it must follow PPO's own actor forward on this batch")
        batch.observations, _ = self.data_augmentation_func(env=self.env, obs=batch.observations, actions=None)
        mirrored = actor(batch.observations[original_batch_size:].detach().clone())
        _, target = self.data_augmentation_func(env=self.env, obs=None, actions=mean.detach())
        loss = F.mse_loss(mirrored, target[original_batch_size:])
        return loss if self.use_mirror_loss else loss.detach()
