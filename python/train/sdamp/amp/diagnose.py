"""What gives the policy away to the discriminators: policy transitions from the training env
against expert transitions drawn the way the discriminators draw them, feature by feature.

``collect`` runs a checkpoint's actor (sampled actions, as in training) in its run's training env
(the resets, curricula, randomization and commands the discriminators see) for a few rollouts
without any update, and keeps every AMP transition with its route (D_rec or D_loco) and v_hat.
``expert_like`` draws, for each policy transition, one expert transition from the same
discriminator's expert sampler (D_loco: run clip with probability v_hat, else walk). ``feature_table``
then compares the two per column, for both states of the pair and for the pair's difference:

- ``smd``: standardized mean difference (mean_policy - mean_expert) / pooled std;
- ``acc_1d``: the best accuracy of a one-threshold classifier on that column alone, on balanced
  classes: (1 + KS) / 2 with KS the two-sample Kolmogorov-Smirnov statistic (0.5 = no signal,
  1.0 = the column alone separates them);
- the trained discriminator's own accuracy on the same samples (``disc_accuracy``).

``group_accuracy`` fits a logistic regression on each feature group alone (both states of the pair,
standardized on the expert) and reports its held-out accuracy: which groups give the policy away
jointly, not only column by column.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch


@dataclass
class Transitions:
    """AMP transitions of one discriminator: s, s_next (B, F) raw features, v_hat (B,) (zeros for D_rec)."""

    s: np.ndarray
    s_next: np.ndarray
    v_hat: np.ndarray

    def __len__(self) -> int:
        return int(self.s.shape[0])


def collect(runner, rollouts: int) -> dict[str, Transitions]:
    """``rollouts`` rollouts of ``runner`` (an ``AmpRunner`` with a loaded checkpoint), no update:
    route -> Transitions. The PPO storage is cleared after each rollout."""
    alg = runner.alg
    obs = runner.env.get_observations().to(runner.device)
    alg.train_mode()  # sampled actions, as the discriminators see them in training
    keep = {"rec": [], "loco": []}
    n_steps = runner.cfg["num_steps_per_env"]
    with torch.inference_mode():
        for _ in range(int(rollouts)):
            for _ in range(n_steps):
                actions = alg.act(obs)
                obs, rewards, dones, extras = runner.env.step(actions.to(runner.env.device))
                obs, rewards, dones = obs.to(runner.device), rewards.to(runner.device), dones.to(runner.device)
                alg.process_env_step(obs, rewards, dones, extras)
            k = alg.amp_step
            s, s_next = alg.amp_s[:k].flatten(0, 1), alg.amp_s_next[:k].flatten(0, 1)
            vh, rec = alg.amp_v_hat[:k].flatten(0, 1), alg.amp_rec[:k].flatten(0, 1)
            keep["rec"].append((s[rec].numpy().copy(), s_next[rec].numpy().copy(), np.zeros(int(rec.sum()))))
            keep["loco"].append((s[~rec].numpy().copy(), s_next[~rec].numpy().copy(), vh[~rec].numpy().copy()))
            alg.amp_step = 0
            alg.storage.clear()
    return {key: Transitions(*(np.concatenate([p[i] for p in parts]) for i in range(3))) for key, parts in keep.items()}


def expert_like(alg, key: str, policy: Transitions, generator: torch.Generator) -> Transitions:
    """One expert transition per policy transition of route ``key``, drawn as ``AmpPPO`` draws them."""
    expert = alg.amp.expert
    if key == "rec":
        draw = expert.all_clips if alg.discriminators == "global" else expert.rec
        s, s_next, _ = draw(len(policy), generator)
        return Transitions(s.numpy(), s_next.numpy(), np.zeros(len(policy)))
    s, s_next, cond = expert.loco(torch.as_tensor(policy.v_hat, dtype=torch.float32), generator)
    return Transitions(s.numpy(), s_next.numpy(), cond.squeeze(-1).numpy())


def ks_accuracy(a: np.ndarray, b: np.ndarray) -> float:
    """(1 + KS) / 2 of two 1-D samples: the best one-threshold classifier's balanced accuracy."""
    a, b = np.sort(np.asarray(a, np.float64)), np.sort(np.asarray(b, np.float64))
    grid = np.concatenate([a, b])
    cdf_a = np.searchsorted(a, grid, side="right") / a.size
    cdf_b = np.searchsorted(b, grid, side="right") / b.size
    return float(0.5 * (1.0 + np.abs(cdf_a - cdf_b).max()))


def smd(a: np.ndarray, b: np.ndarray) -> float:
    """(mean a - mean b) / sqrt((var a + var b) / 2); 0 when both are constant and equal."""
    pooled = np.sqrt(0.5 * (a.var() + b.var()))
    diff = float(a.mean() - b.mean())
    if pooled == 0.0:
        return 0.0 if diff == 0.0 else float(np.sign(diff) * np.inf)
    return diff / float(pooled)


