"""Is the style reward a style signal? Score motion of known quality with a checkpoint's trained
discriminators (tools/style_probe.py).

Per regime (walk: D_loco at a 1.0 m/s command; run: D_loco at 2.5 m/s; recovery: D_rec from the
recovery clip's start states), four sources, each scored by the mean style reward of the
discriminator the gate routes it to (only transitions routed there count):

- ``clip``: the regime's clip, its held-back segment (``sdamp.amp.glue.held_out_frames`` at the
  run's ``amp.expert_holdout_fraction``; when that is 0 the whole clip, which the discriminators
  were trained on: the report says so), at the regime's v_hat;
- ``policy``: the checkpoint's actor (mean action) in its training env recipe, probe settings
  (``sdamp.eval.probe.probe_env_cfg``: no noise, pushes or curricula), the command held;
- ``arms_frozen``: the same, with every arm joint held at ``PRESSED_ARMS`` whatever the legs do:
  the default pose with both shoulder rolls at 0, the upper arms hanging against the torso, as
  the clock-trained policy holds them (its mean shoulder roll while walking: -0.07 / +0.05 rad,
  docs/training.md, against the walk clip's +0.43 / -0.44);
- ``random``: uniform random actions in [-1, 1] (same starts).

A style signal ranks them clip > policy > arms_frozen > random. One more source is scored and
reported but not ranked, as a diagnosis of what the discriminator pays for:

- ``still``: zero actions, i.e. every joint's PD target held at the default pose (same starts): the
  robot stands, does not step, and topples after a second or two. A discriminator that pays it
  more than the policy at a walking v_hat pays for posture, not for the gait.

The ranking is only as informative as the discriminator: the score of a policy the
discriminators never saw (another checkpoint's) says nothing about that policy.

``separation`` says what the discriminator of a regime separates the policy from the clip by:
the gap between the clip's and the policy's mean output, how much of it each feature block
(``sdamp.motions.features.FEATURE_LAYOUT``) accounts for (the policy's mean output with that block,
in both frames, replaced by the clip's), and how linear the discriminator is on the probe's inputs
(R^2 of a least-squares linear fit of its output on the normalized input, over every source). A
linear discriminator on [s, s', c] can only pay the policy for the mean of a feature, never for
its spread: zero-mean jitter, an amplitude (stride, arm swing) or a cadence cannot move it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

SOURCES = ("clip", "policy", "arms_frozen", "random")
"""The ranked sources, best first."""
DIAGNOSTIC_SOURCES = ("still",)
"""Scored and reported, not ranked."""
REGIMES = {
    # name: (discriminator, clip attribute of AmpCfg, forward command m/s, fast mode)
    "walk": ("loco", "walk_clip", 1.0, False),
    "run": ("loco", "run_clip", 2.5, True),
    "recovery": ("rec", "rec_clip", 0.0, False),
}
ARM_JOINTS = slice(15, 29)
"""Arm joints (shoulders, elbows, wrists) in the policy's action order (``sdamp.robot.g1.JOINT_NAMES``)."""


def pressed_arms_action() -> np.ndarray:
    """The arm joints' actions (14,) that hold ``PRESSED_ARMS``: the default arm pose with the
    shoulder rolls at 0 (target = DEFAULT_JOINT_POS + ACTION_SCALE * action, the env's action map)."""
    from sdamp.robot import g1

    target = g1.DEFAULT_JOINT_POS.copy()
    for side in ("left", "right"):
        target[g1.JOINT_NAMES.index(f"{side}_shoulder_roll_joint")] = 0.0
    return ((target - g1.DEFAULT_JOINT_POS) / g1.ACTION_SCALE)[ARM_JOINTS]


def transitions(s: np.ndarray, s_next: np.ndarray, cond: float | None):
    """(s, s', c) float32 tensors of raw transitions for a discriminator; c: the condition column
    (``cond`` on every row; None: no condition, D_rec)."""
    s_t, n_t = torch.as_tensor(s, dtype=torch.float32), torch.as_tensor(s_next, dtype=torch.float32)
    return s_t, n_t, (torch.full((s_t.shape[0], 1), float(cond)) if cond is not None else None)


def routed_to(key: str, s: np.ndarray, gate_threshold: float) -> np.ndarray:
    """Mask (N,) of the raw states ``s`` the gate sends to discriminator ``key`` ("rec" or "loco")."""
    from sdamp.motions.features import GRAVITY_Z_INDEX
    from sdamp.robot.gate import route_rec

    rec = np.asarray(route_rec(torch.as_tensor(s[:, GRAVITY_Z_INDEX]), gate_threshold))
    return rec if key == "rec" else ~rec


