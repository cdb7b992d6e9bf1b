"""The README's "Where the shipped policies stand" blocks are generated from the shipped evaluations
(never retyped), and the release targets read the right numbers off a metrics.json."""

import subprocess
import sys
from pathlib import Path

import pytest

from sdamp.eval.targets import TARGETS, cell

ROOT = Path(__file__).resolve().parents[2]
TOOL = ROOT / "tools" / "readme_status.py"


def test_the_readme_block_is_the_shipped_evaluations():
    r = subprocess.run([sys.executable, str(TOOL), "--check"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr


def test_check_fails_on_an_edited_block_and_bad_input_exits_2(tmp_path):
    text = (ROOT / "README.md").read_text().replace("| target | goal |", "| target | aim |")
    (tmp_path / "README.md").write_text(text)
    r = subprocess.run([sys.executable, str(TOOL), "--check", "--readme", str(tmp_path / "README.md")],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 1 and "out of date" in r.stderr
    (tmp_path / "plain.md").write_text("# no block\n")
    r = subprocess.run([sys.executable, str(TOOL), "--check", "--readme", str(tmp_path / "plain.md")],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and "no block" in r.stderr
    r = subprocess.run([sys.executable, str(TOOL), "--eval", str(tmp_path)], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and "metrics.json" in r.stderr


def _target(label_start):
    return next(t for t in TARGETS if t.label.replace("\\|", "|").startswith(label_start))


def test_targets_read_the_worst_command_the_interval_and_the_heaviest_joint():
    m = {"tracking_summary": {"normal": {"per_command": [{"cmd_vx": 0.5, "err_vx_worst_mps": 0.04},
                                                         {"cmd_vx": 1.0, "err_vx_worst_mps": 0.12}]}},
         "tracking": [{"mode": "normal", "cmd_vx": 0.5, "cmd_vy": 0.0, "cmd_wz": 0.0, "yaw_drift_rps": -0.05,
                       "lateral_drift_mps": 0.01, "mean_wz_rps": 0.0},
                      {"mode": "normal", "cmd_vx": 0.0, "cmd_vy": 0.0, "cmd_wz": 1.0, "yaw_drift_rps": None,
                       "lateral_drift_mps": 0.2, "mean_wz_rps": 0.9}],
         "recovery": {"all": {"success_rate": 0.97, "ci95": [0.93, 0.99], "median_time_s": 2.0}},
         "load": {"a_joint": {"walk_mean": 0.2}, "b_joint": {"walk_mean": 0.6}}}
    assert cell(_target("forward, normal"), m) == ("0.120", False)        # the worst of the commands
    assert cell(_target("forward, fast"), m) == ("-", None)                # absent: neither met nor missed
    assert cell(_target("walking straight 0.5 / 1.0 m/s: worst |yaw"), m) == ("0.050", False)
    assert cell(_target("walking straight 0.5 / 1.0 m/s: worst |lat"), m) == ("0.010", True)  # the turn is not straight
    assert cell(_target("turning"), m) == ("0.900", True)
    assert cell(_target("getting up from"), m) == ("0.970 [0.930, 0.990]", True)
    assert cell(_target("getting up: Wilson"), m) == ("0.930", True)
    assert cell(_target("walking: highest"), m) == ("0.600 (b_joint)", False)


def test_standing_reads_both_feet_down_in_the_zero_command_trial_only():
    gait = [{"mode": "normal", "cmd_vx": 0.5, "survived": True, "stats": {"double_support_fraction": 0.2}},
            {"mode": "normal", "cmd_vx": 0.0, "survived": True, "stats": {"double_support_fraction": 0.93}},
            {"mode": "fast", "cmd_vx": 0.0, "survived": True, "stats": {"double_support_fraction": 0.1}}]
    assert cell(_target("standing at a zero command"), {"gait": gait}) == ("0.930", True)
    gait[1]["stats"]["double_support_fraction"] = 0.275   # stepping in place most of the time
    assert cell(_target("standing at a zero command"), {"gait": gait}) == ("0.275", False)
    gait[1]["survived"] = False   # a fall is not a measurement of standing
    assert cell(_target("standing at a zero command"), {"gait": gait}) == ("-", None)


def test_sim_to_sim_names_the_targets_whose_backends_differ_by_more_than_10_percent():
    import importlib.util

    spec = importlib.util.spec_from_file_location("readme_status", TOOL)
    rs = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(rs)

    def metrics(yaw, lateral):
        tr = [{"mode": "normal", "cmd_vx": 0.5, "cmd_vy": 0.0, "cmd_wz": 0.0, "yaw_drift_rps": yaw,
               "lateral_drift_mps": lateral, "mean_wz_rps": 0.0}]
        return {"nominal": {"tracking": tr}}

    lines = rs.sim_to_sim({"python": metrics(0.050, 0.020), "cpp": metrics(0.060, 0.021)}, ["nominal"])
    text = " ".join(lines)
    assert "of 2 target numbers" in text and "largest cpp-python difference is 20.0 %" in text
    assert "1 differ by more than 10 %" in text and "0.050 python, 0.060 cpp" in text and "lateral" not in text
    assert rs.sim_to_sim({"python": metrics(0.05, 0.02)}, ["nominal"]) == []   # one backend: nothing to compare


@pytest.mark.parametrize("t", TARGETS, ids=lambda t: t.label[:40])
def test_every_target_tolerates_an_empty_evaluation(t):
    assert cell(t, {}) == ("-", None) and cell(t, None) == ("-", None)
