"""Discriminator: style reward at known logits, loss pieces, normalizer, replay, learning checks."""

import math

import numpy as np
import pytest
import torch

from sdamp.amp.discriminator import STYLE_REWARD_MAX, Discriminator, style_reward_from_logits
from sdamp.amp.expert import ExpertSampler
from sdamp.amp.normalizer import SyncedNormalization
from sdamp.amp.replay import TransitionReplay


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_style_reward_at_known_logits():
    logits = torch.tensor([0.0, math.log(3.0), -math.log(3.0), 20.0, -20.0], dtype=torch.float64)
    r = style_reward_from_logits(logits)
    # D = sigmoid(l): l = 0 -> D = 1/2, r = log 2; l = log 3 -> D = 3/4, r = log 4;
    # l = -log 3 -> D = 1/4, r = log(4/3); l = 20 -> 1 - D < 1e-4, r = -log(1e-4); l = -20 -> r = log(1 + e^-20).
    expected = [math.log(2.0), math.log(4.0), math.log(4.0 / 3.0), -math.log(1e-4), math.log1p(math.exp(-20.0))]
    assert r.tolist() == pytest.approx(expected, rel=1e-12, abs=1e-15)
    assert STYLE_REWARD_MAX == pytest.approx(9.210340371976182)


def test_style_reward_equals_formula_on_a_grid():
    logits = torch.linspace(-15, 15, 301, dtype=torch.float64)
    d = torch.sigmoid(logits)
    formula = -torch.log(torch.clamp(1 - d, min=1e-4))
    assert torch.allclose(style_reward_from_logits(logits), formula, rtol=1e-9, atol=1e-9)


def test_normalizer_matches_numpy_and_survives_empty_batches():
    g = torch.Generator().manual_seed(0)
    norm = SyncedNormalization([4])
    chunks = [torch.randn(50, 4, generator=g) * 3 + 1, torch.zeros(0, 4), torch.randn(7, 4, generator=g) - 2]
    for c in chunks:
        norm.update(c)
    allx = torch.cat(chunks).numpy().astype(np.float64)
    assert int(norm.count) == 57
    assert np.allclose(norm.mean.numpy(), allx.mean(0), atol=1e-5)
    assert np.allclose(norm.std.numpy(), allx.std(0), atol=1e-5)
    assert torch.isfinite(norm._std).all()


def test_gradient_penalty_is_taken_on_the_normalized_input():
    torch.manual_seed(0)
    d = Discriminator(3, 1, hidden_dims=(16,), gp_weight=2.0)
    d.normalizer._mean.copy_(torch.tensor([[1.0, -2.0, 0.5]]))
    d.normalizer._std.copy_(torch.tensor([[2.0, 0.5, 4.0]]))
    s, s2, c = torch.randn(32, 3), torch.randn(32, 3), torch.rand(32, 1)
    _, info = d.compute_loss((s, s2, c), (s + 1, s2 - 1, c))
    # Independent oracle: d logit / d x_norm = (d logit / d x_raw) * (std + eps) for the state parts.
    s_r, s2_r = s.clone().requires_grad_(True), s2.clone().requires_grad_(True)
    c_r = c.clone().requires_grad_(True)
    logit = d(s_r, s2_r, c_r)
    gs, gs2, gc = torch.autograd.grad(logit.sum(), (s_r, s2_r, c_r))
    scale = d.normalizer._std + d.normalizer.eps
    gp = ((gs * scale).square().sum(-1) + (gs2 * scale).square().sum(-1) + gc.square().sum(-1)).mean()
    assert info["gp"] == pytest.approx(gp.item(), rel=1e-5)


def test_replay_ring_buffer_order_and_round_trip():
    rb = TransitionReplay(5, 2, 1)
    for i in range(3):
        x = torch.full((3, 2), float(i))
        rb.insert(x, x + 0.5, torch.full((3, 1), float(i)))
    assert len(rb) == 5 and rb.cursor == 4
    # 0s fill slots 0-2; 1s go to 3, 4, 0; 2s to 1, 2, 3; the cursor ends at 4.
    assert rb.states[:, 0].tolist() == [1.0, 2.0, 2.0, 2.0, 1.0]
    assert rb.next_states[:, 0].tolist() == [1.5, 2.5, 2.5, 2.5, 1.5]
    rb2 = TransitionReplay(5, 2, 1)
    rb2.load_state_dict(rb.state_dict())
    assert torch.equal(rb2.states, rb.states) and rb2.cursor == rb.cursor and len(rb2) == len(rb)
    g1, g2 = torch.Generator().manual_seed(1), torch.Generator().manual_seed(1)
    assert all(torch.equal(a, b) for a, b in zip(rb.sample(20, g1), rb2.sample(20, g2)))


