"""DAgger distillation of the clock-trained policy into the paper preset's student
(``sdamp.amp.distill``, tools/distill.py): the student's columns are the paper layout by name, the
narrowed critic is the teacher's with the clock at its normalizer mean, two DAgger rounds lower the
action MSE on a fixed batch, and the written folder resumes under run.py."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from rsl_rl.models import MLPModel
from tensordict import TensorDict

from sdamp.amp.distill import (CLOCK_TERM, DISTILL_FILE, DistillCfg, Distiller, clock_free_layout, load_teacher,
                               narrowed_critic, recipe_files, student_columns, student_env_cfg, write_student_folder)
from sdamp.amp.widen import LayoutError, narrow_columns, narrow_model
from sdamp.config.env_cfg import EnvCfg
from sdamp.config.train_cfg import paper, to_dict
from sdamp.envs.g1_env import obs_layout

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "policies" / "g1_unified"
needs_shipped = pytest.mark.skipif(not (SHIPPED / "checkpoint.pt").is_file(), reason="no shipped policy checkpoint")

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _clock_cfg() -> EnvCfg:
    cfg = EnvCfg()
    cfg.observations.gait_clock = True
    return cfg


def test_student_columns_are_the_paper_layout_by_name():
    teacher, student = _clock_cfg(), student_env_cfg(paper())
    cols = student_columns(teacher, student)
    t, s = obs_layout(teacher)["policy"], obs_layout(student)["policy"]
    assert clock_free_layout(t) == s and sum(d for _, d in s) == 384 and len(cols) == 384
    # frame-major, 98 per frame: the clock is the last 2 of every frame and is left out
    assert sorted(set(range(392)) - set(cols.tolist())) == [96, 97, 194, 195, 292, 293, 390, 391]
    assert cols.tolist() == [f * 98 + i for f in range(4) for i in range(96)]
    # column by column, the teacher's segment name at each student column is the student's
    names_t = [n for n, d in t for _ in range(d)]
    names_s = [n for n, d in s for _ in range(d)]
    assert [names_t[c] for c in cols.tolist()] == names_s
    assert all(CLOCK_TERM not in n for n in names_s)
    critic = student_columns(teacher, student, "critic")
    assert len(critic) == 105 and sorted(set(range(107)) - set(critic.tolist())) == [96, 97]


def test_a_student_layout_that_is_not_the_teachers_without_the_clock_is_refused():
    with pytest.raises(ValueError, match="without its gait_phase segments"):
        student_columns(_clock_cfg(), _clock_cfg())
    with pytest.raises(LayoutError, match="lacks"):
        narrow_columns(obs_layout(EnvCfg())["policy"], obs_layout(_clock_cfg())["policy"])


def _mlp(width: int, sd: dict) -> MLPModel:
    m = MLPModel(TensorDict({"critic": torch.zeros(1, width)}, batch_size=[1]), {"critic": ["critic"]}, "critic", 1,
                 hidden_dims=[512, 256, 128], activation="elu", obs_normalization=True)
    m.load_state_dict(sd)
    return m.eval()


@needs_shipped
def test_narrowed_critic_is_the_teachers_with_the_clock_at_its_normalizer_mean():
    teacher = load_teacher(SHIPPED)
    old, new = obs_layout(teacher.env_cfg)["critic"], obs_layout(student_env_cfg(paper()))["critic"]
    sd = teacher.loaded["critic_state_dict"]
    narrowed = narrow_model(sd, old, new, "critic_state_dict")
    keep = narrow_columns(old, new)
    clock = sorted(set(range(107)) - set(keep.tolist()))
    assert clock == [96, 97]
    g = torch.Generator().manual_seed(0)
    mean, std = sd["obs_normalizer._mean"][0], sd["obs_normalizer._std"][0]
    x = mean + std * torch.randn(256, 107, generator=g)
    x[:, clock] = mean[clock]
    full, small = _mlp(107, sd), _mlp(105, narrowed)
    with torch.no_grad():
        v_full = full(TensorDict({"critic": x}, batch_size=[256]))
        v_small = small(TensorDict({"critic": x[:, keep]}, batch_size=[256]))
        x_off = x.clone()
        x_off[:, clock] += 3.0 * std[clock]  # the clock away from its mean: the teacher's value moves
        v_off = full(TensorDict({"critic": x_off}, batch_size=[256]))
    assert torch.allclose(v_full, v_small, rtol=1e-5, atol=1e-4), float((v_full - v_small).abs().max())
    assert float((v_off - v_full).abs().max()) > 1e-2
    # what the folder stores: the same network, its output on the student's task reward scale
    ratio = paper().amp.task_reward_scale / teacher.train_cfg.amp.task_reward_scale
    with torch.no_grad():
        v_scaled = _mlp(105, narrowed_critic(teacher, paper()))(TensorDict({"critic": x[:, keep]}, batch_size=[256]))
    assert torch.allclose(v_scaled, ratio * v_small, rtol=1e-5, atol=1e-5)


@pytest.fixture(scope="module")
def distilled(tmp_path_factory):
    """(distiller, fixed batch, MSE before, progress lines, folder): 2 DAgger rounds on 4 robots."""
    if not (SHIPPED / "checkpoint.pt").is_file():
        pytest.skip("no shipped policy checkpoint")
    torch.set_num_threads(1)
    teacher = load_teacher(SHIPPED)
    cfg = DistillCfg(total_steps=2 * 4 * 25, num_envs=4, round_steps=25, batch_size=256, epochs_per_round=40.0,
                     dataset_size=1000, seed=3)
    d = Distiller(teacher, cfg)
    with torch.no_grad():  # a fixed batch: 30 teacher steps the dataset never sees
        batch = []
        for _ in range(30):
            batch.append(d.obs["policy"])
            d.obs, *_ = d.env.step(teacher.actor(TensorDict({"policy": d.obs["policy"]}, batch_size=[4])))
        batch = torch.cat(batch)
    before = d.mse(batch)
    lines: list[str] = []
    d.run(printer=lines.append)
    folder = write_student_folder(tmp_path_factory.mktemp("student") / "g1_student", d, recipe_files(d.student_cfg))
    d.env.close()
    return d, batch, before, lines, folder


def test_two_dagger_rounds_lower_the_action_mse_on_a_fixed_batch(distilled):
    d, batch, before, lines, _ = distilled
    after = d.mse(batch)
    assert after < 0.7 * before, (before, after)
    assert [r["round"] for r in d.history] == [0, 1] and d.env_steps == 200
    assert d.history[0]["student_share"] == 0.0 and 0.0 < d.history[1]["student_share"] < 1.0
    assert len(lines) == 2 and lines[0].startswith("round 1/2 | steps 100/200 | mse fresh ")
    assert "student 0%" in lines[0] and "ETA" in lines[1]
    # the action std stays the teacher's
    assert torch.equal(d.student.distribution.std_param, d.teacher.loaded["actor_state_dict"]["distribution.std_param"])


def test_aligned_labels_pick_the_clock_offset_whose_teacher_action_the_student_takes(distilled):
    d, batch, _, _, _ = distilled
    n, step = batch.shape[0], 2 * torch.pi / 32
    shifted = batch.clone()
    s, c = batch[:, d.clock_sin], batch[:, d.clock_cos]
    r, ph = torch.hypot(s, c), torch.atan2(s, c)
    shifted[:, d.clock_sin], shifted[:, d.clock_cos] = r * torch.sin(ph + step), r * torch.cos(ph + step)
    with torch.no_grad():
        target = d.teacher.actor(TensorDict({"policy": shifted}, batch_size=[n]))
        plain = d.teacher.actor(TensorDict({"policy": batch}, batch_size=[n]))
    d.clock_offset = torch.zeros(n)
    label = d.aligned_teacher(batch, target)
    assert torch.allclose(label, target, atol=1e-5) and torch.allclose(d.clock_offset, torch.full((n,), step))
    d.clock_offset = torch.zeros(n)
    assert torch.allclose(d.aligned_teacher(batch, plain), plain, atol=1e-5)  # in step with the env clock: offset 0
    assert torch.count_nonzero(d.clock_offset) == 0
    assert d.cfg.clock_labels == "aligned" and d.clock_sin.tolist() == [96, 194, 292, 390]


def test_the_folder_holds_the_paper_recipe_and_the_record(distilled):
    d, _, _, _, folder = distilled
    assert json.loads((folder / "train_cfg.json").read_text()) == json.loads(json.dumps(to_dict(paper())))
    env_cfg = json.loads((folder / "env_cfg.json").read_text())
    assert env_cfg["observations"]["gait_clock"] is False and env_cfg["sim"]["num_envs"] == paper().runner.num_envs
    assert json.loads((folder / "env_bundle_info.json").read_text())["observation"]["dim"] == 384
    rec = json.loads((folder / DISTILL_FILE).read_text())
    assert rec["checkpoint"] == {"iter": 0, "total_steps": 200} and rec["rounds"] == 2
    assert rec["teacher"]["total_steps"] == int(d.teacher.loaded["total_steps"])
    assert "179.6 M env steps" in rec["budget"]["note"] and "reported apart" in rec["budget"]["note"]
    ckpt = torch.load(folder / "checkpoint.pt", weights_only=False)
    assert ckpt["iter"] == 0 and ckpt["slim"] and ckpt["actor_state_dict"]["mlp.0.weight"].shape == (512, 384)
    assert ckpt["critic_state_dict"]["mlp.0.weight"].shape == (512, 105)


def test_the_folder_resumes_under_run_py(distilled, tmp_path):
    _, _, _, _, folder = distilled
    out = tmp_path / "run"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    r = subprocess.run([sys.executable, str(ROOT / "python" / "train" / "run.py"), "--resume", str(folder), "--out", str(out),
                        "--envs", "4", "--threads", "1", "--max-iterations", "1", "--no-export", "--reset-discriminators",
                        "--set", "runner.torch_threads=1", "--set", "runner.num_steps_per_env=8"],
                       capture_output=True, text=True, env=env, timeout=240)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "resumed" in r.stdout and "discriminators reset" in r.stdout
    assert (out / "checkpoints" / "model_1.pt").is_file()
    progress = [json.loads(ln) for ln in (out / "progress.jsonl").read_text().splitlines()]
    assert [p["iteration"] for p in progress] == [1] and progress[0]["total_steps"] == 200 + 8 * 4
    # run.py rewrote the recipe files for the --set values: the same env but for robots, threads and seed
    ours, theirs = (json.loads((d / "env_cfg.json").read_text()) for d in (folder, out))
    for cfg in (ours, theirs):
        for k in ("num_envs", "num_threads", "seed"):
            cfg["sim"].pop(k)
    assert ours == theirs
    assert (folder / "env_bundle_info.json").read_text() == (out / "env_bundle_info.json").read_text()


def test_bad_arguments_exit_2_naming_them(tmp_path, capsys):
    import distill as tool

    cases = [([str(tmp_path / "nope"), "--out", str(tmp_path / "s")], "TEACHER_FOLDER"),
             ([str(SHIPPED), "--out", str(tmp_path / "s"), "--robots", "0"], "--robots"),
             ([str(SHIPPED), "--out", str(tmp_path / "s"), "--beta", "1.5"], "--beta"),
             ([str(SHIPPED), "--out", str(tmp_path / "s"), "--steps", "3", "--robots", "4"], "--steps"),
             ([str(SHIPPED), "--out", str(SHIPPED)], "--out")]
    for argv, name in cases:
        with pytest.raises(SystemExit) as e:
            tool.main(argv)
        assert e.value.code == 2
        assert f"error: {name}" in capsys.readouterr().err
