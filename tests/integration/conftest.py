"""Fixtures shared by the integration tests."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def fixture_bundle_dir(tmp_path_factory) -> Path:
    """The fixture policy bundle of tools/make_fixture_bundle.py, written once per pytest session.
    Shared by every test: read it, copy it to change it."""
    out = tmp_path_factory.mktemp("fixture_bundle") / "bundle"
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "make_fixture_bundle.py"), "--out", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, f"tools/make_fixture_bundle.py failed:\n{r.stderr}"
    return out
