"""Gate routing, v_hat clamping, and the expert walk/run mixture."""

import math

import pytest
import torch

from sdamp.amp.expert import ExpertSampler
from sdamp.robot.gate import gate_signal, route_rec, tilt_deg_of_threshold, v_hat


def test_gate_routes_strictly_above_threshold():
    # The threshold is the float32 signal of g_z = -0.4 itself: equal is loco, one ulp-ish above is rec.
    gz = torch.tensor([-1.0, -0.5, -0.4, -0.4 + 1e-6, -0.4 - 1e-6, 0.0, 1.0])
    sig = gate_signal(gz)
    thr = float(sig[2])  # the signal of g_z = -0.4, i.e. 0.6 in float32
    rec = route_rec(gz, thr)
    assert rec.tolist() == [False, False, False, True, False, True, True]


def test_gate_default_threshold_equation():
    gz = torch.tensor([-1.0, -0.41, -0.39, -0.1, 0.5])
    assert route_rec(gz, 0.6).tolist() == [False, False, True, True, True]


def test_threshold_tilt_conversion():
    assert tilt_deg_of_threshold(0.6) == pytest.approx(math.degrees(math.acos(0.4)))
    assert tilt_deg_of_threshold(0.6) == pytest.approx(66.42182, abs=1e-4)
    # The paper's "37 deg" is sin(theta) = 0.6: its 1 - cos is 0.2.
    assert tilt_deg_of_threshold(0.2) == pytest.approx(math.degrees(math.asin(0.6)), abs=1e-9)


def test_v_hat_clamps_to_unit_interval():
    v = torch.tensor([-1.5, -0.1, 0.0, 0.75, 1.5, 3.0, 4.0])
    assert v_hat(v, 3.0).tolist() == pytest.approx([0.0, 0.0, 0.0, 0.25, 0.5, 1.0, 1.0])


def test_v_hat_rejects_bad_v_max():
    with pytest.raises(ValueError, match="v_max"):
        v_hat(torch.zeros(2), 0.0)


def _clip_tag_sampler(clip, n, generator):
    tag = {"walk": 0.0, "run": 1.0, "rec": 2.0}[clip]
    s = torch.full((n, 3), tag)
    return s, s + 10.0


@pytest.mark.parametrize("vh", [0.0, 0.1, 0.37, 0.5, 0.9, 1.0])
def test_walk_run_fraction_equals_v_hat(vh):
    sampler = ExpertSampler(_clip_tag_sampler, "rec", "walk", "run")
    g = torch.Generator().manual_seed(3)
    n = 100_000
    s, s_next, cond = sampler.loco(torch.full((n,), vh), g)
    run_fraction = (s[:, 0] == 1.0).float().mean().item()
    assert abs(run_fraction - vh) < 0.01
    assert torch.equal(cond.squeeze(-1), torch.full((n,), vh))
    assert torch.equal(s_next, s + 10.0)  # s and s_next of one row come from the same clip draw


def test_each_row_keeps_its_own_v_hat():
    sampler = ExpertSampler(_clip_tag_sampler, "rec", "walk", "run")
    g = torch.Generator().manual_seed(4)
    vh = torch.tensor([0.0, 1.0] * 50_000)
    s, _, cond = sampler.loco(vh, g)
    assert torch.equal(cond.squeeze(-1), vh)
    assert torch.equal(s[:, 0], vh)  # v_hat 0 -> walk always, 1 -> run always, row by row


def test_least_occupied_bin_finds_the_gap_between_modes():
    import numpy as np

    from sdamp.amp.gate_histogram import least_occupied_bin

    rng = np.random.default_rng(0)
    upright = np.abs(rng.normal(0.0, 0.05, 10_000))
    lying = rng.normal(1.0, 0.05, 3_000)
    bridge = np.concatenate([rng.uniform(0.2, 0.5, 300), rng.uniform(0.6, 0.95, 300)])  # nothing in [0.5, 0.6)
    centre, density = least_occupied_bin({"a": upright, "b": np.concatenate([lying, bridge])})
    assert 0.5 < centre < 0.6 and density == 0.0
