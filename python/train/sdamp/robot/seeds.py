"""Seed ranges: what training may use and what the evaluation holds out.

Training draws everything (the run, the env's robots and commands, the fallen-start cache) from
seeds in ``TRAINING_SEEDS``; the evaluation's seeds lie in two ranges outside it: ``dev`` for
screening checkpoints and ``release`` for the one report of a shipped policy. The evaluation's
trials, its start-pose bank and its randomized conditions are drawn from its seed, so a release
report is made of poses and conditions that neither training nor checkpoint screening has seen.
Training's entry points refuse a seed outside ``TRAINING_SEEDS`` (``check_training_seed``).
"""

from __future__ import annotations

TRAINING_SEEDS = range(0, 1_000_000)
"""Seeds a training run, its env (``sim.seed`` and ``sim.seed + 1`` for the fallen cache, plus the
distributed rank) and ``tools/make_fallen_states.py`` may use."""

EVAL_SEED_SETS = {
    "dev": range(1_000_000, 1_001_000),
    "release": range(2_000_000, 2_001_000),
}
"""The evaluation's seed sets: ``dev`` screens checkpoints, ``release`` reports a shipped policy
(``tools/ship_policy.py`` refuses a report made with any other seed)."""


def seed_set(seed: int) -> str | None:
    """``dev`` or ``release`` for an evaluation seed, None for any other."""
    return next((name for name, r in EVAL_SEED_SETS.items() if seed in r), None)


def check_training_seed(seed: int, what: str) -> int:
    """Returns ``seed`` if training may use it; else raises ValueError naming ``what`` (the field
    or flag) and the range."""
    if not isinstance(seed, int) or isinstance(seed, bool) or seed not in TRAINING_SEEDS:
        held = ", ".join(f"{n} [{r.start}, {r.stop})" for n, r in EVAL_SEED_SETS.items())
        raise ValueError(f"{what}: {seed!r} is not a training seed (training uses [{TRAINING_SEEDS.start}, "
                         f"{TRAINING_SEEDS.stop}); the evaluation holds out {held})")
    return seed
