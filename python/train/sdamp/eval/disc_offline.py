"""A fresh discriminator trained offline on one regime's clip against a checkpoint's own rollouts,
then scored on the style probe's sources (tools/disc_offline.py).

The question it answers: is the probe's order (clip > policy > arms_frozen > random,
``sdamp.eval.style_probe``) reachable at all by a discriminator that learns to tell this clip from
this policy, under a given objective, gradient penalty, learning rate, instance noise and
normalizer? The in-loop discriminators see a moving policy; this one sees a fixed sample of it, so
it shows what the data allow, not what training does.

Data (all features of ``sdamp.motions.features``, routed by the gate as in training):

- expert: the regime's clip minus its last ``test_fraction`` (``sdamp.amp.glue.held_out_frames``),
  which is the clip's test set;
- policy: the checkpoint's actor in the probe env (``sdamp.eval.style_probe._rollout``), seeds
  ``TRAIN_SEEDS``; its test set and the other sources use seed 0, the probe's own.

Normalizer (``norm``): ``mix`` feeds it each step's policy batch with 1/16 as many expert states,
about the share of expert states in the training runs' normalizer updates (a 1024-state expert
batch beside a 16 384-step rollout); ``expert`` feeds it the expert batch only.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

TRAIN_SEEDS = (11, 12, 13)
"""Probe-env seeds of the policy's training rollouts (the test rollouts use seed 0)."""
NORMS = ("mix", "expert")


@dataclass
class OfflineResult:
    acc_expert: float
    """Share of the clip's test transitions with output > 0."""
    acc_policy: float
    """Share of the policy's test transitions with output < 0."""
    scores: dict[str, float]
    """Source -> mean style reward on its test transitions."""
    ranked: bool
    separation: object
    """``sdamp.eval.style_probe.Separation`` on the test transitions."""


