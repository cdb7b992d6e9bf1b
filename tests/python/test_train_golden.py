"""Training results are unchanged by throughput work where the algorithm is unchanged (issue 29):
a fixed-seed smoke run (16 robots, one physics and one torch thread, seed 0, three iterations) gives
the losses recorded from the code before that work (commit 12bd132, torch 2.13.0 CPU, rsl-rl-lib
5.5.1), within floating-point tolerance.

To re-record after an intended change of the algorithm: run ``golden_history()`` and paste its
output over ``GOLDEN``, and say in the commit why the numbers moved.
"""

import pytest
import torch

GOLDEN = [
 {
  "task_reward": 0.021451376378536224,
  "style_reward": 0.7230939865112305,
  "loss/value": 29.518993377685547,
  "loss/surrogate": -0.06557138450443745,
  "loss/entropy": 21.05152988433838,
  "loss/loco/bce": 0.6948684453964233,
  "loss/rec/bce": 0.7075839042663574,
  "loss/loco/gp": 0.009581324644386768,
  "loss/rec/gp": 0.008942687883973122,
  "action_std": 0.5002555251121521
 },
 {
  "task_reward": -0.46056238810221356,
  "style_reward": 0.7192001342773438,
  "loss/value": 32.307443141937256,
  "loss/surrogate": -0.04777738044504076,
  "loss/entropy": 21.07046604156494,
  "loss/loco/bce": 0.6916303038597107,
  "loss/rec/bce": 0.704306960105896,
  "loss/loco/gp": 0.009452584199607372,
  "loss/rec/gp": 0.008794568944722414,
  "action_std": 0.50046306848526
 },
 {
  "task_reward": -0.8001159032185873,
  "style_reward": 0.7753613591194153,
  "loss/value": 51.95232391357422,
  "loss/surrogate": -0.03883007890544832,
  "loss/entropy": 21.078638553619385,
  "loss/loco/bce": 0.6890405416488647,
  "loss/rec/bce": 0.7005927264690399,
  "loss/loco/gp": 0.009563556406646967,
  "loss/rec/gp": 0.00847385823726654,
  "action_std": 0.5006062984466553
 }
]

KEYS = tuple(GOLDEN[0])


def golden_history() -> list[dict]:
    from sdamp.amp.glue import build_env, seed_everything
    from sdamp.amp.runner import AmpRunner
    from sdamp.config.train_cfg import smoke, to_rsl_rl_dict

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        cfg = smoke()
        cfg.runner.num_envs, cfg.runner.threads, cfg.runner.seed = 16, 1, 0
        seed_everything(0)
        env, iface, _ = build_env(cfg)
        runner = AmpRunner(env, to_rsl_rl_dict(cfg), iface, printer=lambda s: None)
        runner.learn(len(GOLDEN))
        env.close()
    finally:
        torch.set_num_threads(threads)
    return [{k: h[k] for k in KEYS} for h in runner.history]


def test_fixed_seed_smoke_losses_equal_the_recorded_ones():
    got = golden_history()
    for it, (want, have) in enumerate(zip(GOLDEN, got)):
        for k in KEYS:
            assert have[k] == pytest.approx(want[k], rel=1e-4, abs=1e-6), (it, k)