def feature_table(policy: Transitions, expert: Transitions, names, step_dt: float) -> list[dict]:
    """One row per feature column: its name, the policy's and the expert's mean and std of s_t, smd
    and acc_1d of s_t, and acc_1d of the pair's rate of change (s' - s) / step_dt. Sorted by acc_1d
    of s_t, then of the rate, largest first."""
    rate_p = (policy.s_next - policy.s) / step_dt
    rate_e = (expert.s_next - expert.s) / step_dt
    rows = []
    for j, name in enumerate(names):
        p, e = policy.s[:, j], expert.s[:, j]
        rows.append({"feature": name, "policy_mean": float(p.mean()), "policy_std": float(p.std()),
                     "expert_mean": float(e.mean()), "expert_std": float(e.std()),
                     "smd": smd(p, e), "acc_1d": ks_accuracy(p, e), "acc_1d_rate": ks_accuracy(rate_p[:, j], rate_e[:, j])})
    rows.sort(key=lambda r: (r["acc_1d"], r["acc_1d_rate"]), reverse=True)
    return rows


def velocity_consistency(t: Transitions, step_dt: float) -> np.ndarray:
    """Per joint, how far the pair's joint velocities disagree with its joint positions:
    (q' - q) / step_dt - (qd + qd') / 2, rad/s. Shape: (B, 29). A clip's velocities are finite
    differences of its positions and a simulated robot's are measured, so this residual is one
    place where the two could differ by construction rather than by style."""
    from sdamp.motions.features import FEATURE_LAYOUT

    qs, vs = FEATURE_LAYOUT["joint_pos"], FEATURE_LAYOUT["joint_vel"]
    return (t.s_next[:, qs] - t.s[:, qs]) / step_dt - 0.5 * (t.s[:, vs] + t.s_next[:, vs])


def disc_accuracy(disc, policy: Transitions, expert: Transitions, with_cond: bool) -> dict[str, float]:
    """The trained discriminator's accuracies and mean logits on these samples (expert correct at logit > 0)."""
    def logits(t: Transitions) -> torch.Tensor:
        cond = torch.as_tensor(t.v_hat, dtype=torch.float32).unsqueeze(-1) if with_cond else None
        with torch.no_grad():
            return disc(torch.as_tensor(t.s, dtype=torch.float32), torch.as_tensor(t.s_next, dtype=torch.float32), cond)
    le, lp = logits(expert), logits(policy)
    return {"acc_expert": float((le > 0).float().mean()), "acc_policy": float((lp < 0).float().mean()),
            "logit_expert": float(le.mean()), "logit_policy": float(lp.mean())}


def logistic_accuracy(xp: np.ndarray, xe: np.ndarray, seed: int = 0, steps: int = 300) -> float:
    """Held-out accuracy of a logistic regression telling rows of ``xp`` (policy) from rows of ``xe``
    (expert): balanced sample, standardized by the expert's mean and std, Adam for ``steps``
    full-batch steps on a random half, scored on the other half."""
    rng = np.random.default_rng(seed)
    n = min(len(xp), len(xe))
    xp, xe = xp[rng.permutation(len(xp))[:n]], xe[rng.permutation(len(xe))[:n]]
    mu, sd = xe.mean(0), xe.std(0) + 1e-6
    x = torch.as_tensor(np.concatenate([(xp - mu) / sd, (xe - mu) / sd]), dtype=torch.float32)
    y = torch.cat([torch.zeros(n), torch.ones(n)])
    order = torch.as_tensor(rng.permutation(2 * n))
    train, test = order[: n], order[n:]
    g = torch.Generator().manual_seed(seed)
    model = torch.nn.Linear(x.shape[1], 1)
    with torch.no_grad():
        model.weight.copy_(0.01 * torch.randn(model.weight.shape, generator=g))
        model.bias.zero_()
    opt = torch.optim.Adam(model.parameters(), lr=0.05)
    for _ in range(steps):
        opt.zero_grad()
        loss = torch.nn.functional.binary_cross_entropy_with_logits(model(x[train]).squeeze(-1), y[train])
        loss.backward()
        opt.step()
    with torch.no_grad():
        pred = model(x[test]).squeeze(-1) > 0
    return float((pred == (y[test] > 0.5)).float().mean())


def group_accuracy(policy: Transitions, expert: Transitions, groups: dict[str, slice], seed: int = 0,
                   steps: int = 300) -> dict[str, float]:
    """Group name -> held-out accuracy of a logistic regression on [s, s'] of that group's columns
    alone (and ``all`` for every column), by ``logistic_accuracy``."""
    groups = {**groups, "all": slice(0, policy.s.shape[1])}
    out = {}
    for name, sl in groups.items():
        xp = np.concatenate([policy.s[:, sl], policy.s_next[:, sl]], axis=1)
        xe = np.concatenate([expert.s[:, sl], expert.s_next[:, sl]], axis=1)
        out[name] = logistic_accuracy(xp, xe, seed, steps)
    return out