def _train(d: Discriminator, expert_fn, policy_fn, steps: int = 300, n: int = 256):
    for _ in range(steps):
        e, p = expert_fn(n), policy_fn(n)
        d.update_normalization(torch.cat([e[0], p[0]]))
        loss, _ = d.compute_loss(e, p)
        d.optimizer.zero_grad()
        loss.backward()
        d.optimizer.step()
    with torch.no_grad():
        e, p = expert_fn(4096), policy_fn(4096)
        return ((d(*e) > 0).float().mean().item() + (d(*p) < 0).float().mean().item()) / 2


def test_discriminator_separates_expert_from_random_transitions():
    torch.manual_seed(0)
    g = torch.Generator().manual_seed(0)

    def expert(n):  # a smooth 'gait': s' = rotation of s on a circle
        ph = torch.rand(n, generator=g) * 6.283
        s = torch.stack([ph.cos(), ph.sin(), torch.zeros(n)], -1)
        return s, torch.stack([(ph + 0.1).cos(), (ph + 0.1).sin(), torch.zeros(n)], -1), None

    def policy(n):
        return torch.randn(n, 3, generator=g), torch.randn(n, 3, generator=g), None

    d = Discriminator(3, 0, hidden_dims=(64, 64), learning_rate=1e-3, gp_weight=1.0)
    assert _train(d, expert, policy) > 0.95


def _const_sampler(clip, n, generator):
    s = torch.zeros(n, 3)
    return s, s.clone()


@pytest.mark.parametrize("paired", [True, False])
def test_d_loco_cannot_beat_chance_from_v_hat_alone(paired):
    """Expert and policy states are identical (all zero); only v_hat could tell them apart.

    With the pairing (each expert sample carries the v_hat of the policy sample it is contrasted
    with) D stays at chance. The unpaired control (expert v_hat uniform while the policy is mostly
    commanded slow) shows the check can fail: D then learns v_hat.
    """
    torch.manual_seed(1)
    g = torch.Generator().manual_seed(1)
    sampler = ExpertSampler(_const_sampler, "rec", "walk", "run")

    def batches(n):
        vh = torch.rand(n, generator=g) ** 4
        s = torch.zeros(n, 3)
        policy = (s, s.clone(), vh[:, None])
        expert = sampler.loco(vh if paired else torch.rand(n, generator=g), g)
        return expert, policy

    d = Discriminator(3, 1, hidden_dims=(64, 64), learning_rate=1e-3, gp_weight=0.0, logit_reg_weight=0.0)
    for _ in range(300):
        loss, _ = d.compute_loss(*batches(256))
        d.optimizer.zero_grad()
        loss.backward()
        d.optimizer.step()
    with torch.no_grad():
        e, p = batches(8192)
        acc = ((d(*e) > 0).float().mean().item() + (d(*p) < 0).float().mean().item()) / 2
    if paired:
        assert abs(acc - 0.5) < 0.03
    else:
        assert acc > 0.65


def test_lsgan_reward_and_loss_at_known_outputs():
    from sdamp.amp.discriminator import Discriminator, lsgan_style_reward

    d = torch.tensor([1.0, 0.0, -1.0, 3.0, 5.0])
    # 1 - 0.25 (d - 1)^2: 1 at the expert target, 0.75 at 0, 0 at the policy target -1 and beyond 3
    assert torch.allclose(lsgan_style_reward(d), torch.tensor([1.0, 0.75, 0.0, 0.0, 0.0]))
    disc = Discriminator(3, 0, hidden_dims=(8,), objective="lsgan", gp_weight=0.0)
    with torch.no_grad():
        for p in disc.trunk.parameters():
            p.zero_()
        disc.trunk[-1].bias.fill_(0.5)  # every output 0.5
    e = (torch.randn(16, 3), torch.randn(16, 3), None)
    loss, info = disc.compute_loss(e, e)
    # 0.5 * ((0.5 - 1)^2 + (0.5 + 1)^2) = 0.5 * (0.25 + 2.25) = 1.25
    assert info["bce"] == pytest.approx(1.25)
    assert loss.item() == pytest.approx(1.25)
    assert torch.allclose(disc.style_reward(*e), torch.full((16,), 1 - 0.25 * 0.25))
    with pytest.raises(ValueError, match="amp.disc.objective"):
        Discriminator(3, 0, objective="wgan")
