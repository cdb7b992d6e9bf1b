"""Puts the project's Python packages on sys.path for every test: the training package, the
pybind11 module and the lcm-gen Python types from the build folder ($SDAMP_BUILD_DIR, default
build/), and tools/."""
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BUILD = Path(os.environ.get("SDAMP_BUILD_DIR", ROOT / "build")).resolve()
for p in (ROOT / "python" / "train", BUILD / "cpp" / "python", BUILD / "cpp" / "msgs" / "python", ROOT / "tools"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))
