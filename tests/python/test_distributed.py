"""Two learner processes on loopback (gloo): parameters stay identical, nothing hangs, and a rank
that never sees a recovery sample still joins every collective."""

import os
import socket

import torch
import torch.multiprocessing as mp

TIMEOUT_S = 120


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _worker(rank: int, world: int, port: int, out_dir: str) -> None:
    os.environ.update({"MASTER_ADDR": "127.0.0.1", "MASTER_PORT": str(port), "WORLD_SIZE": str(world),
                       "RANK": str(rank), "LOCAL_RANK": str(rank)})
    torch.set_num_threads(1)
    from amp_toy_env import ToyEnv, toy_interface, toy_train_cfg
    from sdamp.amp.runner import AmpRunner

    torch.manual_seed(100 + rank)  # different init on each rank: the broadcast must align them
    env = ToyEnv(8, max_episode_length=5, seed=rank, tilt_scale=1.0 if rank == 0 else 0.0)
    runner = AmpRunner(env, toy_train_cfg(), toy_interface(env), log_dir=os.path.join(out_dir, "run"),
                       printer=lambda s: None)
    runner.learn(3)
    a = runner.alg
    state = {f"actor.{k}": v for k, v in a.actor.state_dict().items()}
    state.update({f"critic.{k}": v for k, v in a.critic.state_dict().items()})
    for d in ("rec", "loco"):
        state.update({f"{d}.{k}": v for k, v in a.disc[d].state_dict().items()})
    state["replay_rec_size"] = torch.tensor(len(a.replay["rec"]))
    state["lr"] = torch.tensor(a.learning_rate)
    torch.save(state, os.path.join(out_dir, f"rank{rank}.pt"))
    torch.distributed.destroy_process_group()


def test_two_processes_stay_synchronized(tmp_path):
    ctx = mp.get_context("spawn")
    port = _free_port()
    procs = [ctx.Process(target=_worker, args=(r, 2, port, str(tmp_path))) for r in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(TIMEOUT_S)
    hung = [p for p in procs if p.is_alive()]
    for p in hung:
        p.kill()
        p.join()
    assert not hung, "a rank hung"
    assert [p.exitcode for p in procs] == [0, 0]
    s0, s1 = (torch.load(tmp_path / f"rank{r}.pt") for r in range(2))
    assert s0["replay_rec_size"] > 0 and s1["replay_rec_size"] == 0
    params = [k for k in s0 if not k.startswith("replay")]
    assert any(k.startswith("rec.") for k in params) and any(k.startswith("loco.") for k in params)
    for k in params:
        assert torch.equal(s0[k], s1[k]), k
    # rank 1 wrote its own sidecar; rank 0 the full checkpoint
    ckpts = sorted(p.name for p in (tmp_path / "run" / "checkpoints").iterdir())
    assert "model_3.pt" in ckpts and "model_3.rank1.pt" in ckpts
