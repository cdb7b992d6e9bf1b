"""experiments/: each experiment's summarize.py still recomputes its README's tables from its files."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_issue28_summary_is_the_readme_s():
    here = ROOT / "experiments" / "issue28_fine_tune"
    out = subprocess.run([sys.executable, str(here / "summarize.py")], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    readme = (here / "README.md").read_text()
    tables = [ln for ln in out.stdout.splitlines() if ln.startswith("|")]
    assert len(tables) > 20 and all(ln in readme for ln in tables)
    band = {ln.split("|")[1].strip(): ln.split("|")[6].strip() for ln in tables if "| 17611-18110 |" in ln}
    assert band == {"current": "False", "capped": "True", "lr5e5_t04": "True", "lr5e5_t06": "True"}
