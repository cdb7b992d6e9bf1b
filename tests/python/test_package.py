"""The package's house rules: rooms import only downward, the build's modules come through
``sdamp.cmake_build`` (which names ``make build`` when they are missing), the FSM's state codes
match the LCM type's, and the env's registries check the config's term names."""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import pytest

import sdamp
from sdamp import cmake_build
from sdamp.config.env_cfg import ConfigError, EnvCfg, ObsTermCfg
from sdamp.envs import check_env_cfg
from sdamp.eval import fsm_states

PACKAGE = Path(sdamp.__file__).resolve().parent
ROOMS = ("robot", "motions", "export", "config", "envs", "amp", "eval")
"""sdamp's subpackages from the bottom up; a room imports only rooms before it in this tuple, and
the top-level modules (``sdamp/*.py``) import no room (README, "The house")."""


def _room(module: str) -> str | None:
    """The room of ``sdamp.<room>...``; None for sdamp and its top-level modules."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in ROOMS else None


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module) of every sdamp import in a file, at any depth (lazy ones too)."""
    pkg = ".".join(("sdamp",) + path.relative_to(PACKAGE).with_suffix("").parts)
    if path.name == "__init__.py":
        pkg = pkg.rsplit(".", 1)[0] + ".__init__"
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.split(".")[0] == "sdamp"]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")[:-node.level]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] != "sdamp":
                continue
            # `from sdamp import envs` imports the room sdamp.envs
            out += [(node.lineno, f"{mod}.{a.name}" if mod == "sdamp" else mod) for a in node.names]
    return out


def upward_imports() -> list[str]:
    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        here = _room(".".join(("sdamp",) + path.relative_to(PACKAGE).parts))
        rank = ROOMS.index(here) if here else -1
        for line, mod in _imports(path):
            there = _room(mod)
            if there is not None and ROOMS.index(there) > rank:
                bad.append(f"{path.relative_to(PACKAGE.parent)}:{line} ({here or 'top level'}) imports {mod} ({there})")
    return bad


def test_rooms_import_only_downward():
    assert ROOMS == tuple(sorted(ROOMS, key=ROOMS.index))
    found = {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").is_file()}
    assert found == set(ROOMS), f"a subpackage is not placed in ROOMS: {sorted(found ^ set(ROOMS))}"
    assert upward_imports() == []


def test_the_import_reader_finds_an_upward_import(tmp_path, monkeypatch):
    """The rule's own oracle: a lazy import of eval from config is reported."""
    pkg = tmp_path / "sdamp"
    for room in ROOMS:
        (pkg / room).mkdir(parents=True)
        (pkg / room / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text("")
    (pkg / "config" / "x.py").write_text("def f():\n    from sdamp.eval import metrics\n")
    (pkg / "envs" / "y.py").write_text("from ..robot import gate\nfrom sdamp import config\n")
    monkeypatch.setattr(__import__(__name__), "PACKAGE", pkg)
    assert upward_imports() == ["sdamp/config/x.py:2 (config) imports sdamp.eval (eval)"]


def test_a_missing_build_names_make_build(tmp_path):
    with pytest.raises(cmake_build.BuildMissingError, match=r"g1lcm is not built .*run `make build`"):
        cmake_build.lcm_types(tmp_path)
    with pytest.raises(cmake_build.BuildMissingError, match=r"sdamp_cpp is not built .*run `make build`"):
        cmake_build.cpp_module(tmp_path)


def test_fsm_state_codes_are_the_lcm_types():
    """Read from cpp/msgs/fsm_status_t.lcm without a build; equal to what lcm-gen generates."""
    status = cmake_build.lcm_types().fsm_status_t
    consts = fsm_states.lcm_constants()
    for name, value in consts.items():
        assert getattr(status, name) == value, name
    assert {"PASSIVE", "DAMP", "FAULT_STALE_STATE", "REFUSED_NO_STATE"} <= set(consts)
    assert fsm_states.NAMES[fsm_states.DAMP] == "DAMP" and len(fsm_states.NAMES) == 5


def test_lcm_constant_reader_names_what_it_cannot_read(tmp_path):
    f = tmp_path / "t.lcm"
    f.write_text("struct t {\n  const int8_t A = 1, B = 0x2;\n}\n")
    with pytest.raises(ValueError, match=r"t\.lcm: cannot read the constant 'B = 0x2'"):
        fsm_states.lcm_constants(f)


def test_env_registries_check_term_names():
    cfg = EnvCfg()
    cfg.observations = dataclasses.replace(cfg.observations, terms=(ObsTermCfg("gravity"),))
    cfg.validate()  # the config room cannot know the env's terms
    with pytest.raises(ConfigError, match=r"observations\.terms\[0\]\.name: unknown term 'gravity'"):
        check_env_cfg(cfg)
    cfg = EnvCfg()
    cfg.rewards.weights = {**cfg.rewards.weights, "moonwalk": 1.0}
    with pytest.raises(ConfigError, match=r"rewards\.weights\['moonwalk'\]: unknown reward term"):
        check_env_cfg(cfg)
    cfg = EnvCfg()
    cfg.observations = dataclasses.replace(cfg.observations, terms=(ObsTermCfg("joint_vel", scale=[1.0, 2.0]),))
    with pytest.raises(ConfigError, match=r"observations\.terms\[0\]\.scale \(joint_vel\): 2 values for a 29-d term"):
        check_env_cfg(cfg)
