"""Glue between the AMP algorithm and the project's env, motion library and exporter.

Everything env-specific the algorithm needs goes through ``make_amp_interface``: the feature
group, where g_z sits in the features (``sdamp.motions.features.GRAVITY_Z_INDEX``), the forward
command, the terminal features of ended robots, the reward footing, and the expert clips.
"""

from __future__ import annotations

import numpy as np
import torch

from sdamp.amp.expert import ExpertSampler, SampleFn
from sdamp.amp.interface import AmpInterface


def motion_sample_fn(library, features: dict | None = None, frames: dict | None = None) -> SampleFn:
    """Adapter: ``MotionLibrary.sample_transitions`` (numpy Generator, numpy arrays) -> torch.

    The numpy generator of each call is seeded from the caller's torch generator, so all of the
    algorithm's sampling state is one torch generator (saved in checkpoints). ``features``
    (clip name -> (M, F) per-frame features) replaces the library's features of those clips at
    the drawn frames (``make_amp_interface`` passes the floor-lifted ones). ``frames`` (clip name
    -> int array of frames t) draws the transitions (t, t+1) of those clips uniformly among those
    t only (``expert_transition_frames``).
    """
    def sample(clip: str, n: int, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
        seed = int(torch.randint(0, 2**62, (1,), generator=generator, device=generator.device).item())
        rng = np.random.default_rng(seed)
        if frames is not None and clip in frames:
            t = frames[clip][rng.integers(0, len(frames[clip]), size=n)]
            f = features[clip] if features is not None and clip in features else library[clip].features
            return torch.from_numpy(f[t]), torch.from_numpy(f[t + 1])
        batch = library.sample_transitions(clip, n, rng)
        if features is not None and clip in features:
            f = features[clip]
            return torch.from_numpy(f[batch.frame]), torch.from_numpy(f[batch.frame + 1])
        return torch.from_numpy(batch.state), torch.from_numpy(batch.next_state)
    return sample


def expert_transition_frames(env, library, clips, max_self_penetration_m: float | None) -> dict[str, np.ndarray] | None:
    """Clip name -> (K,) int64 frames t whose transition (t, t+1) the discriminators are shown:
    in both frames no two of the robot's own collision geoms overlap by more than
    ``max_self_penetration_m`` (``G1Env.clip_self_penetration``). None (the limit is None): every
    transition. Why: 30 % of the walk clip's frames put the hands inside the hips (docs/env.md),
    a pose no simulated robot can reach, so D_loco could tell expert from policy by it alone.
    A clip with no such transition is a ValueError naming the clip and the limit."""
    if max_self_penetration_m is None:
        return None
    out = {}
    for c in dict.fromkeys(clips):
        ok = env.clip_self_penetration(c) <= max_self_penetration_m
        t = np.flatnonzero(ok[:-1] & ok[1:])
        if t.size == 0:
            raise ValueError(f"amp.expert_max_self_penetration_m {max_self_penetration_m} m leaves clip {c!r} "
                             f"no transition (its frames overlap by {env.clip_self_penetration(c).min():.4f} m "
                             "or more)")
        out[c] = t.astype(np.int64)
    return out


def gate_consistent_frames(library, amp_cfg, frames: dict[str, np.ndarray] | None) -> dict[str, np.ndarray]:
    """``frames`` (None: every transition of each clip) restricted, for the gated discriminators,
    to the transitions whose s_t the gate routes to the discriminator the clip trains: the
    recovery clip's tilted frames (|g_z + 1| > gate_threshold) for D_rec, the walk and run clips'
    upright ones for D_loco. In the ``global`` ablation every transition goes to one discriminator,
    so nothing is removed there.

    Why: 71 % of the recovery clip's transitions (5852 of 8195) have an upright s_t: the subject
    stands between falls. A policy transition that reaches D_rec is tilted by construction (the
    gate sent it there), so those frames can only ever be told apart by the tilt itself, and it is the
    column that separates D_rec's samples best (projected_gravity_z, one-threshold accuracy 0.87
    on the shipped policy: docs/training.md, "What gives the policy away"). A clip left with no
    transition is a ValueError naming it."""
    from sdamp.motions.features import GRAVITY_Z_INDEX
    from sdamp.robot.gate import route_rec

    clips = {amp_cfg.rec_clip: True, amp_cfg.walk_clip: False, amp_cfg.run_clip: False}
    out = {}
    for clip, want_rec in clips.items():
        t = frames[clip] if frames is not None and clip in frames else np.arange(library[clip].num_frames - 1)
        if getattr(amp_cfg, "discriminators", "gated") == "global":
            out[clip] = t
            continue
        rec = np.asarray(route_rec(torch.as_tensor(library[clip].features[t, GRAVITY_Z_INDEX]), amp_cfg.gate_threshold))
        kept = t[rec == want_rec]
        if kept.size == 0:
            raise ValueError(f"amp.expert_gate_consistent: clip {clip!r} has no transition the gate routes to "
                             f"D_{'rec' if want_rec else 'loco'} (gate_threshold {amp_cfg.gate_threshold})")
        out[clip] = kept.astype(np.int64)
    return out


def held_out_frames(library, clip: str, fraction: float) -> np.ndarray:
    """The transitions t of ``clip`` held back from the discriminators: those whose frame t + 1 lies
    in the clip's last ``fraction`` of frames (one contiguous segment, so a held-back transition
    never shares a frame with a trained one). Used by tools/style_probe.py to score clip motion
    the discriminators never saw. Shape (K,), int64; empty for fraction 0."""
    m = library[clip].num_frames
    first = int(np.ceil((1.0 - float(fraction)) * m)) if fraction > 0 else m
    return np.arange(max(first - 1, 0), m - 1, dtype=np.int64)


def without_held_out(library, amp_cfg, frames: dict[str, np.ndarray] | None) -> dict[str, np.ndarray] | None:
    """``frames`` minus each clip's ``held_out_frames`` at ``amp_cfg.expert_holdout_fraction`` (and
    minus the transition that straddles the boundary); None and fraction 0: unchanged."""
    fraction = float(getattr(amp_cfg, "expert_holdout_fraction", 0.0) or 0.0)
    if fraction == 0.0:
        return frames
    if not 0.0 < fraction < 0.5:
        raise ValueError(f"amp.expert_holdout_fraction: {fraction} must be in [0, 0.5)")
    clips = (amp_cfg.rec_clip, amp_cfg.walk_clip, amp_cfg.run_clip)
    out = {}
    for clip in dict.fromkeys(clips):
        t = frames[clip] if frames is not None and clip in frames else np.arange(library[clip].num_frames - 1)
        held = held_out_frames(library, clip, fraction)
        kept = t[t < (held[0] if held.size else library[clip].num_frames) - 1]
        if kept.size == 0:
            raise ValueError(f"amp.expert_holdout_fraction {fraction} leaves clip {clip!r} no transition")
        out[clip] = kept
    return out


def make_amp_interface(env, library, amp_cfg, device: str = "cpu") -> AmpInterface:
    """``AmpInterface`` of a ``sdamp.envs.G1Env`` and a ``sdamp.motions.MotionLibrary``."""
    from sdamp.motions.features import FEATURE_DIM, GRAVITY_Z_INDEX

    clips = (amp_cfg.rec_clip, amp_cfg.walk_clip, amp_cfg.run_clip)
    for clip in clips:
        if clip not in library.clip_names:
            raise ValueError(f"amp clip {clip!r} not in the motion library (has {list(library.clip_names)})")
    if library.feature_dim != FEATURE_DIM:
        raise ValueError(f"motion library feature_dim {library.feature_dim} != {FEATURE_DIM}")
    limit = getattr(amp_cfg, "expert_max_self_penetration_m", None)
    if limit is not None and (isinstance(limit, bool) or not isinstance(limit, (int, float)) or not limit > 0):
        raise ValueError(f"amp.expert_max_self_penetration_m: {limit!r} must be a positive number of metres or None")
    frames = expert_transition_frames(env, library, clips, limit)
    if getattr(amp_cfg, "expert_gate_consistent", False):
        frames = gate_consistent_frames(library, amp_cfg, frames)
    frames = without_held_out(library, amp_cfg, frames)
    return AmpInterface(
        obs_group="amp",
        feature_dim=FEATURE_DIM,
        gravity_z_index=GRAVITY_Z_INDEX,
        forward_command=lambda: _forward_command(env),
        terminal_features=_terminal_features,
        expert=ExpertSampler(motion_sample_fn(library, lifted_expert_features(env, library, clips), frames),
                             amp_cfg.rec_clip, amp_cfg.walk_clip, amp_cfg.run_clip, device),
        step_dt=float(env.step_dt),
        task_reward_dt_scaled=bool(getattr(env, "task_reward_dt_scaled", False)),
    )


def lifted_expert_features(env, library, clips) -> dict[str, np.ndarray]:
    """Clip name -> (M, F) float32 features of the clip as the env starts robots from it: raised
    by ``env.clip_floor_lift`` frame by frame (``sdamp.motions.features.lift_features``). The
    2 cm start clearance (``resets.clip_height_offset_m``) is not added: it is a drop, not a pose."""
    from sdamp.motions.features import lift_features

    return {c: lift_features(library[c].features, env.clip_floor_lift(c), library.rate_hz).astype(np.float32)
            for c in dict.fromkeys(clips)}


def _forward_command(env) -> torch.Tensor:
    """v_cmd_x (m/s) of every robot, (N,) float32; ``env.commands`` is (N, 3) vx, vy, wz."""
    return torch.as_tensor(env.commands[:, 0], dtype=torch.float32)


TERMINAL_KEY = "amp_terminal"


def _terminal_features(extras: dict, dones: torch.Tensor) -> torch.Tensor:
    if TERMINAL_KEY not in extras:
        raise KeyError(f"env reported dones but no extras[{TERMINAL_KEY!r}] with the pre-reset AMP features")
    return torch.as_tensor(extras[TERMINAL_KEY], dtype=torch.float32)


def seed_everything(seed: int) -> None:
    """Seed python, numpy and torch global RNGs."""
    import random

    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def apply_env_overrides(env_cfg, overrides: dict):
    """Set ``EnvCfg`` fields by dotted path (``{"terminations.long_down_s": 1.5}``); an unknown
    path is a ``ConfigError`` naming it. Lists become tuples. Returns env_cfg."""
    from sdamp.config.env_cfg import ConfigError
    from sdamp.config.train_cfg import set_dotted

    for dotted, value in overrides.items():
        try:
            set_dotted(env_cfg, dotted, value, "train_cfg env override")
        except ValueError as e:
            raise ConfigError(str(e)) from None
    return env_cfg


def build_env(cfg, rank: int = 0, device: str = "cpu"):
    """The training env of one process (its own robots, seeded seed + rank) and its AmpInterface.
    ``EnvCfg`` defaults, then the train config's ``env`` overrides, then robots/threads/seed.

    Returns (env, amp_interface, env_cfg).
    """
    from sdamp.config.env_cfg import EnvCfg
    from sdamp.envs import G1Env, check_env_cfg
    from sdamp.motions.library import MotionLibrary

    env_cfg = apply_env_overrides(EnvCfg(), getattr(cfg, "env", {}) or {})
    env_cfg.sim.num_envs = int(cfg.runner.num_envs)
    env_cfg.sim.num_threads = int(cfg.runner.threads)
    env_cfg.sim.seed = int(cfg.runner.seed) + rank
    check_env_cfg(env_cfg)
    library = MotionLibrary()
    env = G1Env(env_cfg, motion_library=library)
    return env, make_amp_interface(env, library, cfg.amp, device), env_cfg


def set_action_std(actor, std: float) -> None:
    """Set every action dimension's exploration std of an rsl-rl actor to ``std`` (its Gaussian's
    ``std_param``, or ``log_std_param`` when the std is learned in log space). For a resume that
    changes ``policy.init_noise_std``: the std is a learned parameter, so the checkpoint's would
    otherwise win over the config."""
    if not std > 0.0:
        raise ValueError(f"policy.init_noise_std must be > 0, got {std}")
    dist = actor.distribution
    with torch.no_grad():
        if getattr(dist, "std_type", "scalar") == "log":
            dist.log_std_param.fill_(float(np.log(std)))
        else:
            dist.std_param.fill_(std)


def actor_from_checkpoint(loaded: dict, train_cfg) -> torch.nn.Module:
    """The rsl-rl ``MLPModel`` actor of a checkpoint dict, on CPU, in eval mode."""
    from rsl_rl.models import MLPModel
    from tensordict import TensorDict

    from sdamp.config.train_cfg import to_rsl_rl_dict

    sd = loaded["actor_state_dict"]
    obs_dim = int(sd["mlp.0.weight"].shape[1])
    num_actions = int(sd["distribution.std_param"].shape[0]) if "distribution.std_param" in sd else None
    actor_cfg = dict(to_rsl_rl_dict(train_cfg)["actor"])
    actor_cfg.pop("class_name")
    obs = TensorDict({"policy": torch.zeros(1, obs_dim)}, batch_size=[1])
    actor = MLPModel(obs, {"actor": ["policy"]}, "actor", num_actions, **actor_cfg)
    actor.load_state_dict(sd)
    return actor.eval()


def export_run(run_dir, out_dir, ckpt=None, name=None):
    """Export the newest checkpoint of ``run_dir`` (or ``ckpt``) as a policy bundle (policy.onnx + bundle.json).

    The recipe is the checkpoint's own (``sdamp.amp.runner.checkpoint_recipe``: the copy it
    carries, else the run dir's files when no change came after it). The spec comes from its
    ``env_bundle_info.json`` (``G1Env.bundle_info()`` written at the start of training: the live
    term configs and the compiled training model) through ``sdamp.export.spec_from_env_info``. A
    recipe without it (older runs) falls back to its ``env_cfg.json`` (terms, timing, action clip,
    commands) and ``g1_bundle_spec`` (joint facts from g1.py and the MJCF). Returns the bundle
    directory. ``name`` is the bundle's name (``bundle.json`` "name"; default: the run's folder
    name, so an exported candidate says which run it came from).
    """
    import json
    from pathlib import Path

    from sdamp.amp.runner import checkpoint_recipe, latest_checkpoint, load_checkpoint
    from sdamp.config.train_cfg import from_dict
    from sdamp.export import ObsTermSpec, g1_bundle_spec, spec_from_env_info, write_bundle

    run_dir = Path(run_dir)
    name = name or run_dir.resolve().name
    ckpt = Path(ckpt) if ckpt is not None else latest_checkpoint(run_dir)
    if not (run_dir / "train_cfg.json").is_file():
        raise FileNotFoundError(f"{run_dir / 'train_cfg.json'} not found (is {run_dir} a run directory?)")
    loaded = load_checkpoint(ckpt)
    recipe = checkpoint_recipe(run_dir, loaded, ckpt)
    train_cfg = from_dict(json.loads(recipe["train_cfg.json"]))
    actor = actor_from_checkpoint(loaded, train_cfg)
    source = str(ckpt.resolve())
    if "env_bundle_info.json" in recipe:
        spec = spec_from_env_info(json.loads(recipe["env_bundle_info.json"]), name=name, source=source)
    elif "env_cfg.json" in recipe:
        env_cfg = json.loads(recipe["env_cfg.json"])
        obs_cfg, cmd, sim = env_cfg["observations"], env_cfg["commands"], env_cfg["sim"]
        spec = g1_bundle_spec(
            name=name, source=source,
            terms=[ObsTermSpec(t["name"], t["scale"], t["clip"], int(obs_cfg["history_length"])) for t in obs_cfg["terms"]],
            sim_dt_s=sim["sim_dt_s"], decimation=sim["decimation"],
            commands_normal={k: tuple(cmd["normal"][k]) for k in ("vx", "vy", "wz")},
            commands_fast={k: tuple(cmd["fast"][k]) for k in ("vx", "vy", "wz")},
            action_clip=sim.get("action_clip"),
        )
    else:
        raise FileNotFoundError(f"{run_dir}: neither env_bundle_info.json nor env_cfg.json (is it a run directory?)")
    if spec.obs_dim != actor.obs_dim:
        raise ValueError(f"{ckpt}: actor input dim {actor.obs_dim} != observation dim {spec.obs_dim} of the run's env")
    return write_bundle(out_dir, spec, actor.as_onnx(verbose=False), None, seed=int(train_cfg.runner.seed))