@dataclass
class Separation:
    """What a regime's discriminator separates the policy from the clip by (``separation``)."""

    regime: str
    gap: float
    """Mean discriminator output (logit) on the clip minus that on the policy."""
    block_shift: dict[str, float]
    """Feature block -> change of the policy's mean output when that block of s and s' takes the
    clip's values (rows paired evenly over the clip); for a linear discriminator they sum to the
    gap over the paired rows."""
    linear_r2: float
    """R^2 of a least-squares linear fit (with intercept) of the output on the normalized input,
    over the transitions of every source; 1: the discriminator is linear on them."""
    joint_shift: dict[str, float]
    """Joint name -> the same change for that joint's angle alone (the ``joint_pos`` block, one
    joint at a time)."""
    posture_distance: dict[str, float]
    """Source -> Euclidean norm over the joints of its mean joint angles minus the clip's (rad):
    how far its mean posture is from the clip's (a linear discriminator sees posture only through
    these means, weighted along its one direction)."""


def separation(disc, regime: str, clip: tuple[np.ndarray, np.ndarray], policy: tuple[np.ndarray, np.ndarray],
               others: dict[str, tuple[np.ndarray, np.ndarray]], cond: float | None,
               joint_names: tuple[str, ...] | None = None) -> Separation:
    """``Separation`` of ``disc`` (an ``sdamp.amp.discriminator.Discriminator``) for raw transitions
    (s, s_next) of the clip, the policy and any other named sources, at condition ``cond`` (v_hat for
    D_loco, None for D_rec). ``joint_names``: the features' joint order, the env model's
    (``sdamp.motions.model.ModelInfo.joint_names``; default ``sdamp.robot.g1.JOINT_NAMES``).
    Needs at least one clip and one policy transition."""
    from sdamp.motions.features import FEATURE_LAYOUT
    from sdamp.robot import g1

    joint_names = tuple(joint_names) if joint_names is not None else g1.JOINT_NAMES

    if len(clip[0]) == 0 or len(policy[0]) == 0:
        raise ValueError(f"separation ({regime}): needs clip and policy transitions, got {len(clip[0])} and {len(policy[0])}")

    def tensors(s, n):
        return transitions(s, n, cond)

    with torch.no_grad():
        out = {name: disc(*tensors(*pair)) for name, pair in (("clip", clip), ("policy", policy))}
        base = float(out["policy"].mean())
        pair = np.linspace(0, len(clip[0]) - 1, len(policy[0])).round().astype(int)

        def swapped(sl) -> float:
            s, n = policy[0].copy(), policy[1].copy()
            s[:, sl], n[:, sl] = clip[0][pair, sl], clip[1][pair, sl]
            return float(disc(*tensors(s, n)).mean()) - base

        shift = {block: swapped(sl) for block, sl in FEATURE_LAYOUT.items()}
        first = FEATURE_LAYOUT["joint_pos"].start
        joints = {name: swapped(slice(first + j, first + j + 1)) for j, name in enumerate(joint_names)}
        sources = {"clip": clip, "policy": policy, **others}
        x = torch.cat([disc.normalized_input(*tensors(*p)) for p in sources.values() if len(p[0])]).double()
        y = torch.cat([disc.logits_of_input(disc.normalized_input(*tensors(*p))) for p in sources.values()
                       if len(p[0])]).double()
    # SVD least squares (numpy's gelsd): the condition column is constant, so the design is rank
    # deficient, which torch's default QR driver does not resolve accurately.
    x, y = x.numpy(), y.numpy()
    a = np.concatenate([x, np.ones((x.shape[0], 1))], axis=1)
    fit = a @ np.linalg.lstsq(a, y, rcond=None)[0]
    r2 = float(1.0 - np.square(fit - y).sum() / np.square(y - y.mean()).sum())
    jp = FEATURE_LAYOUT["joint_pos"]
    clip_mean = clip[0][:, jp].mean(axis=0)
    posture = {name: float(np.linalg.norm(p[0][:, jp].mean(axis=0) - clip_mean)) if len(p[0]) else float("nan")
               for name, p in sources.items()}
    return Separation(regime, float(out["clip"].mean()) - base, shift, r2, joints, posture)


@dataclass
class ProbeResult:
    regime: str
    source: str
    score: float
    transitions: int


def _scores(alg, key: str, s: np.ndarray, s_next: np.ndarray, v_hat: float) -> np.ndarray:
    with torch.no_grad():
        return alg.disc[key].style_reward(*transitions(s, s_next, v_hat if key == "loco" else None)).numpy()


