"""Warm start across an observation change: map a checkpoint's actor and critic onto a new
observation layout (``sdamp.envs.g1_env.obs_layout``) by segment name.

Inputs that both layouts have keep their first-layer weights and normalizer statistics; a new
input gets zero first-layer weights (so the warm-started networks compute exactly what they
computed before) and a normalizer of mean 0, variance 1. Removing an input is an error here: its
contribution cannot be kept. Used by ``run.py --resume POLICY_FOLDER --out NEW`` when a
``--set`` changes the observation (e.g. ``env.observations.gait_clock=true``).

``narrow_model`` is the other direction, asked for explicitly (``sdamp.amp.distill`` maps the
clock-trained critic onto the clock-free layout): the removed inputs' first-layer columns and
normalizer statistics are dropped, so the narrowed network computes what the old one computed
with every removed input at its normalizer mean (where it contributes exactly zero).
"""

from __future__ import annotations

import torch

GROUPS = (("policy", "actor_state_dict"), ("critic", "critic_state_dict"))
FIRST_LAYER = "mlp.0.weight"
NORMALIZER = "obs_normalizer."


class LayoutError(ValueError):
    """The old layout has an input the new one lacks, or the checkpoint does not match the old layout."""


def _index(layout: list[tuple[str, int]]) -> dict[str, tuple[int, int]]:
    out, start = {}, 0
    for name, dim in layout:
        out[name] = (start, dim)
        start += dim
    return out


def column_map(old: list[tuple[str, int]], new: list[tuple[str, int]]) -> tuple[torch.Tensor, torch.Tensor, int]:
    """(old columns, new columns, new width): new[:, new_cols] = old[:, old_cols]."""
    oi, ni = _index(old), _index(new)
    missing = [n for n in oi if n not in ni]
    if missing:
        raise LayoutError(f"the new observation drops {missing[:4]}{' ...' if len(missing) > 4 else ''}; "
                          "only added inputs can be warm-started")
    src, dst = [], []
    for name, (o_start, dim) in oi.items():
        n_start, n_dim = ni[name]
        if n_dim != dim:
            raise LayoutError(f"observation segment {name}: {dim} values before, {n_dim} now")
        src += range(o_start, o_start + dim)
        dst += range(n_start, n_start + dim)
    width = sum(d for _, d in new)
    return torch.tensor(src), torch.tensor(dst), width


def widen_model(sd: dict, old: list[tuple[str, int]], new: list[tuple[str, int]], what: str) -> dict:
    """A copy of one MLPModel state dict (``actor_state_dict``) on the new layout."""
    src, dst, width = column_map(old, new)
    w = sd[FIRST_LAYER]
    if w.shape[1] != sum(d for _, d in old):
        raise LayoutError(f"{what}.{FIRST_LAYER}: {w.shape[1]} inputs, the old layout has {sum(d for _, d in old)}")
    out = dict(sd)
    nw = torch.zeros(w.shape[0], width, dtype=w.dtype)
    nw[:, dst] = w[:, src]
    out[FIRST_LAYER] = nw
    for stat, fill in (("_mean", 0.0), ("_var", 1.0), ("_std", 1.0)):
        key = NORMALIZER + stat
        if key in sd:
            v = sd[key]
            nv = torch.full((*v.shape[:-1], width), fill, dtype=v.dtype)
            nv[..., dst] = v[..., src]
            out[key] = nv
    return out


def widen_checkpoint(loaded: dict, old_layout: dict, new_layout: dict) -> dict:
    """A slim checkpoint (``sdamp.amp.runner.slim_state``; a full one is made slim first: its
    optimizer moments belong to the old shapes) with actor and critic on ``new_layout``.
    Discriminators, counters, RNG and env state are kept."""
    from sdamp.amp.runner import slim_state

    out = dict(loaded) if loaded.get("slim") else slim_state(loaded)
    for group, key in GROUPS:
        out[key] = widen_model(out[key], old_layout[group], new_layout[group], key)
    return out


def narrow_columns(old: list[tuple[str, int]], new: list[tuple[str, int]]) -> torch.Tensor:
    """(new width,) int64 columns of ``old`` that make the ``new`` observation, in the new order:
    new = old[:, cols]. Every segment of ``new`` must be in ``old`` with the same size
    (LayoutError naming it); segments of ``old`` that ``new`` lacks are the dropped inputs."""
    oi, ni = _index(old), _index(new)
    missing = [n for n in ni if n not in oi]
    if missing:
        raise LayoutError(f"the narrowed observation has inputs the old one lacks: {missing[:4]}"
                          f"{' ...' if len(missing) > 4 else ''}; use widen_model for added inputs")
    cols = []
    for name, (_, dim) in ni.items():
        o_start, o_dim = oi[name]
        if o_dim != dim:
            raise LayoutError(f"observation segment {name}: {o_dim} values before, {dim} now")
        cols += range(o_start, o_start + dim)
    return torch.tensor(cols, dtype=torch.long)


def narrow_model(sd: dict, old: list[tuple[str, int]], new: list[tuple[str, int]], what: str) -> dict:
    """A copy of one MLPModel state dict on ``new``, a layout with inputs of ``old`` removed.

    The first layer sees norm(x) = (x - mean) / (std + eps); an input at its normalizer mean
    gives norm(x) = 0, so dropping its weight column and statistics leaves the output of every
    input whose removed columns sit at their means unchanged."""
    cols = narrow_columns(old, new)
    w = sd[FIRST_LAYER]
    if w.shape[1] != sum(d for _, d in old):
        raise LayoutError(f"{what}.{FIRST_LAYER}: {w.shape[1]} inputs, the old layout has {sum(d for _, d in old)}")
    out = dict(sd)
    out[FIRST_LAYER] = w[:, cols].clone()
    for stat in ("_mean", "_var", "_std"):
        key = NORMALIZER + stat
        if key in sd:
            out[key] = sd[key][..., cols].clone()
    return out
