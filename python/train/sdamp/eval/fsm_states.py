"""g1_fsm's state codes as the evaluation records them (``Rollout.fsm_state``).

The one source is the LCM type ``cpp/msgs/fsm_status_t.lcm``; its constants are read from the
Python type lcm-gen writes into the build folder ($SDAMP_BUILD_DIR, default build/), which
``make setup`` always builds.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from sdamp import REPO_ROOT


def default_build_dir() -> Path:
    """$SDAMP_BUILD_DIR or build/ of the repository."""
    return Path(os.environ.get("SDAMP_BUILD_DIR", REPO_ROOT / "build")).resolve()


def _fsm_status_t():
    py = default_build_dir() / "cpp" / "msgs" / "python"
    if not (py / "g1lcm" / "fsm_status_t.py").is_file():
        raise ImportError(f"sdamp.eval: the lcm-gen Python types are not built ({py / 'g1lcm'}); run `make build`")
    if str(py) not in sys.path:
        sys.path.insert(0, str(py))
    from g1lcm import fsm_status_t
    return fsm_status_t


_T = _fsm_status_t()
PASSIVE, STAND, POLICY, FAST, DAMP = _T.PASSIVE, _T.STAND, _T.POLICY, _T.FAST, _T.DAMP
NAMES = {PASSIVE: "PASSIVE", STAND: "STAND", POLICY: "POLICY", FAST: "FAST", DAMP: "DAMP"}
