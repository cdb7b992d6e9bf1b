"""tools/demo.py: the evaluation's own trial, bad flags refused with status 2 naming them."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

import demo

ROOT = Path(__file__).resolve().parents[2]


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "tools" / "demo.py"), *args], capture_output=True, text=True,
                          timeout=120, cwd=ROOT)


def test_bad_size_and_a_training_seed_exit_2_naming_the_flag():
    r = run("--width", "10")
    assert r.returncode == 2 and "--width" in r.stderr, r.stderr
    r = run("--seed", "5")
    assert r.returncode == 2 and "--seed" in r.stderr, r.stderr


def test_the_demo_trial_is_the_evaluations_sequence_trial():
    from sdamp.eval import suites
    from sdamp.eval.posebank import make_bank

    bundle = json.loads((demo.SHIPPED / "bundle.json").read_text())
    s = demo.evaluation_sequence(2_000_000, "supine", bundle)
    # The full bank of evaluate.py, as drawn there (every family), gives the same trial.
    cfg = suites.SUITES["full"]
    bank = make_bank(2_000_000, cfg.sequence_trials, families=("flat_prone", "flat_supine", "drop"))
    ref = next(x for x in suites.build_suite("full", 2_000_000, bundle["commands"]["normal"], bundle["commands"]["fast"],
                                             bank=bank) if x.name == "sequence_supine_00")
    assert s.start == "bank" and s.pose.family == "flat_supine"
    assert s.seed == ref.seed and s.settle_pushes == ref.settle_pushes and s.commands == ref.commands
    np.testing.assert_array_equal(s.pose.joint_pos, ref.pose.joint_pos)


def test_fall_times_are_every_fall_after_having_been_up():
    t = np.arange(8) * 0.5
    fallen = np.array([1, 1, 0, 0, 1, 0, 1, 1], dtype=bool)  # lying, up, down, up, down
    assert demo.fall_times(t, fallen) == [2.0, 3.0]
    assert demo.fall_times(t, np.ones(8, dtype=bool)) == []
