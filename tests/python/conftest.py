"""Fixtures shared by the Python tests."""

import subprocess
import sys
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def fixture_bundle(tmp_path_factory):
    """(directory, parsed bundle.json) of tools/make_fixture_bundle.py's random-MLP bundle."""
    from sdamp.eval.policy import load_bundle_json

    out = tmp_path_factory.mktemp("bundle") / "fixture"
    subprocess.run([sys.executable, str(ROOT / "tools" / "make_fixture_bundle.py"), "--out", str(out)], check=True,
                   capture_output=True)
    return out, load_bundle_json(out)


@pytest.fixture
def one_torch_thread():
    """Small nets: one intra-op thread is faster and does not fight other processes for the cores.

    Use with ``pytestmark = pytest.mark.usefixtures("one_torch_thread")``; restores the count after.
    """
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)
