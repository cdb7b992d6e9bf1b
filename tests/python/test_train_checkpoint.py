"""Checkpoints: round trip of every piece of state, exact resume, atomic files, stop on request."""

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
    assert lines[0].startswith("it 1/50 |") and "steps/s" in lines[0] and "rec " in lines[0]


def test_only_the_newest_checkpoints_are_kept(tmp_path):
    r = _make(tmp_path / "k")
    r.cfg["keep_checkpoints"] = 3
    r.learn(9)  # saves at 2, 4, 6, 8 and at the end (9)
    names = sorted((tmp_path / "k" / "checkpoints").glob("model_*.pt"), key=lambda p: int(p.stem.split("_")[1]))
    assert [p.name for p in names] == ["model_6.pt", "model_8.pt", "model_9.pt"]
