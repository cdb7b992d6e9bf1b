"""Puts the project's Python packages on sys.path for every test: the training package, the
pybind11 module and the lcm-gen Python types from build/."""
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for p in (ROOT / "python" / "train", ROOT / "build" / "cpp" / "python", ROOT / "build" / "cpp" / "msgs" / "python", ROOT / "tools"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))