def screen_discriminator(alg, key: str, policy: Transitions, disc_kwargs: dict, updates: int, batch: int,
                         seed: int = 0) -> dict[str, float]:
    """Train a fresh discriminator of ``disc_kwargs`` (``sdamp.amp.discriminator.Discriminator``
    arguments) on a fixed set of policy transitions for ``updates`` steps, as ``AmpPPO`` trains one
    (normalizer fed the policy rows and an expert batch, expert rows drawn like the policy's by
    ``expert_like``, gradient norm clipped at 1), and score it on held-out policy rows and fresh
    expert rows: a discriminator-side measurement of how far each setting lets D separate this
    policy (the policy does not move). Returns accuracies, mean rewards and the last loss terms."""
    from sdamp.amp.discriminator import Discriminator

    g = torch.Generator().manual_seed(seed)
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(policy))
    cut = len(policy) * 4 // 5
    train = Transitions(policy.s[order[:cut]], policy.s_next[order[:cut]], policy.v_hat[order[:cut]])
    test = Transitions(policy.s[order[cut:]], policy.s_next[order[cut:]], policy.v_hat[order[cut:]])
    cond_dim = 1 if key == "loco" else 0
    disc = Discriminator(train.s.shape[1], cond_dim, **disc_kwargs)

    def as_batch(t: Transitions):
        cond = torch.as_tensor(t.v_hat, dtype=torch.float32).unsqueeze(-1) if cond_dim else None
        return torch.as_tensor(t.s, dtype=torch.float32), torch.as_tensor(t.s_next, dtype=torch.float32), cond

    exp_all = expert_like(alg, key, train, g)
    disc.update_normalization(torch.cat([torch.as_tensor(train.s, dtype=torch.float32),
                                         torch.as_tensor(exp_all.s, dtype=torch.float32)]))
    info = {}
    for _ in range(int(updates)):
        rows = rng.integers(0, len(train), size=batch)
        pol = Transitions(train.s[rows], train.s_next[rows], train.v_hat[rows])
        exp = expert_like(alg, key, pol, g)
        disc.optimizer.zero_grad()
        loss, info = disc.compute_loss(as_batch(exp), as_batch(pol), g)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(list(disc.trunk.parameters()), 1.0)
        disc.optimizer.step()
    disc.eval()
    exp_test = expert_like(alg, key, test, g)
    acc = disc_accuracy(disc, test, exp_test, with_cond=bool(cond_dim))
    with torch.no_grad():
        acc["reward_policy"] = float(disc.style_reward(*as_batch(test)).mean())
        acc["reward_expert"] = float(disc.style_reward(*as_batch(exp_test)).mean())
    acc.update({f"last_{k}": v for k, v in info.items() if k in ("bce", "gp")})
    return acc


ACC_POLICY_BAND = (0.55, 0.85)
"""Issue 28's done-when: each discriminator's mean policy accuracy over the last trained
iterations lies in this band (not saturated, not at chance)."""
MIN_STYLE_SHARE = 0.30
"""... and the scaled style reward is at least this share of the per-step reward."""


def prior_band(records: list[dict], last: int = 500, after: int | None = None) -> dict:
    """Whether the motion prior carries the style over a run's last ``last`` iterations.

    ``records``: progress.jsonl records; ``after``: only iterations above it count (e.g. the
    start checkpoint's iteration of a fine-tune, so its parent's history is not mixed in). Means
    over the window: ``loss/<key>/acc_policy`` over the iterations that trained that
    discriminator (the others carry no accuracy), and ``style_share``
    (style_reward_scaled / (task_reward_scaled + style_reward_scaled)) over every iteration.
    """
    rows = [r for r in records if after is None or r["iteration"] > after]
    window = rows[-last:] if last > 0 else rows
    if not window:
        raise ValueError(f"no progress record after iteration {after}")
    out = {"iterations": len(window), "first": window[0]["iteration"], "last": window[-1]["iteration"]}
    ok = len(window) >= last
    for key in ("loco", "rec"):
        acc = [r[f"loss/{key}/acc_policy"] for r in window
               if np.isfinite(r.get(f"loss/{key}/acc_policy", float("nan")))]
        mean = float(np.mean(acc)) if acc else float("nan")
        out[f"{key}_acc_policy"] = mean
        out[f"{key}_updates"] = len(acc)
        ok = ok and bool(ACC_POLICY_BAND[0] <= mean <= ACC_POLICY_BAND[1])
    share = [r["style_share"] for r in window if np.isfinite(r.get("style_share", float("nan")))]
    out["style_share"] = float(np.mean(share)) if share else float("nan")
    out["passes"] = ok and bool(out["style_share"] >= MIN_STYLE_SHARE)
    return out