def _rollout(runner_cfg, actor, regime: str, source: str, robots: int, seconds: float, seed: int):
    """(s, s_next, routed_rec) of one probe rollout; transitions of ended robots dropped."""
    from sdamp.envs.g1_env import G1Env
    from sdamp.eval.probe import probe_env_cfg
    from tensordict import TensorDict

    _, _, vx, fast = REGIMES[regime]
    cfg = probe_env_cfg(runner_cfg, robots, seconds)
    cfg.sim.seed = int(seed)
    if regime == "recovery":
        r = cfg.resets
        r.standing_fraction, r.rsi_recovery_fraction = 0.0, 1.0
    env = G1Env(cfg)
    ids = np.arange(robots)
    env.commands_mgr.commands[:] = [vx, 0.0, 0.0]
    if hasattr(env.commands_mgr, "fast"):
        env.commands_mgr.fast[:] = fast
    env._observe(ids, first=True)
    obs = env.get_observations()
    rng = np.random.default_rng(seed)
    out_s, out_n = [], []
    for _ in range(int(round(seconds / env.step_dt))):
        s = obs["amp"].numpy().copy()
        if source == "random":
            actions = torch.as_tensor(rng.uniform(-1.0, 1.0, size=(robots, env.num_actions)), dtype=torch.float32)
        elif source == "still":
            actions = torch.zeros(robots, env.num_actions)
        else:
            with torch.no_grad():
                actions = actor(TensorDict({"policy": obs["policy"]}, batch_size=[robots]))
            if source == "arms_frozen":
                actions[:, ARM_JOINTS] = torch.as_tensor(pressed_arms_action(), dtype=actions.dtype)
        obs, _, dones, _ = env.step(actions)
        keep = dones.numpy() == 0
        out_s.append(s[keep])
        out_n.append(obs["amp"].numpy()[keep])
    env.close()
    return np.concatenate(out_s), np.concatenate(out_n)


def probe(run_dir: Path, ckpt: Path, robots: int = 16, seconds: float = 6.0, seed: int = 0,
          separations: list | None = None) -> tuple[list[ProbeResult], bool]:
    """Every (regime, source) score of checkpoint ``ckpt`` of ``run_dir`` (a run dir or a policy
    folder with train_cfg.json), and whether the clips' scores come from held-back segments.
    ``separations``: a list that gets each regime's ``Separation`` appended."""
    from sdamp.amp.glue import build_env, held_out_frames, lifted_expert_features
    from sdamp.amp.runner import AmpRunner
    from sdamp.config.train_cfg import from_dict, to_rsl_rl_dict
    from sdamp.eval.probe import load_actor
    from sdamp.motions.model import model_info

    tc = from_dict(json.loads((Path(run_dir) / "train_cfg.json").read_text()))
    _, actor = load_actor(Path(run_dir), ckpt)
    build = from_dict(json.loads((Path(run_dir) / "train_cfg.json").read_text()))
    build.runner.num_envs, build.runner.threads = 1, 1
    env, amp_interface, _ = build_env(build)
    runner = AmpRunner(env, to_rsl_rl_dict(build), amp_interface, log_dir=None, printer=lambda s: None)
    runner.load(ckpt)
    alg = runner.alg
    alg.eval_mode()
    library = env._motion_library
    clips = (tc.amp.rec_clip, tc.amp.walk_clip, tc.amp.run_clip)
    lifted = lifted_expert_features(env, library, clips)
    joint_names = model_info(env.model).joint_names
    env.close()
    fraction = float(tc.amp.expert_holdout_fraction)
    held_back = fraction > 0.0
    results = []
    for regime, (key, clip_attr, vx, _) in REGIMES.items():
        v_hat = float(np.clip(vx / tc.amp.v_max, 0.0, 1.0))
        clip = getattr(tc.amp, clip_attr)
        f = lifted[clip]
        t = held_out_frames(library, clip, fraction) if held_back else np.arange(f.shape[0] - 1)
        t = t[routed_to(key, f[t], tc.amp.gate_threshold)]
        sc = _scores(alg, key, f[t], f[t + 1], v_hat) if t.size else np.zeros(0)
        results.append(ProbeResult(regime, "clip", float(sc.mean()) if sc.size else float("nan"), int(sc.size)))
        samples = {"clip": (f[t], f[t + 1])}
        for source in SOURCES[1:] + DIAGNOSTIC_SOURCES:
            s, s_next = _rollout(tc, actor, regime, source, robots, seconds, seed)
            mask = routed_to(key, s, tc.amp.gate_threshold)
            sc = _scores(alg, key, s[mask], s_next[mask], v_hat) if mask.any() else np.zeros(0)
            results.append(ProbeResult(regime, source, float(sc.mean()) if sc.size else float("nan"), int(sc.size)))
            samples[source] = (s[mask], s_next[mask])
        if separations is not None and len(samples["clip"][0]) and len(samples["policy"][0]):
            others = {k: v for k, v in samples.items() if k not in ("clip", "policy")}
            separations.append(separation(alg.disc[key], regime, samples["clip"], samples["policy"], others,
                                          v_hat if key == "loco" else None, joint_names))
    return results, held_back


def in_order(score: dict[str, float]) -> bool:
    """True when source -> score ranks clip > policy > arms_frozen > random (NaN fails; other
    sources are ignored)."""
    seq = [score[s] for s in SOURCES]
    return all(np.isfinite(seq)) and all(a > b for a, b in zip(seq, seq[1:]))


def ranked(results: list[ProbeResult]) -> dict[str, bool]:
    """Regime -> True when its scores rank clip > policy > arms_frozen > random (``in_order``)."""
    return {regime: in_order({r.source: r.score for r in results if r.regime == regime}) for regime in REGIMES}
