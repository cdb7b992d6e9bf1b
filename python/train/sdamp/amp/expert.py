"""Expert transition sampling for the two discriminators.

D_rec sees transitions of the recovery clip. D_loco sees, for each policy transition with
condition v_hat, an expert transition from the run clip with probability v_hat and from the walk
clip with probability 1 - v_hat, carrying that same v_hat: expert and policy batches then have
the same v_hat distribution, so v_hat alone cannot separate them.
"""

from __future__ import annotations

from typing import Callable

import torch

# sample_fn(clip_name, n, generator) -> (s_t, s_t+1), each (n, feature_dim), raw features.
SampleFn = Callable[[str, int, torch.Generator], tuple[torch.Tensor, torch.Tensor]]


class ExpertSampler:
    """Draws expert (s_t, s_t+1 [, v_hat]) batches from the three clips through ``sample_fn``."""

    def __init__(self, sample_fn: SampleFn, rec_clip: str, walk_clip: str, run_clip: str, device: str = "cpu") -> None:
        self.sample_fn = sample_fn
        self.rec_clip = rec_clip
        self.walk_clip = walk_clip
        self.run_clip = run_clip
        self.device = device

    def _draw(self, clip: str, n: int, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
        s, s_next = self.sample_fn(clip, int(n), generator)
        return s.to(self.device, torch.float32), s_next.to(self.device, torch.float32)

    def rec(self, n: int, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor, None]:
        """n transitions of the recovery clip. Shapes: (n, feature_dim) x2."""
        s, s_next = self._draw(self.rec_clip, n, generator)
        return s, s_next, None

    def all_clips(self, n: int, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor, None]:
        """n transitions for the single discriminator of the ``global`` ablation: each row from
        the recovery, walk or run clip with probability 1/3 (equal shares, so the short walk and
        run clips are not drowned by the longer recovery clip). Shapes: (n, F) x2."""
        which = torch.randint(0, 3, (int(n),), generator=generator, device=generator.device).to(self.device)
        s = torch.empty(int(n), 0, device=self.device)
        s_next = s
        for i, clip in enumerate((self.rec_clip, self.walk_clip, self.run_clip)):
            rows = (which == i).nonzero().squeeze(-1)
            if rows.numel() == 0:
                continue
            s_c, n_c = self._draw(clip, rows.numel(), generator)
            if s.shape[1] == 0:
                s = torch.empty(int(n), s_c.shape[1], device=self.device)
                s_next = torch.empty_like(s)
            s[rows] = s_c
            s_next[rows] = n_c
        return s, s_next, None

    def loco_clip_choice(self, v_hat: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
        """Bool (n,): True = run clip, drawn with probability v_hat[i] (uniform u < v_hat)."""
        u = torch.rand(v_hat.shape[0], generator=generator, device=generator.device).to(v_hat.device)
        return u < v_hat

    def loco(self, v_hat: torch.Tensor, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """One expert transition per entry of v_hat (n,), run with prob. v_hat, else walk.

        Returns (s, s_next, cond) with cond = v_hat[:, None]. Shapes: (n, F), (n, F), (n, 1).
        """
        v_hat = v_hat.reshape(-1).to(self.device)
        is_run = self.loco_clip_choice(v_hat, generator).to(self.device)
        n_run = int(is_run.sum())
        n_walk = v_hat.shape[0] - n_run
        parts_s, parts_n = [], []
        if n_run > 0:
            s_r, n_r = self._draw(self.run_clip, n_run, generator)
            parts_s.append(s_r)
            parts_n.append(n_r)
        if n_walk > 0:
            s_w, n_w = self._draw(self.walk_clip, n_walk, generator)
            parts_s.append(s_w)
            parts_n.append(n_w)
        s_cat, n_cat = torch.cat(parts_s), torch.cat(parts_n)
        # Put run samples where is_run, walk samples elsewhere, so row i pairs with v_hat[i].
        order = torch.cat([is_run.nonzero().squeeze(-1), (~is_run).nonzero().squeeze(-1)])
        s = torch.empty_like(s_cat)
        s_next = torch.empty_like(n_cat)
        s[order] = s_cat
        s_next[order] = n_cat
        return s, s_next, v_hat.unsqueeze(-1)

    def loco_unconditioned(self, n: int, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor, None]:
        """n transitions for D_loco without v_hat (the ablation ``amp.loco_condition = false``): each
        row from the walk or the run clip with probability 1/2, no condition. Shapes: (n, F) x2."""
        s, s_next, _ = self.loco(torch.full((int(n),), 0.5, device=self.device), generator)
        return s, s_next, None
