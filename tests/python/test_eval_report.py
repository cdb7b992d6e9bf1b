"""Report helpers: the python-versus-cpp table, exact-float metrics files and the criteria text."""

import dataclasses
import json
import math

import pytest

from sdamp.eval import report
from sdamp.robot import standing as ST


def metrics(err, rate, share):
    return {"tracking": [{"cmd_vx": 1.0, "cmd_vy": 0.0, "cmd_wz": 0.0, "mode": "normal", "err_mps": err,
                          "survived": True, "fall_time_s": None}],
            "recovery": {"prone": {"success_rate": rate, "median_time_s": None, "p90_time_s": None, "host_success_rate": rate}},
            "sequences": {"success_rate": 0.5}, "push": {"by_impulse": []}, "gait": [], "gate": {"share_rec": share}}


def test_difference_table_is_cpp_minus_python():
    t = report.diff_table(metrics(0.25, 0.5, 0.1), metrics(0.125, 0.75, 0.2))
    assert "| tracking err_mps normal vx=+1.0 vy=+0.0 wz=+0.0 | 0.250 | 0.125 | -0.125 |" in t
    assert "| recovery prone success_rate | 0.500 | 0.750 | 0.250 |" in t
    assert "| recovery prone median_time_s | - | - | - |" in t


def test_metrics_file_round_trips_exact_floats_and_refuses_nan(tmp_path):
    x = 0.1 + 0.2  # 0.30000000000000004: any rounding would change it
    report.write_metrics(tmp_path / "m.json", {"v": x, "t": 1 / 3})
    j = json.loads((tmp_path / "m.json").read_text())
    assert j["v"] == x and j["t"] == 1 / 3
    with pytest.raises(ValueError):
        report.write_metrics(tmp_path / "n.json", {"v": math.nan})


def test_criteria_text_is_written_from_the_criteria_values():
    cfg = ST.CriteriaCfg(stand_height_m=0.6, stand_tilt_deg=30.0, stand_hold_s=1.5, stand_horizon_s=8.0,
                         host_high_m=0.72, host_low_m=0.48)
    assert report.stand_rule(cfg) == "pelvis >= 0.6 m and tilt <= 30 deg held 1.5 s, within 8 s"
    assert report.stand_rule(cfg, short=True) == "0.6 m, 30 deg, 1.5 s"
    assert report.host_rule(cfg) == "height ever > 0.72 m, never < 0.48 m after"
    assert report.host_rule(cfg, short=True) == "0.72 m / 0.48 m"
    assert report.criteria({"criteria": dataclasses.asdict(cfg)}) == cfg
    assert report.criteria({}) == ST.CriteriaCfg()
