"""The Python modules that the CMake build makes: the LCM types (package ``g1lcm``, written by
lcm-gen from ``cpp/msgs/*.lcm``) and the pybind11 module ``sdamp_cpp`` (the C++ bundle loader,
observation builder and policy runner).

They live in the build folder ($SDAMP_BUILD_DIR, default build/ of the repository), not in .venv,
because they are rebuilt with the C++ code. This module is the one place that puts them on
``sys.path`` (the documented exception in the README's contributing notes): everything else
imports ``sdamp`` normally and calls ``lcm_types()`` / ``cpp_module()`` where it needs them, so a
Python-only training or evaluation never needs ``make build``.
"""

from __future__ import annotations

import importlib
import os
import sys
from pathlib import Path
from types import ModuleType

from sdamp import REPO_ROOT


class BuildMissingError(ImportError):
    """A module of the CMake build is not built; the message names it and says to run ``make build``."""


def build_dir(override: str | Path | None = None) -> Path:
    """``override``, else $SDAMP_BUILD_DIR, else build/ of the repository (resolved)."""
    return Path(override or os.environ.get("SDAMP_BUILD_DIR", REPO_ROOT / "build")).resolve()


def _import_from(folder: Path, name: str, marker: Path) -> ModuleType:
    if not marker.exists():
        raise BuildMissingError(f"{name} is not built (no {marker}); run `make build` "
                                "(or set SDAMP_BUILD_DIR to the CMake build folder)")
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))
    return importlib.import_module(name)


def lcm_types(override: str | Path | None = None) -> ModuleType:
    """The lcm-gen package ``g1lcm`` of the build (its types: ``g1lcm.low_state_t``, ...)."""
    folder = build_dir(override) / "cpp" / "msgs" / "python"
    return _import_from(folder, "g1lcm", folder / "g1lcm" / "__init__.py")


def cpp_module(override: str | Path | None = None) -> ModuleType:
    """The pybind11 module ``sdamp_cpp`` of the build."""
    folder = build_dir(override) / "cpp" / "python"
    built = sorted(folder.glob("sdamp_cpp*.so"))
    return _import_from(folder, "sdamp_cpp", built[0] if built else folder / "sdamp_cpp.so")
