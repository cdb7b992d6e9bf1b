"""The CI training run: ``run.py --preset smoke`` end to end on the real env (marked ``smoke``).

Deselect with ``-m "not smoke"``; the wall time of each run is printed (``-s``) for the report.
"""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
RUN_PY = ROOT / "python" / "train" / "run.py"
SMOKE_LIMIT_S = 180

pytestmark = pytest.mark.smoke


def _run(*args, timeout=SMOKE_LIMIT_S):
    t0 = time.time()
    out = subprocess.run([sys.executable, str(RUN_PY), *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT)
    return out, time.time() - t0


def _progress(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "progress.jsonl").read_text().splitlines()]


def test_smoke_preset_trains_checkpoints_exports_and_resumes(tmp_path):
    from sdamp.export.bundle import load_bundle

    run = tmp_path / "smoke"
    out, wall = _run("--preset", "smoke", "--out", str(run))
    print(f"\nsmoke run wall time: {wall:.1f} s")
    assert out.returncode == 0, out.stderr[-3000:]
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("it ")]
    assert len(lines) == 20 and lines[-1].startswith("it 20/20 ETA 0:00:00 |")
    for key in ("ETA ", "steps/s", "task", "style", "D loco ", " rec ", "rec ", "trk "):
        assert key in lines[0], key
    assert all(len(ln) <= 120 for ln in lines), max(lines, key=len)
    assert not (run / "run.lock").exists(), "a clean exit leaves no run.lock"
    ckpts = sorted(p.name for p in (run / "checkpoints").iterdir())
    assert ckpts == ["model_10.pt", "model_20.pt", "slim_10.pt", "slim_20.pt"]
    assert list(run.glob("events.out.tfevents.*"))
    doc = load_bundle(run / "bundle")
    assert doc["observation"]["dim"] == 384 and doc["onnx"]["output_dim"] == 29
    assert doc["name"] == "smoke"   # an exported candidate is named after its run
    info = json.loads((run / "env_bundle_info.json").read_text())  # the live env facts the bundle is made of
    assert doc["joints"]["kp"] == info["joints"]["kp"] and doc["commands"]["fast"] == info["commands"]["fast"]
    progress = _progress(run)
    assert [r["iteration"] for r in progress] == list(range(1, 21))
    assert all(0.0 <= r["gate_rec_fraction"] <= 1.0 for r in progress)

    out, wall = _run("--resume", str(run), "--max-iterations", "22", "--no-export")
    print(f"resume (2 iterations) wall time: {wall:.1f} s")
    assert out.returncode == 0, out.stderr[-3000:]
    assert "resumed" in out.stdout and "it 22/22 ETA" in out.stdout
    progress = _progress(run)
    assert [r["iteration"] for r in progress][-2:] == [21, 22]
    assert progress[-1]["total_steps"] == 22 * 32 * 24


def test_sigterm_saves_a_checkpoint_before_exit(tmp_path):
    run = tmp_path / "term"
    proc = subprocess.Popen([sys.executable, str(RUN_PY), "--preset", "smoke", "--max-iterations", "1000", "--out", str(run)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        deadline = time.time() + SMOKE_LIMIT_S
        while time.time() < deadline:
            line = proc.stdout.readline()
            if line.startswith("it 2/"):
                break
        proc.send_signal(signal.SIGTERM)
        rc = proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert rc == 128 + signal.SIGTERM
    ckpts = sorted(int(p.stem.split("_")[1]) for p in (run / "checkpoints").glob("model_*.pt"))
    assert ckpts and ckpts[-1] >= 2
    assert not list((run / "checkpoints").glob(".*tmp*"))


def test_torchrun_two_processes_on_the_real_env(tmp_path):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    run = tmp_path / "dist"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nnodes", "1", "--nproc_per_node", "2",
           "--master_addr", "127.0.0.1", "--master_port", str(port), str(RUN_PY), "--distributed", "--preset", "smoke",
           "--envs", "8", "--max-iterations", "2", "--threads", "1", "--out", str(run), "--no-export"]
    t0 = time.time()
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=SMOKE_LIMIT_S, cwd=ROOT)
    print(f"\ntorchrun 2 x 8 robots, 2 iterations: {time.time() - t0:.1f} s")
    assert out.returncode == 0, out.stderr[-3000:]
    assert "8 robots x 2 processes" in out.stdout and "it 2/2 ETA" in out.stdout
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == ["model_2.pt", "model_2.rank1.pt", "slim_2.pt"]


