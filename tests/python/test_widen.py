"""Warm start across an observation change (``sdamp.amp.widen``): the widened networks compute
what the old ones computed, whatever the new inputs hold; layouts by name match the env's real
observation sizes; dropping an input is refused by name."""
import json
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict

from sdamp.amp.glue import actor_from_checkpoint
from sdamp.amp.widen import LayoutError, column_map, widen_checkpoint
from sdamp.config.env_cfg import EnvCfg
from sdamp.config.train_cfg import from_dict
from sdamp.envs.g1_env import obs_layout

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "policies" / "g1_unified"

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _clock_cfg() -> EnvCfg:
    cfg = EnvCfg()
    cfg.observations.gait_clock = True
    return cfg


def test_layouts_have_the_envs_observation_sizes():
    plain, clock = obs_layout(EnvCfg()), obs_layout(_clock_cfg())
    assert sum(d for _, d in plain["policy"]) == 384 and sum(d for _, d in plain["critic"]) == 105
    assert sum(d for _, d in clock["policy"]) == 392 and sum(d for _, d in clock["critic"]) == 107
    # frame-major: the clock sits at the end of every frame, 98 values apart
    src, dst, width = column_map(plain["policy"], clock["policy"])
    assert width == 392 and len(src) == 384
    assert dst[95].item() == 95 and dst[96].item() == 98 and dst[-1].item() == 3 * 98 + 95
    new_cols = sorted(set(range(392)) - set(dst.tolist()))
    assert new_cols == [96, 97, 194, 195, 292, 293, 390, 391]


def test_dropping_an_input_is_refused_by_name():
    with pytest.raises(LayoutError, match=r"drops \['h0/gait_phase'"):
        column_map(obs_layout(_clock_cfg())["policy"], obs_layout(EnvCfg())["policy"])


@pytest.mark.skipif(not (SHIPPED / "checkpoint.pt").is_file(), reason="no shipped policy checkpoint")
def test_widened_actor_and_critic_compute_what_the_old_ones_did():
    loaded = torch.load(SHIPPED / "checkpoint.pt", weights_only=False, map_location="cpu")
    train_cfg = from_dict(json.loads((SHIPPED / "train_cfg.json").read_text()))
    old_env = EnvCfg()
    for k, v in train_cfg.env.items():  # the shipped recipe's env (without a clock, or with one)
        from sdamp.config.train_cfg import set_dotted
        set_dotted(old_env, k, v, "test")
    if old_env.observations.gait_clock:
        pytest.skip("the shipped policy already has the gait clock")
    old, new = obs_layout(old_env), obs_layout(_clock_cfg())
    wide = widen_checkpoint(loaded, old, new)
    assert wide["slim"] and wide["iter"] == loaded["iter"]
    a_old, a_new = actor_from_checkpoint(loaded, train_cfg), actor_from_checkpoint(wide, train_cfg)
    g = torch.Generator().manual_seed(0)
    x_old = torch.randn(64, 384, generator=g)
    src, dst, _ = column_map(old["policy"], new["policy"])
    x_new = torch.randn(64, 392, generator=g) * 3.0  # any clock values
    x_new[:, dst] = x_old[:, src]
    with torch.no_grad():
        y_old = a_old(TensorDict({"policy": x_old}, batch_size=[64]))
        y_new = a_new(TensorDict({"policy": x_new}, batch_size=[64]))
    assert torch.allclose(y_old, y_new, atol=1e-5), float((y_old - y_new).abs().max())
    w = wide["critic_state_dict"]["mlp.0.weight"]
    assert w.shape[1] == 107 and torch.count_nonzero(w[:, 96:98]) == 0
    norm = wide["actor_state_dict"]
    assert torch.equal(norm["obs_normalizer._mean"][0, [96, 97]], torch.zeros(2))
    assert torch.equal(norm["obs_normalizer._var"][0, [96, 97]], torch.ones(2))
