"""sdamp.amp.bench_train: its one-line result and its argument errors (no timing is asserted)."""

import re
import subprocess
import sys

import pytest


def _bench(*args):
    return subprocess.run([sys.executable, "-m", "sdamp.amp.bench_train", *args], capture_output=True, text=True,
                          timeout=300)


@pytest.mark.parametrize("item, says", [("ppo.bogus=3", "no field 'ppo.bogus'"), ("nokv", "'nokv' is not KEY=VALUE")])
def test_a_bad_set_exits_2_naming_it(item, says):
    out = _bench("--set", item)
    assert out.returncode == 2 and says in out.stderr


@pytest.mark.smoke
def test_smoke_bench_prints_its_ratio_line_with_a_set_change():
    out = _bench("--preset", "smoke", "--envs", "4", "--threads", "1", "--seconds", "0.5", "--iterations", "1",
                 "--profile", "--set", "ppo.num_learning_epochs=1")
    assert out.returncode == 0, out.stderr
    m = re.search(r"^train_steps_per_s=([\d.]+) collect_steps_per_s=([\d.]+) env_steps_per_s=([\d.]+) ratio=([\d.]+)$",
                  out.stdout, re.M)
    assert m, out.stdout
    train, _, env, ratio = map(float, m.groups())
    assert ratio == pytest.approx(train / env, abs=1e-3)
    assert "PPO update" in out.stdout