def test_an_earlier_checkpoint_exports_and_ships_with_the_recipe_it_was_trained_with(tmp_path):
    """A --set after a checkpoint (here the gait clock's period 0.8 -> 0.7 s) rewrites the run
    dir's recipe; exporting or shipping the earlier checkpoint still gives the bundle and recipe it
    was trained with (the copy it carries). A checkpoint without that copy (saved before
    checkpoints carried one) is refused, naming the change, rather than exported with the later
    clock."""
    import torch

    from sdamp.export.bundle import load_bundle

    def period(bundle_dir):
        (term,) = [t for t in load_bundle(bundle_dir)["observation"]["terms"] if t["name"] == "gait_phase"]
        return term["period_s"]

    run = tmp_path / "run"
    out, _ = _run("--preset", "smoke", "--out", str(run), "--max-iterations", "2", "--save-interval", "1",
                  "--no-export", "--set", "env.observations.gait_clock=true")
    assert out.returncode == 0, out.stderr[-3000:]
    out, _ = _run("--resume", str(run), "--max-iterations", "3", "--no-export",
                  "--set", "env.observations.gait_period_s=0.7")
    assert out.returncode == 0, out.stderr[-3000:]
    early = run / "checkpoints" / "model_2.pt"
    for args, want in (((), 0.7), (("--checkpoint", str(early)), 0.8)):
        dst = tmp_path / f"bundle_{want}"
        out, _ = _run("export", str(run), "--out", str(dst), *args)
        assert out.returncode == 0, out.stderr[-3000:]
        assert period(dst) == want
    folder = tmp_path / "shipped"
    ship = subprocess.run([sys.executable, str(ROOT / "tools" / "ship_policy.py"), str(run), "--out", str(folder),
                           "--checkpoint", str(early)], capture_output=True, text=True, timeout=SMOKE_LIMIT_S, cwd=ROOT)
    assert ship.returncode == 0, ship.stderr[-3000:]
    assert period(folder) == 0.8
    assert json.loads((folder / "env_cfg.json").read_text())["observations"]["gait_period_s"] == 0.8
    assert "gait_period_s" not in json.loads((folder / "train_cfg.json").read_text())["env"]
    assert (folder / "config_changes.jsonl").read_text() == ""  # the change came after it

    old = torch.load(early, map_location="cpu", weights_only=False)
    del old["recipe"]
    torch.save(old, tmp_path / "old.pt")
    out, _ = _run("export", str(run), "--out", str(tmp_path / "refused"), "--checkpoint", str(tmp_path / "old.pt"))
    assert out.returncode == 2 and not (tmp_path / "refused").exists(), out.stderr[-2000:]
    assert "iteration 2 carries no recipe" in out.stderr and 'from model_2.pt: {"env.observations.gait_period_s": 0.7}' in out.stderr
    ship = subprocess.run([sys.executable, str(ROOT / "tools" / "ship_policy.py"), str(run), "--out", str(tmp_path / "f2"),
                           "--checkpoint", str(tmp_path / "old.pt")], capture_output=True, text=True, timeout=SMOKE_LIMIT_S, cwd=ROOT)
    assert ship.returncode == 2 and "carries no recipe" in ship.stderr and not (tmp_path / "f2").exists()


