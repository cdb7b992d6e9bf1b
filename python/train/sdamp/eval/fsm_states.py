"""g1_fsm's state codes as the evaluation records them (``Rollout.fsm_state``).

The one source is the LCM type ``cpp/msgs/fsm_status_t.lcm``: its ``const`` declarations are read
from that file (a source file of the repository, so a Python-only evaluation needs no CMake
build); ``tests/python/test_eval_policy.py`` checks them against the type lcm-gen builds.
"""

from __future__ import annotations

import re
from pathlib import Path

from sdamp import REPO_ROOT

LCM_FILE = REPO_ROOT / "cpp" / "msgs" / "fsm_status_t.lcm"

_CONST = re.compile(r"\bconst\s+\w+\s+([^;]+);")
_ITEM = re.compile(r"^\s*([A-Z_][A-Z0-9_]*)\s*=\s*(-?\d+)\s*$")


def lcm_constants(path: Path = LCM_FILE) -> dict[str, int]:
    """Every integer ``const`` of an LCM type file, by name (``{"PASSIVE": 1, ...}``).

    Raises ValueError naming the file and the declaration it cannot read."""
    text = re.sub(r"//[^\n]*", "", path.read_text())
    out: dict[str, int] = {}
    for decl in _CONST.findall(text):
        for item in decl.split(","):
            m = _ITEM.match(item)
            if not m:
                raise ValueError(f"{path}: cannot read the constant {item.strip()!r}")
            out[m.group(1)] = int(m.group(2))
    return out


_C = lcm_constants()
PASSIVE, STAND, POLICY, FAST, DAMP = _C["PASSIVE"], _C["STAND"], _C["POLICY"], _C["FAST"], _C["DAMP"]
NAMES = {PASSIVE: "PASSIVE", STAND: "STAND", POLICY: "POLICY", FAST: "FAST", DAMP: "DAMP"}
