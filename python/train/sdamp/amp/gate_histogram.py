"""Where does the gate threshold fall in the distribution of |g_z + 1|? From clips and rollouts.

    python -m sdamp.amp.gate_histogram [--run RUN_DIR] [--steps N] [--envs N] [--json FILE]

Prints a markdown histogram (counts per bin of |g_z + 1|) of the three reference clips and, with
``--steps``, of env rollouts (the newest checkpoint of ``--run``'s policy, or zero actions without
``--run``), the fraction of samples above candidate thresholds, and the least-occupied bin between
0.2 and 0.95, i.e. between the upright mode (< 0.2) and the lying mode (about 1): the
low-occupancy region the paper argues the threshold should sit in.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

EDGES = np.round(np.arange(0.0, 2.0001, 0.1), 10)
CANDIDATES = (0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8)


def histogram(signal: np.ndarray, edges: np.ndarray = EDGES) -> np.ndarray:
    """Counts of |g_z + 1| per bin [edges[i], edges[i+1]); the last bin includes 2.0."""
    return np.histogram(np.asarray(signal, dtype=np.float64), bins=edges)[0]


def least_occupied_bin(signals: dict[str, np.ndarray], lo: float = 0.2, hi: float = 0.95, width: float = 0.05) -> tuple[float, float]:
    """Centre and pooled density of the emptiest bin of width ``width`` in [lo, hi].

    Each source is normalized to a density before pooling, so a long walk clip does not drown a
    short recovery clip. Returns (centre, pooled density per unit of |g_z + 1|).
    """
    edges = np.arange(lo, hi + 1e-9, width)
    pooled = np.zeros(edges.size - 1)
    for s in signals.values():
        s = np.asarray(s, dtype=np.float64)
        pooled += np.histogram(s, bins=edges)[0] / max(s.size, 1) / width
    i = int(np.argmin(pooled))
    return float(0.5 * (edges[i] + edges[i + 1])), float(pooled[i])


def clip_signals(library) -> dict[str, np.ndarray]:
    """|g_z + 1| of every frame of every clip (``ClipData.gate``), by clip name."""
    return {name: np.asarray(library[name].gate, dtype=np.float64) for name in library.clip_names}


def rollout_signal(env, policy, steps: int, gravity_z_index: int) -> np.ndarray:
    """|g_z + 1| of every robot at every step of a rollout of ``policy`` (obs TensorDict -> actions)."""
    import torch

    out = []
    obs = env.get_observations()
    with torch.inference_mode():
        for _ in range(steps):
            out.append((obs["amp"][:, gravity_z_index] + 1.0).abs().cpu().numpy())
            obs, _, _, _ = env.step(policy(obs))
    return np.concatenate(out)


def markdown(signals: dict[str, np.ndarray]) -> str:
    """Histogram table + fraction above each candidate threshold + the emptiest bin."""
    names = list(signals)
    lines = ["| abs(g_z + 1) | " + " | ".join(names) + " |", "|---|" + "---:|" * len(names)]
    counts = {n: histogram(signals[n]) for n in names}
    for i in range(EDGES.size - 1):
        if all(counts[n][i] == 0 for n in names):
            continue
        lines.append(f"| [{EDGES[i]:.1f}, {EDGES[i + 1]:.1f}) | " + " | ".join(str(int(counts[n][i])) for n in names) + " |")
    lines.append("")
    lines.append("| threshold (tilt) | " + " | ".join(f"share above, {n}" for n in names) + " |")
    lines.append("|---|" + "---:|" * len(names))
    for t in CANDIDATES:
        tilt = math.degrees(math.acos(1.0 - t))
        lines.append(f"| {t:.1f} ({tilt:.1f} deg) | " + " | ".join(f"{float(np.mean(signals[n] > t)):.4f}" for n in names) + " |")
    centre, dens = least_occupied_bin(signals)
    lines.append("")
    for n in names:
        c, d = least_occupied_bin({n: signals[n]})
        lines.append(f"- {n}: least-occupied 0.05-wide bin in [0.2, 0.95]: centre {c:.3f} (density {d:.4f}).")
    lines.append(f"Least-occupied 0.05-wide bin in [0.2, 0.95] (sources pooled as densities): centre {centre:.3f}, "
                 f"density {dens:.4f}.")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m sdamp.amp.gate_histogram", description=__doc__.split("\n\n")[0])
    p.add_argument("--run", type=Path, default=None, help="run dir whose newest checkpoint drives the rollouts")
    p.add_argument("--steps", type=int, default=0, help="rollout steps (0: clips only)")
    p.add_argument("--envs", type=int, default=64, help="robots in the rollout env")
    p.add_argument("--json", type=Path, default=None, help="also write the raw histograms as JSON here")
    args = p.parse_args(argv)
    if args.steps < 0 or args.envs < 1:
        print("gate_histogram: --steps must be >= 0 and --envs >= 1", file=sys.stderr)
        return 2
    from sdamp.motions.library import MotionLibrary

    signals = clip_signals(MotionLibrary())
    if args.steps > 0:
        import torch

        from sdamp.amp.glue import actor_from_checkpoint, build_env
        from sdamp.amp.runner import latest_checkpoint, load_checkpoint
        from sdamp.config.train_cfg import from_dict, smoke
        from sdamp.motions.features import GRAVITY_Z_INDEX

        cfg = smoke() if args.run is None else from_dict(json.loads((args.run / "train_cfg.json").read_text()))
        cfg.runner.num_envs = args.envs
        env, _, _ = build_env(cfg)
        if args.run is None:
            label = "rollout, zero actions"
            policy = lambda obs: torch.zeros(env.num_envs, env.num_actions)  # noqa: E731
        else:
            ckpt = latest_checkpoint(args.run)
            actor = actor_from_checkpoint(load_checkpoint(ckpt), cfg)
            label = f"rollout, {ckpt.parent.parent.name}/{ckpt.name}"
            policy = lambda obs: actor(obs)  # noqa: E731
        signals[label] = rollout_signal(env, policy, args.steps, GRAVITY_Z_INDEX)
    print(markdown(signals))
    if args.json is not None:
        args.json.write_text(json.dumps({"edges": EDGES.tolist(),
                                         "counts": {k: histogram(v).tolist() for k, v in signals.items()}}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
