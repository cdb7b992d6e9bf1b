"""sdamp.amp.mirror_loss: the mirror loss without its redundant actor pass equals rsl-rl-lib's
(issue 29: an algorithm-preserving change, so the parity is the oracle)."""

import pytest
import torch
from tensordict import TensorDict

from env_helpers import small_cfg
from sdamp.envs import G1Env

pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def env():
    e = G1Env(small_cfg(2))
    yield e
    e.close()


def _actor(obs, seed):
    from rsl_rl.models import MLPModel

    torch.manual_seed(seed)
    return MLPModel(obs, {"actor": ["policy"]}, "actor", 29, hidden_dims=[64, 32], activation="elu",
                    distribution_cfg={"class_name": "GaussianDistribution", "init_std": 0.5, "std_type": "scalar"})


def test_mirror_loss_and_its_gradient_equal_rsl_rl_lib_s(env):
    """After PPO's stochastic forward on a mini-batch, MirrorLoss gives rsl-rl-lib's Symmetry loss
    and the same gradient on every actor parameter, on a copy of the same actor."""
    from rsl_rl.extensions import Symmetry

    from sdamp.amp.mirror_loss import MirrorLoss

    n = 64
    dim = env.get_observations()["policy"].shape[1]
    gen = torch.Generator().manual_seed(3)
    obs = TensorDict({"policy": torch.randn(n, dim, generator=gen), "critic": torch.randn(n, 5, generator=gen)},
                     batch_size=[n])
    grads, losses = {}, {}
    for name, cls in (("rsl_rl", Symmetry), ("sdamp", MirrorLoss)):
        actor = _actor(obs, seed=7)
        sym = cls(env, "sdamp.envs.mirror:mirror_batch", use_mirror_loss=True, mirror_loss_coeff=1.0)

        class Batch:
            observations = obs

        actor(obs, stochastic_output=True)  # what PPO.update does first on the mini-batch
        loss = sym.compute_loss(actor, Batch(), n)
        actor.zero_grad()
        loss.backward()
        losses[name] = loss.detach()
        grads[name] = [p.grad.clone() if p.grad is not None else torch.zeros_like(p) for p in actor.parameters()]
    assert losses["rsl_rl"] > 0
    torch.testing.assert_close(losses["sdamp"], losses["rsl_rl"], rtol=1e-6, atol=1e-8)
    for a, b in zip(grads["sdamp"], grads["rsl_rl"]):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-8)


def test_mirror_loss_refuses_an_actor_output_of_another_batch(env):
    from sdamp.amp.mirror_loss import MirrorLoss

    dim = env.get_observations()["policy"].shape[1]
    obs = TensorDict({"policy": torch.randn(8, dim)}, batch_size=[8])
    actor = _actor(obs, seed=0)
    actor(obs[:4], stochastic_output=True)
    sym = MirrorLoss(env, "sdamp.envs.mirror:mirror_batch", use_mirror_loss=True, mirror_loss_coeff=1.0)

    class Batch:
        observations = obs

    with pytest.raises(RuntimeError, match="4 rows, not the mini-batch's 8"):
        sym.compute_loss(actor, Batch(), 8)


def _smoke_history(monkeypatch, reference: bool) -> list[dict]:
    from sdamp.amp.glue import build_env, seed_everything
    from sdamp.amp.runner import AmpRunner
    from sdamp.config.train_cfg import smoke, to_rsl_rl_dict

    if reference:
        from rsl_rl.extensions import Symmetry

        monkeypatch.setattr("sdamp.amp.amp_ppo.MirrorLoss", Symmetry)
    cfg = smoke()
    cfg.runner.num_envs, cfg.runner.threads, cfg.runner.seed = 16, 1, 0
    cfg.ppo.mirror_loss_coeff = 1.0
    cfg.env = {**cfg.env, "resets.fallen_cache_fraction": 0.0, "resets.standing_fraction": 0.55}
    seed_everything(0)
    env, iface, _ = build_env(cfg)
    try:
        runner = AmpRunner(env, to_rsl_rl_dict(cfg), iface, printer=lambda s: None)
        runner.learn(3)
    finally:
        env.close()
        monkeypatch.undo()
    return runner.history


def test_fixed_seed_smoke_run_with_the_mirror_loss_learns_what_rsl_rl_lib_s_loss_learns(monkeypatch):
    """Three fixed-seed smoke iterations with the mirror loss on (weight 1): every loss and the
    action noise the same with rsl-rl-lib's Symmetry and with MirrorLoss."""
    ref = _smoke_history(monkeypatch, reference=True)
    got = _smoke_history(monkeypatch, reference=False)
    keys = ("loss/symmetry", "loss/surrogate", "loss/value", "loss/entropy", "action_std", "task_reward",
            "loss/loco/bce", "loss/rec/bce")
    assert all(r["loss/symmetry"] > 0 for r in ref)
    for it, (want, have) in enumerate(zip(ref, got)):
        for k in keys:
            assert have[k] == pytest.approx(want[k], rel=1e-4, abs=1e-6), (it, k)
