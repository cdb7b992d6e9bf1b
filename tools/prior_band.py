"""Does a run's motion prior carry the style? Issue 28's done-when over its last iterations.

    python tools/prior_band.py PROGRESS [--last 500] [--after ITERATION] [--json]

PROGRESS is a run directory, its progress.jsonl, or a compressed history (progress.jsonl.xz, as
shipped and as committed under experiments/). Prints the mean policy accuracy of D_loco and D_rec
over the iterations that trained them, the mean style share of the per-step reward, and whether
both accuracies lie in 0.55-0.85 with a share of at least 0.30 (``sdamp.amp.diagnose.prior_band``).
``--after`` drops the parent run's history of a fine-tune. Exit 0 when it passes, 1 when not,
2 on a bad argument.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python" / "train"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("progress", type=Path)
    ap.add_argument("--last", type=int, default=500, help="iterations in the window (default 500)")
    ap.add_argument("--after", type=int, default=None, help="count only iterations above this one")
    ap.add_argument("--json", action="store_true", help="print the numbers as JSON")
    args = ap.parse_args(argv)
    from sdamp.amp.diagnose import ACC_POLICY_BAND, MIN_STYLE_SHARE, prior_band
    from sdamp.amp.runner import SHIPPED_PROGRESS, read_shipped_progress

    path = args.progress
    if path.is_dir():
        path = next((p for p in (path / "progress.jsonl", path / SHIPPED_PROGRESS) if p.exists()), path / "progress.jsonl")
    if not path.is_file():
        ap.error(f"no progress history at {path}")
    if args.last < 1:
        ap.error(f"--last must be >= 1, got {args.last}")
    try:
        text = read_shipped_progress(path) if path.suffix == ".xz" else path.read_text()
        records = [json.loads(line) for line in text.splitlines() if line.strip()]
        out = prior_band(records, args.last, args.after)
    except (ValueError, KeyError, OSError) as e:
        print(f"prior_band: {path}: {e}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        lo, hi = ACC_POLICY_BAND
        print(f"{path}: iterations {out['first']}-{out['last']} ({out['iterations']})")
        for key in ("loco", "rec"):
            print(f"  D_{key} policy accuracy {out[f'{key}_acc_policy']:.4f} over {out[f'{key}_updates']} updates "
                  f"(band {lo}-{hi})")
        print(f"  style share {out['style_share']:.4f} (at least {MIN_STYLE_SHARE})")
        if out["iterations"] < args.last:
            print(f"  only {out['iterations']} iterations, fewer than --last {args.last}")
        print("  passes" if out["passes"] else "  does not pass")
    return 0 if out["passes"] else 1


if __name__ == "__main__":
    sys.exit(main())
