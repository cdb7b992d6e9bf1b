"""tools/compare_runs.py: windows by env steps and their means, against hand-made progress."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

TOOLS = Path(__file__).resolve().parents[2] / "tools"
sys.path.insert(0, str(TOOLS))


def _records(start_it, n, steps_per_it, task):
    """n iterations after start_it; task reward = task(i) for the i-th; D_loco trained on even ones."""
    out = []
    for i in range(n):
        r = {"iteration": start_it + 1 + i, "total_steps": (start_it + 1 + i) * steps_per_it, "task_reward": task(i)}
        if i % 2 == 0:
            r.update({"loss/loco/acc_policy": 0.5 + 0.1 * (i % 4 == 0), "loss/loco/trained": 1.0})
        out.append(r)
    return out


def test_windows_count_steps_from_the_start_and_mean_only_trained_iterations():
    from compare_runs import table, windows

    recs = _records(10, 8, 100, lambda i: float(i))  # iterations 11..18, 100 steps each
    w = windows(recs, 300, after=None)
    assert [[r["iteration"] for r in g] for g in w] == [[11, 12, 13], [14, 15, 16], [17, 18]]
    w = windows(recs, 300, after=12)  # counted from iteration 12's steps
    assert [[r["iteration"] for r in g] for g in w] == [[13, 14, 15], [16, 17, 18]]
    t = table({"a": recs}, 300, None).splitlines()
    assert t[2].startswith("| 0-0.0003 M | 1.000 | n/a | n/a | n/a | 0.550 | n/a |")  # task (0+1+2)/3; acc (0.6+0.5)/2
    assert t[4].startswith("| 0.0006-0.0009 M | 6.500 |")


def test_tool_exit_status(tmp_path):
    for name in ("a", "b"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "progress.jsonl").write_text(
            "".join(json.dumps(r) + "\n" for r in _records(0, 4, 10, lambda i: 1.0)))
    run = lambda *a: subprocess.run([sys.executable, str(TOOLS / "compare_runs.py"), *a], capture_output=True,
                                    text=True, timeout=60)
    ok = run(str(tmp_path / "a"), str(tmp_path / "b"), "--every", "20")
    assert ok.returncode == 0 and "| a: task |" in ok.stdout and ok.stdout.count("\n") == 4
    assert run(str(tmp_path / "nothing")).returncode == 2
    assert run(str(tmp_path / "a"), "--after", "99").returncode == 2
    assert run(str(tmp_path / "a"), "--every", "0").returncode == 2


if __name__ == "__main__":
    sys.exit(pytest.main([__file__]))
