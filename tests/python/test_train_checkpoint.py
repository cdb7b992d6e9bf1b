"""Checkpoints: round trip of every piece of state, exact resume, atomic files, stop on request."""

from pathlib import Path

import pytest
import torch

from amp_toy_env import ToyEnv, toy_interface, toy_train_cfg
from sdamp.amp.runner import AmpRunner, latest_checkpoint


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _make(run_dir, seed=0):
    torch.manual_seed(seed)
    env = ToyEnv(8, max_episode_length=5, seed=seed)
    return AmpRunner(env, toy_train_cfg(), toy_interface(env), log_dir=run_dir, printer=lambda s: None)


def _all_state(r: AmpRunner) -> dict:
    a = r.alg
    out = {f"actor.{k}": v for k, v in a.actor.state_dict().items()}
    out.update({f"critic.{k}": v for k, v in a.critic.state_dict().items()})
    for d in ("rec", "loco"):
        out.update({f"disc.{d}.{k}": v for k, v in a.disc[d].state_dict().items()})
        rb = a.replay[d].state_dict()
        out.update({f"replay.{d}.{k}": v for k, v in rb.items() if torch.is_tensor(v)})
        out[f"replay.{d}.cursor"] = torch.tensor(rb["cursor"])
    return out


def _assert_same(a: dict, b: dict):
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k


def test_round_trip_restores_models_optimizers_normalizers_replay(tmp_path):
    r = _make(tmp_path / "a")
    r.learn(3)
    ckpt = latest_checkpoint(tmp_path / "a")
    assert ckpt.name == "model_3.pt"
    assert not list((tmp_path / "a" / "checkpoints").glob(".*tmp*"))
    r2 = _make(tmp_path / "b", seed=5)
    r2.load(ckpt)
    _assert_same(_all_state(r), _all_state(r2))
    assert int(r2.alg.disc["loco"].normalizer.count) == int(r.alg.disc["loco"].normalizer.count) > 0
    assert len(r2.alg.replay["loco"]) == len(r.alg.replay["loco"]) > 0
    for d in ("rec", "loco"):
        o1, o2 = r.alg.disc[d].optimizer.state_dict(), r2.alg.disc[d].optimizer.state_dict()
        for k in o1["state"]:
            assert torch.equal(o1["state"][k]["exp_avg"], o2["state"][k]["exp_avg"])
    assert r2.current_learning_iteration == 3
    assert r2.alg.learning_rate == r.alg.learning_rate


def test_resume_continues_exactly(tmp_path):
    straight = _make(tmp_path / "s")
    straight.learn(4)
    first = _make(tmp_path / "r")
    first.learn(2)
    resumed = _make(tmp_path / "r2", seed=9)  # different seed: everything must come from the checkpoint
    resumed.load(latest_checkpoint(tmp_path / "r"))
    resumed.learn(2)
    assert resumed.current_learning_iteration == 4
    _assert_same(_all_state(straight), _all_state(resumed))


def test_resume_drops_progress_records_after_the_checkpoint(tmp_path):
    import json

    r = _make(tmp_path / "p")
    r.learn(3)  # checkpoints at 2 and 3 (save_interval 2, end)
    for name in ("model_3.pt", "slim_3.pt"):  # as if it crashed after iteration 3's record
        (tmp_path / "p" / "checkpoints" / name).unlink()
    r2 = _make(tmp_path / "p")
    r2.load(latest_checkpoint(tmp_path / "p"))
    r2.learn(2)
    its = [json.loads(ln)["iteration"] for ln in (tmp_path / "p" / "progress.jsonl").read_text().splitlines()]
    assert its == [1, 2, 3, 4]


def test_stop_request_saves_a_checkpoint_and_ends(tmp_path):
    r = _make(tmp_path / "x")
    lines = []

    def printer(s):
        lines.append(s)
        r.stop_requested = True  # as the SIGINT/SIGTERM handler of run.py does

    r.printer = printer
    r.learn(50)
    assert r.current_learning_iteration == 1
    assert latest_checkpoint(tmp_path / "x").name == "model_1.pt"
    assert lines[0].startswith("it 1/50 ETA ") and "steps/s" in lines[0] and "rec " in lines[0]
    assert len(lines[0]) <= 120


def test_only_the_newest_checkpoints_are_kept(tmp_path):
    r = _make(tmp_path / "k")
    r.cfg["keep_checkpoints"] = 3
    r.learn(9)  # saves at 2, 4, 6, 8 and at the end (9)
    names = sorted((tmp_path / "k" / "checkpoints").glob("model_*.pt"), key=lambda p: int(p.stem.split("_")[1]))
    assert [p.name for p in names] == ["model_6.pt", "model_8.pt", "model_9.pt"]


