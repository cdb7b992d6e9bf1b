"""sdamp.eval.disc_offline: the offline discriminator trains on what it is given and its separation
names the feature that tells the two sets apart."""

import numpy as np
import pytest
import torch

from sdamp.amp.discriminator import Discriminator
from sdamp.eval.disc_offline import train_offline
from sdamp.eval.style_probe import separation
from sdamp.motions.features import FEATURE_DIM, FEATURE_LAYOUT

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _sets(rng, n, shift_block: str, shift: float):
    def one(mean_shift):
        s, n_ = rng.normal(0.0, 1.0, (n, FEATURE_DIM)), rng.normal(0.0, 1.0, (n, FEATURE_DIM))
        s[:, FEATURE_LAYOUT[shift_block]] += mean_shift
        n_[:, FEATURE_LAYOUT[shift_block]] += mean_shift
        return s, n_
    return one(shift), one(0.0)


def test_trained_offline_discriminator_separates_two_sets_by_the_block_that_differs():
    """Expert and policy differ only in the mean of joint_vel (+1 in every dimension): the trained
    discriminator tells held-out samples apart, and the separation puts the gap in joint_vel."""
    rng = np.random.default_rng(0)
    expert, policy = _sets(rng, 2000, "joint_vel", 1.0)
    test_e, test_p = _sets(rng, 500, "joint_vel", 1.0)
    torch.manual_seed(0)
    disc = Discriminator(FEATURE_DIM, 1, (64, 32), "relu", learning_rate=1e-3, gp_weight=1.0, objective="lsgan")
    train_offline(disc, expert, policy, cond=0.4, steps=300, batch=256, norm="mix", seed=0)
    c = torch.full((500, 1), 0.4)
    with torch.no_grad():
        acc_e = float((disc(torch.as_tensor(test_e[0]).float(), torch.as_tensor(test_e[1]).float(), c) > 0).float().mean())
        acc_p = float((disc(torch.as_tensor(test_p[0]).float(), torch.as_tensor(test_p[1]).float(), c) < 0).float().mean())
    assert acc_e > 0.95 and acc_p > 0.95, (acc_e, acc_p)
    sep = separation(disc, "walk", test_e, test_p, {}, cond=0.4)
    assert sep.gap > 1.0
    assert sep.block_shift["joint_vel"] > 0.8 * sep.gap
    assert all(abs(v) < 0.1 * sep.gap for b, v in sep.block_shift.items() if b != "joint_vel")


def test_train_offline_rejects_bad_arguments_by_name():
    rng = np.random.default_rng(1)
    expert, policy = _sets(rng, 10, "base_height", 1.0)
    disc = Discriminator(FEATURE_DIM, 1, (8,), "relu")
    with pytest.raises(ValueError, match="norm must be one of"):
        train_offline(disc, expert, policy, 0.4, steps=1, batch=4, norm="policy", seed=0)
    with pytest.raises(ValueError, match="steps"):
        train_offline(disc, expert, policy, 0.4, steps=0, batch=4, norm="mix", seed=0)
    with pytest.raises(ValueError, match="policy: needs"):
        train_offline(disc, expert, (policy[0][:0], policy[1][:0]), 0.4, steps=1, batch=4, norm="mix", seed=0)
