"""Running mean/std normalizer for discriminator inputs, safe for empty batches and for ranks.

rsl-rl's ``EmpiricalNormalization`` takes ``torch.var`` of the local batch, which is NaN for an
empty batch; a rank with no recovery samples would poison every rank through the all-reduce.
This subclass keeps the same buffers (``_mean``, ``_var``, ``_std``, ``count``) and forward, and
merges (count, sum, sum of squares) in float64 with one all-reduce that every rank always joins.
"""

from __future__ import annotations

import torch
import torch.distributed as dist
from rsl_rl.modules import EmpiricalNormalization


class SyncedNormalization(EmpiricalNormalization):
    """Normalizer ``(x - mean) / (std + eps)``; ``update`` must be fed raw (un-normalized) data."""

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        """Merge the statistics of ``x`` (raw features, shape (B, dim), B may be 0) into the running ones.

        In a distributed run every rank must call this the same number of times.
        """
        if not self.training:
            return
        if self.until is not None and int(self.count) >= self.until:
            return
        x = x.reshape(-1, self._mean.shape[-1]).double()
        packed = torch.cat([
            torch.tensor([float(x.shape[0])], dtype=torch.float64, device=x.device),
            x.sum(0),
            x.square().sum(0),
        ])
        if dist.is_available() and dist.is_initialized():
            dist.all_reduce(packed)
        n = packed[0]
        if n <= 0:
            return
        dim = self._mean.shape[-1]
        mean_x = (packed[1:1 + dim] / n).unsqueeze(0)
        var_x = (packed[1 + dim:] / n).unsqueeze(0) - mean_x.square()
        var_x = var_x.clamp_min(0.0)
        total = self.count.double() + n
        rate = n / total
        old_mean = self._mean.double()
        delta = mean_x - old_mean
        new_mean = old_mean + rate * delta
        new_var = self._var.double() + rate * (var_x - self._var.double() + delta * (mean_x - new_mean))
        self._mean.copy_(new_mean.to(self._mean.dtype))
        self._var.copy_(new_var.to(self._var.dtype))
        self._std.copy_(torch.sqrt(new_var).to(self._std.dtype))
        self.count.copy_(total.long())
