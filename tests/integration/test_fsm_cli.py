"""g1_fsm's command line: bad bundles and bad arguments exit with status 2 and say why.

Every case here fails before g1_fsm opens LCM, so no packet is sent. Each bad bundle is the
fixture with one field broken; the message must name that field.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from sdamp.cmake_build import build_dir

ROOT = Path(__file__).resolve().parents[2]
BUILD = build_dir()
FSM_BIN = Path(os.environ.get("SDAMP_G1_FSM", BUILD / "cpp" / "fsm" / "g1_fsm"))


def run_fsm(*args: str) -> subprocess.CompletedProcess:
    if not FSM_BIN.is_file():
        pytest.fail(f"g1_fsm not built: {FSM_BIN} (set SDAMP_BUILD_DIR or SDAMP_G1_FSM)")
    return subprocess.run([str(FSM_BIN), *args], capture_output=True, text=True, timeout=20,
                          stdin=subprocess.DEVNULL)


def _set(path: str, value):
    def mutate(b: dict) -> None:
        *parents, last = path.split(".")
        node = b
        for p in parents:
            node = node[p]
        node[last] = value(node[last]) if callable(value) else value
    return mutate


BAD_FIELDS = [
    ("schema_version", _set("schema_version", 2)),
    ("joints.kp", _set("joints.kp", lambda v: v[:28])),
    ("motor_index", _set("motor_index", lambda v: [v[1]] + v[1:])),
    ("damping.kd", _set("damping.kd", lambda v: ["0.5"] * 29)),
    ("stand.duration_s", _set("stand.duration_s", -1.0)),
    ("timing.policy_dt_s", _set("timing.policy_dt_s", 0.0)),
    ("commands.fast", lambda b: b["commands"].pop("fast")),
    ("commands.normal.vx", _set("commands.normal.vx", [1.0, -0.5])),
    ("onnx.sha256", _set("onnx.sha256", "0" * 64)),
    ("selftest.actions", _set("selftest.actions", lambda v: [a + 1e-3 for a in v])),
    ("observation.terms[0].name", lambda b: b["observation"]["terms"][0].update(name="base_lin_vel")),
]


@pytest.mark.parametrize("field,mutate", BAD_FIELDS, ids=[f for f, _ in BAD_FIELDS])
def test_bundle_with_a_bad_field_exits_2_naming_it(fixture_bundle_dir, tmp_path, field, mutate):
    bad = tmp_path / "bad"
    shutil.copytree(fixture_bundle_dir, bad)
    b = json.loads((bad / "bundle.json").read_text())
    mutate(b)
    (bad / "bundle.json").write_text(json.dumps(b))
    r = run_fsm("--policy", str(bad), "--no-keyboard")
    assert r.returncode == 2, r.stderr
    assert field in r.stderr, r.stderr


def test_missing_or_truncated_onnx_exits_2(fixture_bundle_dir, tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(fixture_bundle_dir, bad)
    data = (bad / "policy.onnx").read_bytes()
    (bad / "policy.onnx").write_bytes(data[: len(data) // 3])
    r = run_fsm("--policy", str(bad), "--no-keyboard")
    assert r.returncode == 2 and "policy.onnx" in r.stderr, r.stderr
    (bad / "policy.onnx").unlink()
    r = run_fsm("--policy", str(bad), "--no-keyboard")
    assert r.returncode == 2 and "policy.onnx" in r.stderr, r.stderr


def test_missing_bundle_directory_exits_2(tmp_path):
    r = run_fsm("--policy", str(tmp_path / "nope"), "--no-keyboard")
    assert r.returncode == 2 and "bundle.json" in r.stderr


@pytest.mark.parametrize("args,needle", [
    (["--policy", "x", "--bogus"], "unknown argument '--bogus'"),
    ([], "--policy BUNDLE_DIR is required"),
    (["--policy"], "--policy needs a directory"),
    (["--policy", "x", "--upright-timeout", "-1"], "--upright-timeout"),
    (["--policy", "x", "--upright-timeout", "soon"], "--upright-timeout"),
])
def test_bad_command_line_exits_2_with_usage(args, needle):
    r = run_fsm(*args)
    assert r.returncode == 2
    assert needle in r.stderr and "usage: g1_fsm --policy BUNDLE_DIR" in r.stderr


def test_help_prints_usage_and_exits_0():
    r = run_fsm("--help")
    assert r.returncode == 0
    for flag in ("--policy", "--lcm-url", "--no-keyboard", "--log", "--sync", "--upright-timeout"):
        assert flag in r.stdout


def test_unwritable_log_exits_2(fixture_bundle_dir, tmp_path):
    r = run_fsm("--policy", str(fixture_bundle_dir), "--no-keyboard", "--log", str(tmp_path / "no" / "dir" / "f"))
    assert r.returncode == 2 and "--log" in r.stderr


def _fifo_onnx(d: Path) -> str:
    (d / "policy.onnx").unlink()
    os.mkfifo(d / "policy.onnx")
    return "policy.onnx: not a regular file (a FIFO)"


def _dev_zero_onnx(d: Path) -> str:
    (d / "policy.onnx").unlink()
    (d / "policy.onnx").symlink_to("/dev/zero")
    return "policy.onnx: resolves to /dev/zero, outside the bundle directory"


def _huge_json(d: Path) -> str:
    from sdamp.robot import deploy

    os.truncate(d / "bundle.json", deploy.BUNDLE_JSON_MAX_BYTES + 1)
    return f"bundle.json: {deploy.BUNDLE_JSON_MAX_BYTES + 1} bytes is more than the limit"


def _nan_kp(d: Path) -> str:
    b = json.loads((d / "bundle.json").read_text())
    b["joints"]["kp"][3] = 123456.75
    (d / "bundle.json").write_text(json.dumps(b).replace("123456.75", "NaN"))
    return "bundle.json: joints.kp[3]: not finite (NaN)"


@pytest.mark.parametrize("setup", [_fifo_onnx, _dev_zero_onnx, _huge_json, _nan_kp],
                         ids=["onnx_fifo", "onnx_dev_zero", "json_too_big", "kp_nan"])
def test_bundle_file_rules_exit_2_at_once_naming_the_file_and_field(fixture_bundle_dir, tmp_path, setup):
    """A FIFO or /dev/zero as policy.onnx used to hang g1_fsm (reading forever); an oversize
    bundle.json was parsed; NaN was reported by line and column. Each now exits 2 at once
    (run_fsm's 20 s timeout would fail the test) with a message naming the file and field."""
    bad = tmp_path / "bad"
    shutil.copytree(fixture_bundle_dir, bad)
    needle = setup(bad)
    r = run_fsm("--policy", str(bad), "--no-keyboard")
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr, r.stderr
