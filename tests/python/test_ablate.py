"""tools/ablate.py: the arms' run.py command lines and its argument errors (the training itself is
run.py's, tested elsewhere)."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parents[2]
TOOL = ROOT / "tools" / "ablate.py"
sys.path.insert(0, str(TOOL.parent))
_spec = importlib.util.spec_from_file_location("ablate", TOOL)
ablate = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ablate)


def _sets(cmd: list[str]) -> list[str]:
    return [cmd[i + 1] for i, a in enumerate(cmd) if a == "--set"]


def _flag(cmd: list[str], name: str) -> str:
    return cmd[cmd.index(name) + 1]


def test_arms_from_one_start_resume_it_with_fresh_discriminators_and_one_change_each(tmp_path):
    start = tmp_path / "student"
    start.mkdir()
    torch.save({"iter": 120, "total_steps": 5}, start / "checkpoint.pt")
    (start / "train_cfg.json").write_text("{}")
    args = ablate.parse_args(["--out", str(tmp_path / "abl"), "--start", str(start), "--iterations", "916",
                              "--seed", "4", "--set", "amp.disc.gp_weight=40"])
    assert args.start_iteration == 120 and args.arm_list == ["gated66", "global", "gated37", "loco_no_vhat"]
    for arm, own in (("gated66", []), ("global", ['amp.discriminators="global"']),
                     ("gated37", [f"amp.gate_threshold={ablate.GATE_37!r}"]), ("loco_no_vhat", ["amp.loco_condition=false"])):
        cmd = ablate.train_command(arm, args)
        assert _flag(cmd, "--resume") == str(start) and _flag(cmd, "--out") == str(tmp_path / "abl" / arm)
        assert "--reset-discriminators" in cmd and "--preset" not in cmd
        assert _flag(cmd, "--max-iterations") == "1036" and _flag(cmd, "--seed") == "4"  # 120 + 916
        assert _sets(cmd) == ["amp.disc.gp_weight=40", *own]
    # An arm that has checkpoints of its own resumes itself, with the recipe it saved.
    (tmp_path / "abl" / "global" / "checkpoints").mkdir(parents=True)
    cmd = ablate.train_command("global", args)
    assert _flag(cmd, "--resume") == str(tmp_path / "abl" / "global") and not _sets(cmd) and "--out" not in cmd


def test_arms_from_scratch_take_the_preset(tmp_path):
    args = ablate.parse_args(["--out", str(tmp_path), "--preset", "paper", "--arms", "loco_no_vhat", "--iterations", "7"])
    cmd = ablate.train_command("loco_no_vhat", args)
    assert _flag(cmd, "--preset") == "paper" and _flag(cmd, "--max-iterations") == "7" and "--resume" not in cmd
    assert _sets(cmd) == ["amp.loco_condition=false"]


@pytest.mark.parametrize("extra, message", [
    (["--arms", "gated66,nope"], "unknown arm(s) ['nope']"),
    (["--set", "no_equals"], "--set: 'no_equals' is not KEY=VALUE"),
    (["--start", "/nonexistent/folder"], "--start: /nonexistent/folder is not a policy folder (checkpoint.pt + train_cfg.json)"),
    (["--start", "tests"], "--start: tests is not a policy folder"),
    (["--iterations", "0"], "--iterations: 0 must be >= 1"),
])
def test_bad_arguments_exit_2_naming_them(extra, message, tmp_path):
    out = subprocess.run([sys.executable, str(TOOL), "--out", str(tmp_path), *extra],
                         capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert out.returncode == 2 and message in out.stderr, out.stderr


def test_a_run_directory_as_start_is_refused_with_the_way_to_make_a_policy_folder(tmp_path):
    """run.py resumes a run only into itself, so the arms need a policy folder to start from."""
    (tmp_path / "run" / "checkpoints").mkdir(parents=True)
    out = subprocess.run([sys.executable, str(TOOL), "--out", str(tmp_path / "abl"), "--start", str(tmp_path / "run")],
                         capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert out.returncode == 2 and "is a run directory" in out.stderr and "tools/ship_policy.py" in out.stderr, out.stderr
