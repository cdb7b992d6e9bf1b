"""tools/ship_policy.py's ship rule: a policy directory's binaries are committed once; a ship that
would change a committed one is refused without ``--replace``. Marked ``smoke``: it trains a
3-iteration run to ship. Every repository here is a fresh ``git init`` under tmp_path, so the
real repository is never touched."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
RUN_PY = ROOT / "python" / "train" / "run.py"
SHIP = ROOT / "tools" / "ship_policy.py"
LIMIT_S = 180
BINARIES = ("policy.onnx", "checkpoint.pt", "progress.jsonl.xz", "bundle.json")

pytestmark = pytest.mark.smoke


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    """A smoke run with checkpoints at iterations 1, 2 and 3 (two different policies to ship)."""
    d = tmp_path_factory.mktemp("ship") / "run"
    out = subprocess.run([sys.executable, str(RUN_PY), "--preset", "smoke", "--out", str(d), "--max-iterations", "3",
                          "--save-interval", "1", "--no-export"], capture_output=True, text=True, timeout=LIMIT_S, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-3000:]
    return d


def _git(repo: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", "-C", str(repo), "-c", "user.name=test", "-c", "user.email=test@example.com",
                           "-c", "commit.gpgsign=false", *args], capture_output=True, check=True)


def _repo(tmp_path: Path) -> Path:
    repo = tmp_path / "repo"
    repo.mkdir()
    _git(repo, "init", "-q")
    (repo / ".gitignore").write_text("/runs/\n")
    _git(repo, "add", ".gitignore")
    _git(repo, "commit", "-q", "-m", "init")
    return repo


def _ship(run: Path, out: Path, checkpoint: str, *args: str, env=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SHIP), str(run), "--out", str(out),
                           "--checkpoint", str(run / "checkpoints" / checkpoint), *args],
                          capture_output=True, text=True, timeout=LIMIT_S, cwd=ROOT, env=env)


def _commit(repo: Path, folder: Path) -> None:
    _git(repo, "add", str(folder.relative_to(repo)))
    _git(repo, "commit", "-q", "-m", "ship")


def _committed(repo: Path, path: Path) -> bytes:
    return _git(repo, "show", f"HEAD:{path.relative_to(repo).as_posix()}").stdout


def test_different_committed_binaries_are_refused_without_replace_and_replaced_with_it(run, tmp_path):
    import torch

    repo = _repo(tmp_path)
    folder = repo / "policies" / "p"
    first = _ship(run, folder, "model_2.pt")  # a directory with no committed files
    assert first.returncode == 0, first.stderr[-3000:]
    _commit(repo, folder)
    before = {n: (folder / n).read_bytes() for n in BINARIES}

    refused = _ship(run, folder, "model_3.pt")
    assert refused.returncode == 2, refused.stderr[-3000:]
    for name in ("policy.onnx", "checkpoint.pt"):   # another policy: both differ, and both are named
        assert f"{folder / name} differs from its committed version (git HEAD:policies/p/{name})" in refused.stderr
    assert "--replace" in refused.stderr and "runs/" in refused.stderr
    assert {n: (folder / n).read_bytes() for n in BINARIES} == before   # nothing written
    assert sorted(p.name for p in (repo / "policies").iterdir()) == ["p"]   # no staging folder left

    replaced = _ship(run, folder, "model_3.pt", "--replace")
    assert replaced.returncode == 0, replaced.stderr[-3000:]
    assert (folder / "checkpoint.pt").read_bytes() != _committed(repo, folder / "checkpoint.pt")
    assert torch.load(folder / "checkpoint.pt", weights_only=False)["iter"] == 3


def test_the_committed_policy_shipped_again_and_a_new_directory_are_accepted(run, tmp_path):
    repo = _repo(tmp_path)
    folder = repo / "policies" / "p"
    assert _ship(run, folder, "model_2.pt").returncode == 0
    _commit(repo, folder)

    again = _ship(run, folder, "model_2.pt")   # the same policy: the same bytes, a bundle.json of a new time
    assert again.returncode == 0, again.stderr[-3000:]
    for name in BINARIES:   # bundle.json keeps its committed bytes: only its provenance would differ
        assert (folder / name).read_bytes() == _committed(repo, folder / name), name

    for new in (repo / "runs" / "candidate", repo / "policies" / "q"):   # ignored, and new but not ignored
        out = _ship(run, new, "model_3.pt")
        assert out.returncode == 0, out.stderr[-3000:]
        assert (new / "policy.onnx").is_file()


def test_a_folder_in_a_repository_that_git_cannot_check_is_refused_without_replace(run, tmp_path):
    repo = _repo(tmp_path)
    bare = tmp_path / "bin"   # a PATH without git
    bare.mkdir()
    out = _ship(run, repo / "policies" / "p", "model_2.pt", env={**os.environ, "PATH": str(bare)})
    assert out.returncode == 2 and "git is not installed" in out.stderr and "--replace" in out.stderr, out.stderr
    assert not (repo / "policies").exists()


def test_only_release_reports_are_shipped(run, tmp_path):
    """--eval takes an evaluation of the policy shipped made with release seeds only: a dev report,
    a report with a training seed, a folder without metrics.json and a release report of another
    policy (its onnx_sha256) are refused, naming the file and seed or hash. The bundle is named
    after --out's folder."""
    import hashlib
    import json

    from sdamp.robot.seeds import EVAL_SEED_SETS

    plain = tmp_path / "g1_paper"  # shipped without --eval: the policy's onnx and the bundle's name
    assert _ship(run, plain, "model_3.pt").returncode == 0
    sha = hashlib.sha256((plain / "policy.onnx").read_bytes()).hexdigest()
    assert json.loads((plain / "bundle.json").read_text())["name"] == "g1_paper"

    def report(name, seeds, onnx_sha=sha):
        d = tmp_path / name
        d.mkdir()
        for sub, seed in seeds.items():
            (d / sub).mkdir(parents=True, exist_ok=True)
            (d / sub / "metrics.json").write_text(json.dumps({"seed": seed, "bundle": {"onnx_sha256": onnx_sha}}))
        (d / "report.md").write_text("# report\n")
        return d

    dev, rel = EVAL_SEED_SETS["dev"].start, EVAL_SEED_SETS["release"].start
    cases = {"dev": ({"python": rel, "cpp": dev}, f"cpp/metrics.json (seed {dev}: dev)"),
             "training": ({"python": 0}, "(seed 0: not an evaluation seed)"),
             "empty": ({}, "no metrics.json")}
    for name, (seeds, named) in cases.items():
        out = subprocess.run([sys.executable, str(SHIP), str(run), "--out", str(tmp_path / f"ship_{name}"), "--eval",
                              str(report(name, seeds))], capture_output=True, text=True, cwd=ROOT)
        assert out.returncode == 2 and "--eval" in out.stderr and named in out.stderr, (name, out.stderr)
        assert not (tmp_path / f"ship_{name}").exists()
    out = subprocess.run([sys.executable, str(SHIP), str(run), "--out", str(tmp_path / "ship_release"), "--eval",
                          str(report("release", {"python": rel, "cpp": rel + 1}))], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "ship_release" / "eval" / "cpp" / "metrics.json").is_file()
    other = report("other", {"python": rel}, onnx_sha="0" * 64)  # a release report of another policy
    out = subprocess.run([sys.executable, str(SHIP), str(run), "--out", str(tmp_path / "ship_other"), "--eval", str(other)],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 2 and "onnx_sha256 " + "0" * 64 in out.stderr and sha in out.stderr, out.stderr
    assert not (tmp_path / "ship_other").exists()


def test_the_folder_to_write_is_always_named(tmp_path):
    """No default --out: a ship never writes into a shipped policy folder the caller did not name."""
    out = subprocess.run([sys.executable, str(SHIP), str(tmp_path)], capture_output=True, text=True, timeout=LIMIT_S, cwd=ROOT)
    assert out.returncode == 2 and "the following arguments are required: --out" in out.stderr, out.stderr
