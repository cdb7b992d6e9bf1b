"""The style probe (sdamp.eval.style_probe): its ranking rule, and its scores with the shipped
policy's trained discriminators."""

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from sdamp.eval.style_probe import DIAGNOSTIC_SOURCES, REGIMES, SOURCES, ProbeResult, probe, ranked

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "policies" / "g1_unified"

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _results(scores: dict[str, float]) -> list[ProbeResult]:
    return [ProbeResult(regime, source, score, 10) for regime in REGIMES for source, score in scores.items()]


def test_ranked_needs_the_strict_order_of_the_ranked_sources_and_ignores_the_diagnostic_one():
    assert SOURCES == ("clip", "policy", "arms_frozen", "random") and DIAGNOSTIC_SOURCES == ("still",)
    good = {"clip": 0.9, "policy": 0.8, "arms_frozen": 0.7, "random": 0.6}
    assert all(ranked(_results(good)).values())
    assert all(ranked(_results({**good, "still": 5.0})).values())  # still is not ranked
    assert not any(ranked(_results({**good, "random": 0.85})).values())  # random above the policy
    assert not any(ranked(_results({**good, "arms_frozen": 0.8})).values())  # a tie is not an order
    assert not any(ranked(_results({**good, "policy": math.nan})).values())


def test_shipped_discriminators_pay_the_clip_above_every_rollout_source():
    """The shipped (clock-trained) discriminators detect the policy (docs/training.md): whatever the
    rollouts' order, each regime's clip scores above all of them, and every source is scored."""
    results, _ = probe(SHIPPED, SHIPPED / "checkpoint.pt", robots=2, seconds=1.0, seed=0)
    got = {(r.regime, r.source): r for r in results}
    assert set(got) == {(g, s) for g in REGIMES for s in SOURCES + DIAGNOSTIC_SOURCES}
    for regime in ("walk", "run"):
        clip = got[(regime, "clip")]
        assert clip.transitions > 0
        for source in SOURCES[1:] + DIAGNOSTIC_SOURCES:
            other = got[(regime, source)]
            assert other.transitions > 0, (regime, source)
            assert clip.score > other.score, (regime, source, clip.score, other.score)


def _disc_with_hidden(first: torch.Tensor, last: torch.Tensor, bias: float = 0.0):
    """A real Discriminator (fresh normalizer) whose one hidden ReLU layer has the given weights."""
    from sdamp.amp.discriminator import Discriminator
    from sdamp.motions.features import FEATURE_DIM

    disc = Discriminator(FEATURE_DIM, 1, (first.shape[0],), "relu")
    lin0, lin1 = disc.trunk[0], disc.trunk[2]
    with torch.no_grad():
        lin0.weight.copy_(first)
        lin0.bias.zero_()
        lin1.weight.copy_(last.reshape(1, -1))
        lin1.bias.fill_(bias)
    disc.eval()
    return disc


def test_separation_of_a_linear_discriminator_gives_each_blocks_hand_computed_part_and_r2_one():
    """relu(x) - relu(-x) = x, so hidden weights [I; -I] and output weights [a; -a] make the
    output exactly a . x + 0.3: each block's part of the gap is a_block . (clip - policy) over that
    block's inputs in both frames, the parts sum to the gap, and the linear fit is exact."""
    from sdamp.eval.style_probe import separation
    from sdamp.motions.features import FEATURE_DIM, FEATURE_LAYOUT
    from sdamp.robot import g1

    dim = 2 * FEATURE_DIM + 1
    gen = torch.Generator().manual_seed(0)
    a = torch.randn(dim, generator=gen)
    eye = torch.eye(dim)
    disc = _disc_with_hidden(torch.cat([eye, -eye]), torch.cat([a, -a]), bias=0.3)
    rng = np.random.default_rng(1)
    n = 200
    clip = (rng.normal(1.0, 1.0, (n, FEATURE_DIM)), rng.normal(1.0, 1.0, (n, FEATURE_DIM)))
    policy = (rng.normal(0.0, 1.0, (n, FEATURE_DIM)), rng.normal(0.0, 1.0, (n, FEATURE_DIM)))
    other = (rng.normal(-2.0, 3.0, (50, FEATURE_DIM)), rng.normal(-2.0, 3.0, (50, FEATURE_DIM)))
    sep = separation(disc, "walk", clip, policy, {"other": other}, cond=0.4)
    scale = 1.0 / (1.0 + disc.normalizer.eps)  # the fresh normalizer: x / (1 + eps)
    an = a.numpy().astype(np.float64)
    for block, sl in FEATURE_LAYOUT.items():
        want = scale * sum(float(((clip[f][:, sl] - policy[f][:, sl]) @ an[off + sl.start: off + sl.stop]).mean())
                           for f, off in ((0, 0), (1, FEATURE_DIM)))
        assert sep.block_shift[block] == pytest.approx(want, abs=1e-4), block
    assert sum(sep.block_shift.values()) == pytest.approx(sep.gap, abs=1e-4)
    assert sep.linear_r2 == pytest.approx(1.0, abs=1e-6)
    first = FEATURE_LAYOUT["joint_pos"].start
    assert list(sep.joint_shift) == list(g1.JOINT_NAMES)
    for j, name in enumerate(g1.JOINT_NAMES):
        k = first + j
        want = scale * sum(float(((clip[f][:, k] - policy[f][:, k]) * an[off + k]).mean()) for f, off in ((0, 0), (1, FEATURE_DIM)))
        assert sep.joint_shift[name] == pytest.approx(want, abs=1e-4), name
    assert sum(sep.joint_shift.values()) == pytest.approx(sep.block_shift["joint_pos"], abs=1e-4)
    jp = FEATURE_LAYOUT["joint_pos"]
    assert sep.posture_distance["clip"] == 0.0
    for name, pair in (("policy", policy), ("other", other)):
        want = np.linalg.norm(pair[0][:, jp].mean(axis=0) - clip[0][:, jp].mean(axis=0))
        assert sep.posture_distance[name] == pytest.approx(want, rel=1e-9), name


def test_separation_sees_a_discriminator_that_pays_for_spread_as_nonlinear():
    """Output |x_0| (hidden weights e_0 and -e_0, output weights 1 and 1) on samples symmetric about
    0: no linear function of the input explains it (R^2 near 0), and a source with the same mean
    but twice the spread in feature 0 only is told apart, which a linear discriminator cannot do."""
    from sdamp.eval.style_probe import separation
    from sdamp.motions.features import FEATURE_DIM

    dim = 2 * FEATURE_DIM + 1
    first = torch.zeros(2, dim)
    first[0, 0], first[1, 0] = 1.0, -1.0
    disc = _disc_with_hidden(first, torch.ones(2))
    rng = np.random.default_rng(2)
    n = 4000
    clip = (rng.normal(0.0, 1.0, (n, FEATURE_DIM)), rng.normal(0.0, 1.0, (n, FEATURE_DIM)))
    policy = (clip[0].copy(), clip[1].copy())
    policy[0][:, 0] *= 2.0
    sep = separation(disc, "walk", clip, policy, {}, cond=0.4)
    assert sep.linear_r2 < 0.05
    assert sep.gap < -0.5  # E|x| of N(0, 1) vs N(0, 4): 0.80 vs 1.60, over 1 + eps
    assert sep.block_shift["base_height"] == pytest.approx(sep.gap, abs=0.05)  # feature 0 is base_height
    with pytest.raises(ValueError, match="walk.*needs clip and policy"):
        separation(disc, "walk", (clip[0][:0], clip[1][:0]), policy, {}, cond=0.4)