def test_a_shipped_policy_folder_resumes_into_a_new_run_with_its_recipe_and_history(tmp_path):
    """run -> tools/ship_policy.py -> run.py --resume FOLDER --out NEW --set ...: the slim
    checkpoint's weights, the recipe (train_cfg.json with its env overrides) and the progress
    history carry over, and the --set change is recorded."""
    import lzma

    import torch

    run = tmp_path / "a"
    out, _ = _run("--preset", "smoke", "--out", str(run), "--max-iterations", "3", "--no-export",
                  "--set", "env.terminations.long_down_s=2.5")
    assert out.returncode == 0, out.stderr[-3000:]
    folder = tmp_path / "shipped"
    ship = subprocess.run([sys.executable, str(ROOT / "tools" / "ship_policy.py"), str(run), "--out", str(folder)],
                          capture_output=True, text=True, timeout=SMOKE_LIMIT_S, cwd=ROOT)
    assert ship.returncode == 0, ship.stderr[-3000:]
    for name in ("policy.onnx", "bundle.json", "checkpoint.pt", "train_cfg.json", "progress.jsonl.xz",
                 "learning_curves.png", "training_segments.md"):
        assert (folder / name).is_file(), name
    assert len(lzma.decompress((folder / "progress.jsonl.xz").read_bytes()).decode().splitlines()) == 3

    new = tmp_path / "b"
    out, _ = _run("--resume", str(folder), "--out", str(new), "--max-iterations", "5", "--no-export",
                  "--set", "amp.disc.gp_weight=20", "--set", "ppo.schedule=fixed", "--set", "ppo.learning_rate=0.002",
                  "--set", "policy.init_noise_std=0.3")
    assert out.returncode == 0, out.stderr[-3000:]
    assert "slim checkpoint" in out.stdout and "it 5/5 ETA" in out.stdout
    assert "env overrides in effect (1): terminations.long_down_s=2.5\n" in out.stdout  # kept from the recipe
    assert [r["iteration"] for r in _progress(new)] == [1, 2, 3, 4, 5]
    assert [r["learning_rate"] for r in _progress(new)][3:] == [0.002, 0.002]  # a --set rate wins over the checkpoint's
    stds = [r["action_std"] for r in _progress(new)]   # so does a --set action std (a learned parameter)
    assert abs(stds[2] - 0.3) > 0.1 and abs(stds[3] - 0.3) < 0.02, stds
    cfg = json.loads((new / "train_cfg.json").read_text())
    assert cfg["env"] == {"terminations.long_down_s": 2.5} and cfg["amp"]["disc"]["gp_weight"] == 20
    assert json.loads((new / "env_cfg.json").read_text())["terminations"]["long_down_s"] == 2.5
    change = json.loads((new / "config_changes.jsonl").read_text().splitlines()[-1])
    assert change["from_checkpoint"] == "slim_3.pt" and change["set"]["amp.disc.gp_weight"] == 20
    first = torch.load(folder / "checkpoint.pt", weights_only=False)
    assert first["iter"] == 3 and torch.load(new / "checkpoints" / "slim_5.pt", weights_only=False)["iter"] == 5

    # An observation change (the gait clock) warm-starts from the folder: the copied checkpoint is
    # widened (new inputs zero-weighted) and training goes on with 392 policy inputs.
    clock = tmp_path / "c"
    out, _ = _run("--resume", str(folder), "--out", str(clock), "--max-iterations", "4", "--no-export",
                  "--set", "env.observations.gait_clock=true", "--set", "env.rewards.weights.gait_contact=0.5")
    assert out.returncode == 0, out.stderr[-3000:]
    assert "widened to 392 policy inputs (new, zero-weighted: h0/gait_phase, h1/gait_phase" in out.stdout
    assert ("env overrides in effect (3): terminations.long_down_s=2.5, observations.gait_clock=true (new), "
            "rewards.weights.gait_contact=0.5 (new)\n") in out.stdout
    w = torch.load(clock / "checkpoints" / "slim_4.pt", weights_only=False)["actor_state_dict"]["mlp.0.weight"]
    assert w.shape[1] == 392
    assert json.loads((clock / "env_bundle_info.json").read_text())["observation"]["terms"][-1]["period_s"] == 0.8
    # the mirror loss (sdamp.envs.mirror) goes on in place; rsl-rl logs it, and a bad weight is named
    out, _ = _run("--resume", str(clock), "--max-iterations", "6", "--no-export", "--set", "ppo.mirror_loss_coeff=1.0")
    assert out.returncode == 0, out.stderr[-3000:]
    sym = [r.get("loss/symmetry") for r in _progress(clock)]
    assert sym[:4] == [None] * 4 and all(v is not None and 0.0 < v < 100.0 for v in sym[4:]), sym
    out, _ = _run("--resume", str(clock), "--max-iterations", "7", "--no-export", "--set", "ppo.mirror_loss_coeff=-1")
    assert out.returncode != 0 and "ppo.mirror_loss_coeff must be a finite number >= 0, got -1" in out.stderr, out.stderr[-2000:]
    # widening needs a fresh run dir: an in-place resume that changes the observation is refused
    # before the run dir's recipe is touched
    recipe = (new / "train_cfg.json").read_text()
    out, _ = _run("--resume", str(new), "--max-iterations", "6", "--no-export", "--set", "env.observations.gait_clock=true",
                  "--set", "env.rewards.weights.gait_contact=0.5")
    assert out.returncode == 2 and "needs a fresh run dir" in out.stderr, out.stderr[-2000:]
    assert (new / "train_cfg.json").read_text() == recipe


def test_without_a_preset_the_smoke_run_starts_with_a_notice_and_a_clean_exit_removes_run_lock(tmp_path):
    run = tmp_path / "nopreset"
    out, _ = _run("--out", str(run), "--max-iterations", "1", "--no-export")
    assert out.returncode == 0, out.stderr[-3000:]
    assert "no --preset given: training the smoke preset" in out.stdout
    assert "preset smoke" in out.stdout
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("it ")]
    assert len(lines) == 1 and lines[0].startswith("it 1/1 ETA 0:00:00 |") and len(lines[0]) <= 120, lines
    assert not (run / "run.lock").exists()
