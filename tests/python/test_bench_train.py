"""sdamp.amp.bench_train: its one-line result and its argument errors (no timing is asserted)."""

import os
import re
import subprocess
import sys

import pytest


def _bench(*args):
    return subprocess.run([sys.executable, "-m", "sdamp.amp.bench_train", *args], capture_output=True, text=True,
                          timeout=300)


@pytest.mark.parametrize("item, says", [
    ("ppo.bogus=3", "no field 'ppo.bogus'"), ("nokv", "'nokv' is not KEY=VALUE"),
    ("runner.torch_compile_mode=max-autotune", "runner.torch_compile_mode must be one of None, 'default', "
                                                "'max-autotune-no-cudagraphs', got 'max-autotune'"),
])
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
    # the training processes' spin count (sdamp.config.openmp), unless the caller's environment set one
    assert f"GOMP_SPINCOUNT {os.environ.get('GOMP_SPINCOUNT', '10000')}" in out.stdout


@pytest.mark.parametrize("code, env, says", [
    ("from sdamp.config.openmp import set_openmp_env as s; print(s()); import os; print(os.environ['GOMP_SPINCOUNT'])",
     {}, "10000\n10000\n"),
    ("from sdamp.config.openmp import set_openmp_env as s; print(s())", {"GOMP_SPINCOUNT": "500"}, "500\n"),
    ("import torch, os; from sdamp.config.openmp import set_openmp_env as s; print(s()); print('GOMP_SPINCOUNT' in os.environ)",
     {}, "libgomp's default (torch was loaded first)\nFalse\n"),
])
def test_openmp_spin_count_is_set_before_torch_unless_the_caller_chose_one(code, env, says):
    base = {k: v for k, v in os.environ.items() if k != "GOMP_SPINCOUNT"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env={**base, **env}, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout == says


def _bench_mirror(*args):
    return subprocess.run([sys.executable, "-m", "sdamp.amp.bench_mirror", *args], capture_output=True, text=True,
                          timeout=300)


def test_bench_mirror_refuses_a_preset_without_the_mirror_loss():
    out = _bench_mirror("--preset", "smoke")
    assert out.returncode == 2 and "ppo.mirror_loss_coeff 0.0" in out.stderr and "--preset paper" in out.stderr
    out = _bench_mirror("--reps", "1")
    assert out.returncode == 2 and "--reps >= 2" in out.stderr


@pytest.mark.smoke
def test_bench_mirror_prints_both_update_times_and_their_ratio():
    out = _bench_mirror("--preset", "paper", "--envs", "4", "--threads", "1", "--reps", "2")
    assert out.returncode == 0, out.stderr
    m = re.search(r"^symmetry_s=([\d.]+) mirror_loss_s=([\d.]+) ratio=([\d.]+)$", out.stdout, re.M)
    assert m, out.stdout
    a, b, ratio = map(float, m.groups())
    assert ratio == pytest.approx(b / a, abs=0.02)  # from the printed (rounded) times


def _bench_compile(*args):
    return subprocess.run([sys.executable, "-m", "sdamp.amp.bench_compile", *args], capture_output=True, text=True,
                          timeout=300)


def test_bench_compile_refuses_bad_arguments():
    out = _bench_compile("--reps", "1")
    assert out.returncode == 2 and "--reps >= 2" in out.stderr
    out = _bench_compile("--mode", "max-autotune")  # a CUDA-graph mode, which rsl-rl-lib refuses
    assert out.returncode == 2 and "--mode" in out.stderr


@pytest.mark.smoke
def test_bench_compile_prints_both_phases_eager_and_compiled_and_their_ratios():
    out = _bench_compile("--preset", "smoke", "--envs", "4", "--threads", "1", "--reps", "2")
    assert out.returncode == 0, out.stderr
    med = {(ph, v): float(t) for ph, v, t in re.findall(r"^  (act|update)\s+(eager|compiled)\s+median ([\d.]+) s", out.stdout, re.M)}
    assert len(med) == 4, out.stdout
    m = re.search(r"^act_ratio=([\d.]+) update_ratio=([\d.]+)$", out.stdout, re.M)
    assert m, out.stdout
    for ph, ratio in zip(("act", "update"), map(float, m.groups())):
        assert ratio == pytest.approx(med[ph, "compiled"] / med[ph, "eager"], rel=2e-3)  # from the printed times