def train_offline(disc, expert: tuple[np.ndarray, np.ndarray], policy: tuple[np.ndarray, np.ndarray],
                  cond: float | None, steps: int, batch: int, norm: str, seed: int) -> None:
    """Train ``disc`` (an ``sdamp.amp.discriminator.Discriminator``) for ``steps`` Adam steps on
    batches of ``batch`` raw transitions drawn with replacement from ``expert`` and ``policy``."""
    if norm not in NORMS:
        raise ValueError(f"norm must be one of {NORMS}, got {norm!r}")
    if steps < 1 or batch < 1:
        raise ValueError(f"steps ({steps}) and batch ({batch}) must be >= 1")
    for name, (s, n) in (("expert", expert), ("policy", policy)):
        if len(s) == 0 or len(s) != len(n):
            raise ValueError(f"{name}: needs (s, s_next) of one non-zero length, got {len(s)} and {len(n)}")
    gen = torch.Generator().manual_seed(int(seed))
    data = {k: (torch.as_tensor(s, dtype=torch.float32), torch.as_tensor(n, dtype=torch.float32))
            for k, (s, n) in (("expert", expert), ("policy", policy))}

    def draw(key: str):
        s, n = data[key]
        i = torch.randint(0, s.shape[0], (batch,), generator=gen)
        c = torch.full((batch, 1), float(cond)) if cond is not None else None
        return s[i], n[i], c

    disc.train()
    for _ in range(steps):
        e, p = draw("expert"), draw("policy")
        disc.update_normalization(torch.cat([p[0], e[0][: max(1, batch // 16)]]) if norm == "mix" else e[0])
        loss, _ = disc.compute_loss(e, p, gen)
        disc.optimizer.zero_grad()
        loss.backward()
        disc.optimizer.step()
    disc.eval()


def offline(run_dir: Path, ckpt: Path, regime: str = "walk", steps: int = 2000, batch: int = 1024,
            gp_weight: float | None = None, learning_rate: float | None = None, instance_noise_std: float | None = None,
            norm: str = "mix", robots: int = 32, seconds: float = 8.0, test_fraction: float = 0.2,
            seed: int = 0) -> OfflineResult:
    """Collect, train (the run's ``amp.disc`` settings, each given override replacing its field)
    and score; see the module docstring."""
    from sdamp.amp.discriminator import Discriminator
    from sdamp.amp.glue import build_env, held_out_frames, lifted_expert_features
    from sdamp.config.train_cfg import from_dict
    from sdamp.eval.probe import load_actor
    from sdamp.eval.style_probe import (DIAGNOSTIC_SOURCES, REGIMES, SOURCES, _rollout, in_order, routed_to, separation,
                                        transitions)
    from sdamp.motions.features import FEATURE_DIM
    from sdamp.motions.model import model_info

    if regime not in REGIMES:
        raise ValueError(f"regime must be one of {tuple(REGIMES)}, got {regime!r}")
    if not 0.0 < test_fraction < 0.5:
        raise ValueError(f"test_fraction: {test_fraction} must be in (0, 0.5)")
    tc = from_dict(json.loads((Path(run_dir) / "train_cfg.json").read_text()))
    key, clip_attr, vx, _ = REGIMES[regime]
    cond = float(np.clip(vx / tc.amp.v_max, 0.0, 1.0)) if key == "loco" else None
    build = from_dict(json.loads((Path(run_dir) / "train_cfg.json").read_text()))
    build.runner.num_envs, build.runner.threads = 1, 1
    env, _, _ = build_env(build)
    library = env._motion_library
    clip = getattr(tc.amp, clip_attr)
    f = lifted_expert_features(env, library, (clip,))[clip]
    joint_names = model_info(env.model).joint_names
    env.close()

    def routed(s: np.ndarray) -> np.ndarray:
        return routed_to(key, s, tc.amp.gate_threshold)

    test_t = held_out_frames(library, clip, test_fraction)
    train_t = np.arange(0, test_t[0] - 1)
    train_t, test_t = train_t[routed(f[train_t])], test_t[routed(f[test_t])]
    _, actor = load_actor(Path(run_dir), ckpt)

    def rollout(source: str, n: int, secs: float, sd: int):
        s, s_next = _rollout(tc, actor, regime, source, n, secs, sd)
        keep = routed(s)
        return s[keep], s_next[keep]

    parts = [rollout("policy", robots, seconds, sd) for sd in TRAIN_SEEDS]
    policy_train = (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]))
    test = {"clip": (f[test_t], f[test_t + 1])}
    for source in SOURCES[1:] + DIAGNOSTIC_SOURCES:
        test[source] = rollout(source, max(1, robots // 4), seconds / 2, 0)

    dc = tc.amp.disc
    torch.manual_seed(int(seed))  # the discriminator's initial weights
    disc = Discriminator(
        FEATURE_DIM, 1 if key == "loco" else 0, dc.hidden_dims, dc.activation,
        learning_rate=dc.learning_rate if learning_rate is None else learning_rate,
        gp_weight=dc.gp_weight if gp_weight is None else gp_weight,
        logit_reg_weight=dc.logit_reg_weight, weight_decay=dc.weight_decay, objective=dc.objective,
        instance_noise_std=dc.instance_noise_std if instance_noise_std is None else instance_noise_std,
    )
    train_offline(disc, (f[train_t], f[train_t + 1]), policy_train, cond, steps, batch, norm, seed)

    scores = {}
    with torch.no_grad():
        for source, (s, n) in test.items():
            scores[source] = float(disc.style_reward(*transitions(s, n, cond)).mean()) if len(s) else float("nan")
        acc_e = float((disc(*transitions(*test["clip"], cond)) > 0).float().mean())
        acc_p = float((disc(*transitions(*test["policy"], cond)) < 0).float().mean())
    order = in_order(scores)
    others = {k: v for k, v in test.items() if k not in ("clip", "policy")}
    sep = separation(disc, regime, test["clip"], test["policy"], others, cond, joint_names)
    return OfflineResult(acc_e, acc_p, scores, order, sep)