class _RunsCode:
    """A pickle payload: unpickling it calls ``open(marker, "w")`` (what a booby-trapped
    checkpoint would do with os.system)."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_checkpoints_load_with_weights_only_so_a_pickle_cannot_run_code(tmp_path):
    """Issue 32, item 5: every checkpoint load is torch.load(weights_only=True); a checkpoint
    carrying code is refused with one line naming the file, and the code never runs."""
    from sdamp.amp.runner import CheckpointError, load_checkpoint

    marker = tmp_path / "ran"
    evil = tmp_path / "evil.pt"
    torch.save({"iter": 1, "payload": _RunsCode(marker)}, evil)
    with pytest.raises(CheckpointError, match=rf"^{evil}: not a readable checkpoint \(") as err:
        load_checkpoint(evil)
    assert "\n" not in str(err.value)
    assert not marker.exists(), "unpickling ran code"
    r = _make(tmp_path / "ok")
    with pytest.raises(CheckpointError):
        r.load(evil)
    assert not marker.exists()
    # A real checkpoint (numpy RNG state included) loads under weights_only.
    r.learn(1)
    assert load_checkpoint(latest_checkpoint(tmp_path / "ok"))["iter"] == 1
    # Every load site of the training and tools code goes through load_checkpoint.
    import pathlib
    root = pathlib.Path(__file__).resolve().parents[2]
    offenders = [str(p.relative_to(root)) for d in ("python/train", "tools") for p in (root / d).rglob("*.py")
                 if "weights_only=False" in p.read_text()]
    assert offenders == [], offenders


def test_a_corrupt_newest_checkpoint_names_the_newest_intact_one_and_resume_can_use_it(tmp_path):
    """Issue 32, item 5: --resume with a truncated newest checkpoint exits 2 with one line that
    names the file and the newest intact checkpoint; --checkpoint resumes from that one."""
    import argparse
    import subprocess
    import sys

    import importlib.util

    from sdamp.amp.runner import CheckpointError, load_checkpoint, newest_intact_checkpoint

    root = Path(__file__).resolve().parents[2]
    spec = importlib.util.spec_from_file_location("run_py", root / "python" / "train" / "run.py")
    run_py = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(run_py)

    run_dir = tmp_path / "run"
    r = _make(run_dir)
    r.learn(4)  # model_2.pt, model_4.pt and their slim twins
    (run_dir / "train_cfg.json").write_text("{}")
    newest = latest_checkpoint(run_dir)
    assert newest.name == "model_4.pt"
    data = newest.read_bytes()
    newest.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match=rf"^{newest}: not a readable checkpoint"):
        load_checkpoint(newest)
    intact = run_dir / "checkpoints" / "slim_4.pt"  # the newest that reads: model_4.pt's slim twin
    assert newest_intact_checkpoint(run_dir) == intact
    intact.unlink()
    intact = run_dir / "checkpoints" / "model_2.pt"
    assert newest_intact_checkpoint(run_dir) == intact

    p = subprocess.run([sys.executable, str(root / "python" / "train" / "run.py"), "--resume", str(run_dir),
                        "--preset", "smoke"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 2, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, p.stderr
    assert str(newest) in lines[0] and "corrupt" in lines[0]
    assert f"--checkpoint {intact}" in lines[0]
    args = argparse.Namespace(resume=run_dir, out=None, checkpoint=intact)
    assert run_py._resume_source(args) == (run_dir, intact)
    r2 = _make(tmp_path / "r2", seed=3)
    r2.load(args.checkpoint)
    assert r2.current_learning_iteration == 2


def test_checkpoint_save_fsyncs_the_file_before_the_rename(tmp_path, monkeypatch):
    """Issue 32, item 5: atomic_torch_save fsyncs the temp file, renames, then fsyncs the folder."""
    import os

    from sdamp.amp import runner as runner_mod

    events = []
    real_fsync, real_replace = os.fsync, os.replace
    monkeypatch.setattr(runner_mod.os, "fsync", lambda fd: (events.append(("fsync", os.path.realpath(f"/proc/self/fd/{fd}"))),
                                                             real_fsync(fd))[1])
    monkeypatch.setattr(runner_mod.os, "replace", lambda a, b: (events.append(("replace", str(b))), real_replace(a, b))[1])
    target = tmp_path / "c" / "model_1.pt"
    runner_mod.atomic_torch_save({"iter": 1, "w": torch.ones(3)}, target)
    kinds = [e[0] for e in events]
    assert kinds == ["fsync", "replace", "fsync"], events
    assert ".model_1.pt.tmp." in events[0][1] and events[2][1] == str(target.parent)
    assert runner_mod.load_checkpoint(target)["iter"] == 1


def test_progress_line_eta_is_this_segments_rate_times_the_iterations_left():
    # A resumed run's record carries eta_s from its own iterations (runner.learn); the line shows it
    # as h:mm:ss. Oracle: 3725 s = 1 h 2 min 5 s.
    from sdamp.amp.runner import AmpRunner

    r = {"iteration": 17503, "steps_per_s": 300.0, "task_reward": 9.0, "style_reward": 0.7,
         "gate_rec_fraction": 0.01, "wall_s": 88000.0, "eta_s": 3725.0}
    line = AmpRunner.format_line(r, 18110)
    assert line.startswith("it 17503/18110 ETA 1:02:05 |"), line
