"""The style probe (sdamp.eval.style_probe): its ranking rule, and its scores with the shipped
policy's trained discriminators."""

import math
from pathlib import Path

import pytest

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
