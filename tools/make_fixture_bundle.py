"""Writes a fixture policy bundle: a random MLP with the real G1 joint facts, exported exactly
as trained policies are (sdamp.export.write_bundle), for tests and the demo until a trained
policy exists.

Observation: the paper's 6 terms (docs/bundle.md) x 4 frames, frame-major = 384 values, with the
env's default term scales. Network: 384 -> 64 -> 64 -> 29, ELU, behind a random observation
normalizer (mean ~ N(0, 0.1^2), std ~ U(0.5, 1.5), eps 1e-2, as rsl-rl's EmpiricalNormalization).
The last layer is scaled by 0.01 (weights) and zero bias, so the action on the standing default
observation is small (|a| < 0.05, i.e. a few mrad of joint target) and the robot is not thrown around.

Usage: python tools/make_fixture_bundle.py --out DIR [--seed S] [--history-layout frame_major|term_major]
Exit status 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

from sdamp.export import BundleError, ObsTermSpec, g1_bundle_spec, write_bundle

HIDDEN = (64, 64)
LAST_LAYER_GAIN = 0.01
HISTORY = 4
SIM_DT_S = 0.005
DECIMATION = 4
# The env's defaults (sdamp/config/env_cfg.py) at the time of writing; a fixture does not read
# training configs so that it stays the same bundle for the same seed.
TERMS = (
    ("base_ang_vel", 0.25),
    ("projected_gravity", 1.0),
    ("velocity_commands", (2.0, 2.0, 0.25)),
    ("joint_pos_rel", 1.0),
    ("joint_vel", 0.05),
    ("last_action", 1.0),
)
COMMANDS_NORMAL = {"vx": (-0.5, 1.0), "vy": (-0.3, 0.3), "wz": (-1.0, 1.0)}
COMMANDS_FAST = {"vx": (-1.5, 3.0), "vy": (-0.5, 0.5), "wz": (-1.0, 1.0)}


class Normalizer(torch.nn.Module):
    """(x - mean) / (std + eps), the form of rsl-rl's EmpiricalNormalization."""

    def __init__(self, mean: torch.Tensor, std: torch.Tensor, eps: float = 1e-2):
        super().__init__()
        self.register_buffer("mean", mean[None])
        self.register_buffer("std", std[None])
        self.eps = eps

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / (self.std + self.eps)


def make_actor(obs_dim: int, seed: int) -> tuple[torch.nn.Module, torch.nn.Module]:
    """Random (actor, normalizer) for obs_dim inputs and 29 outputs. Deterministic in seed."""
    gen = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    layers: list[torch.nn.Module] = []
    dims = (obs_dim, *HIDDEN)
    for a, b in zip(dims[:-1], dims[1:]):
        layers += [torch.nn.Linear(a, b), torch.nn.ELU()]
    last = torch.nn.Linear(dims[-1], 29)
    with torch.no_grad():
        last.weight.mul_(LAST_LAYER_GAIN)
        last.bias.zero_()
    actor = torch.nn.Sequential(*layers, last)
    mean = 0.1 * torch.randn(obs_dim, generator=gen)
    std = 0.5 + torch.rand(obs_dim, generator=gen)
    return actor.eval(), Normalizer(mean, std).eval()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Write a random-MLP fixture policy bundle (docs/bundle.md).")
    parser.add_argument("--out", type=Path, required=True, help="bundle directory to write")
    parser.add_argument("--seed", type=int, default=0, help="seed of the weights, normalizer and selftest")
    parser.add_argument("--history-layout", choices=("frame_major", "term_major"), default="frame_major")
    args = parser.parse_args(argv)
    terms = [ObsTermSpec(name, scale, None, HISTORY) for name, scale in TERMS]
    try:
        spec = g1_bundle_spec(name=f"fixture_seed{args.seed}", source="fixture", terms=terms, sim_dt_s=SIM_DT_S,
                              decimation=DECIMATION, commands_normal=COMMANDS_NORMAL, commands_fast=COMMANDS_FAST,
                              history_layout=args.history_layout)
        actor, normalizer = make_actor(spec.obs_dim, args.seed)
        out = write_bundle(args.out, spec, actor, normalizer, seed=args.seed)
    except (OSError, KeyError, BundleError) as e:
        print(f"make_fixture_bundle: {e}", file=sys.stderr)
        return 2
    print(f"wrote {out} (obs_dim {spec.obs_dim}, {args.history_layout})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
