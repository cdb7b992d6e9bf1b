"""Training results are unchanged by throughput work where the algorithm is unchanged (issue 29):
a fixed-seed smoke run (16 robots, one physics and one torch thread, seed 0, three iterations, no
starts from the machine-generated fallen cache) gives
the losses recorded from the code before that work (commit 12bd132, torch 2.13.0 CPU, rsl-rl-lib
5.5.1), within floating-point tolerance.

To re-record after an intended change of the algorithm: run ``golden_history()`` and paste its
output over ``GOLDEN``, and say in the commit why the numbers moved.
"""

import pytest
import torch

GOLDEN = [
 {
  "task_reward": 0.08886461456616719,
  "style_reward": 0.6982517838478088,
  "loss/value": 73.49810981750488,
  "loss/surrogate": -0.050037589855492115,
  "loss/entropy": 21.063141345977783,
  "loss/loco/bce": 0.6976633667945862,
  "loss/rec/bce": 0.7076928019523621,
  "loss/loco/gp": 0.009444942697882652,
  "loss/rec/gp": 0.009084317367523909,
  "action_std": 0.5004883408546448
 },
 {
  "task_reward": -0.2161567211151123,
  "style_reward": 0.6907655596733093,
  "loss/value": 71.38586235046387,
  "loss/surrogate": -0.05215893406420946,
  "loss/entropy": 21.08309268951416,
  "loss/loco/bce": 0.6937764585018158,
  "loss/rec/bce": 0.7044085562229156,
  "loss/loco/gp": 0.009471328929066658,
  "loss/rec/gp": 0.008953994140028954,
  "action_std": 0.5007147789001465
 },
 {
  "task_reward": -0.6924481391906738,
  "style_reward": 0.7459983229637146,
  "loss/value": 60.417914390563965,
  "loss/surrogate": -0.040977681695949286,
  "loss/entropy": 21.095934867858887,
  "loss/loco/bce": 0.6910584270954132,
  "loss/rec/bce": 0.7025526165962219,
  "loss/loco/gp": 0.00943930959329009,
  "loss/rec/gp": 0.008678087498992682,
  "action_std": 0.5008898973464966
 }
]

KEYS = tuple(GOLDEN[0])


def golden_history(compile_mode: str | None = None) -> list[dict]:
    from sdamp.amp.glue import build_env, seed_everything
    from sdamp.amp.runner import AmpRunner
    from sdamp.config.train_cfg import smoke, to_rsl_rl_dict

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        cfg = smoke()
        cfg.runner.num_envs, cfg.runner.threads, cfg.runner.seed = 16, 1, 0
        cfg.runner.torch_compile_mode = compile_mode
        # No fallen-cache starts: that cache is generated on each machine (motions/data), so its
        # poses are not part of what a fixed seed fixes.
        cfg.env = {**cfg.env, "resets.fallen_cache_fraction": 0.0, "resets.standing_fraction": 0.55}
        seed_everything(0)
        env, iface, _ = build_env(cfg)
        runner = AmpRunner(env, to_rsl_rl_dict(cfg), iface, printer=lambda s: None)
        runner.learn(len(GOLDEN))
        env.close()
    finally:
        torch.set_num_threads(threads)
    return [{k: h[k] for k in KEYS} for h in runner.history]


@pytest.mark.parametrize("compile_mode", [None, "default"])
def test_fixed_seed_smoke_losses_equal_the_recorded_ones(compile_mode):
    """Eager, and with actor and critic compiled by rsl-rl-lib (``runner.torch_compile_mode``):
    the same algorithm, so the same losses within floating-point tolerance."""
    got = golden_history(compile_mode)
    for it, (want, have) in enumerate(zip(GOLDEN, got)):
        for k in KEYS:
            assert have[k] == pytest.approx(want[k], rel=1e-4, abs=1e-6), (it, k)
