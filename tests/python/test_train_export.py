"""run.py's CLI contract and the export of a run directory into a policy bundle."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from tensordict import TensorDict

ROOT = Path(__file__).resolve().parents[2]
RUN_PY = ROOT / "python" / "train" / "run.py"


def _run(*args, timeout=60):
    return subprocess.run([sys.executable, str(RUN_PY), *args], capture_output=True, text=True, timeout=timeout)


def test_help_lists_every_option():
    out = _run("--help")
    assert out.returncode == 0
    for opt in ("--preset", "--envs", "--max-iterations", "--seed", "--out", "--resume", "--distributed", "--threads",
                "export RUN_DIR"):
        assert opt in out.stdout, opt
    ex = _run("export", "--help")
    assert ex.returncode == 0 and "RUN_DIR" in ex.stdout and "--out" in ex.stdout


@pytest.mark.parametrize("args,needle", [
    (("--envs", "0"), "--envs"),
    (("--max-iterations", "x"), "--max-iterations"),
    (("--preset", "huge"), "--preset"),
    (("--resume", "/nonexistent/run"), "--resume"),
    (("--distributed",), "--distributed"),
    (("export", "/nonexistent/run"), "RUN_DIR"),
])
def test_bad_arguments_exit_2_naming_the_argument(args, needle, capsys, monkeypatch):
    import run

    monkeypatch.delenv("WORLD_SIZE", raising=False)
    try:
        rc = run.main(list(args))
    except SystemExit as e:  # argparse's own errors
        rc = e.code
    err = capsys.readouterr().err
    assert rc == 2, err
    assert needle in err


def _fake_run_dir(tmp_path: Path) -> tuple[Path, torch.nn.Module]:
    from rsl_rl.models import MLPModel

    from sdamp.config.env_cfg import EnvCfg
    from sdamp.config.train_cfg import smoke, to_dict, to_rsl_rl_dict

    cfg = smoke()
    env_cfg = EnvCfg()
    obs_dim = 96 * env_cfg.observations.history_length
    actor_cfg = dict(to_rsl_rl_dict(cfg)["actor"])
    actor_cfg.pop("class_name")
    torch.manual_seed(0)
    actor = MLPModel(TensorDict({"policy": torch.zeros(1, obs_dim)}, batch_size=[1]), {"actor": ["policy"]}, "actor", 29,
                     **actor_cfg)
    actor.train()
    actor.obs_normalizer.update(torch.randn(512, obs_dim) * 3 + 1)  # non-trivial normalizer
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    torch.save({"actor_state_dict": actor.state_dict(), "iter": 7}, run / "checkpoints" / "model_7.pt")
    (run / "train_cfg.json").write_text(json.dumps(to_dict(cfg)))
    (run / "env_cfg.json").write_text(json.dumps(env_cfg.to_dict(), default=str))
    return run, actor.eval()


def test_export_writes_a_valid_bundle_equal_to_torch(tmp_path):
    import onnxruntime as ort

    from sdamp.export.bundle import load_bundle

    run, actor = _fake_run_dir(tmp_path)
    out = _run("export", str(run), "--out", str(tmp_path / "bundle"), timeout=120)
    assert out.returncode == 0, out.stderr
    doc = load_bundle(tmp_path / "bundle")
    assert doc["onnx"]["input_dim"] == 384 and doc["observation"]["dim"] == 384
    assert doc["provenance"]["source"].endswith("model_7.pt")
    sess = ort.InferenceSession(str(tmp_path / "bundle" / "policy.onnx"), providers=["CPUExecutionProvider"])
    x = np.random.default_rng(1).standard_normal((1000, 384)).astype(np.float32) * 2
    got = np.concatenate([sess.run(["actions"], {"obs": x[i:i + 1]})[0] for i in range(1000)])
    with torch.no_grad():
        ref = actor(TensorDict({"policy": torch.from_numpy(x)}, batch_size=[1000])).numpy()
    assert np.max(np.abs(got - ref)) < 1e-5
