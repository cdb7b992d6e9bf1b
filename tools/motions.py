#!/usr/bin/env python3
"""Reference clips: fetch them, check them, cache their AMP features.

  tools/motions.py fetch [--from DIR] [--out motions/data] [--quiet-if-present] [--force] [--url URL]
  tools/motions.py check DIR|FILE... [--model MJCF] [--clip-to-limits]
  tools/motions.py features DIR --out FILE [--model MJCF]

Exit status 0 on success, 2 on bad input (a missing or wrong clip, a malformed CSV: the message
names the file, row and column) or an unreachable download.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

import sdamp
from sdamp.motions.dataset import CLIP_NAMES, DATASET_URL
from sdamp.motions.features import FEATURE_DIM, GATE_THRESHOLD
from sdamp.motions.fetch import FetchError, fetch
from sdamp.motions.library import MotionLibrary, load_clip
from sdamp.motions.loader import MotionFormatError
from sdamp.motions.model import MODEL_PATH, ModelError, load_model, model_info
from sdamp.motions.resample import POLICY_RATE_HZ


def _clip_files(paths: list[str]) -> list[Path]:
    files: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            rank = lambda f: (CLIP_NAMES.index(f.stem) if f.stem in CLIP_NAMES else len(CLIP_NAMES), f.name)
            found = sorted(p.glob("*.csv"), key=rank)
            if not found:
                raise FileNotFoundError(f"{p}: no .csv clips in this folder")
            files += found
        elif p.is_file():
            files.append(p)
        else:
            raise FileNotFoundError(f"{p}: no such file or folder")
    return files


def cmd_fetch(args) -> int:
    fetch(Path(args.out), Path(args.src) if args.src else None, base_url=args.url, force=args.force,
          quiet_if_present=args.quiet_if_present)
    return 0


def cmd_check(args) -> int:
    model = load_model(args.model)
    info = model_info(model, args.model or MODEL_PATH)
    rows, notes = [], []
    for f in _clip_files(args.paths):
        c = load_clip(f, model, info, POLICY_RATE_HZ, args.clip_to_limits)
        n30 = c.source_gate.size
        rows.append([
            c.name, str(n30), str(c.num_frames), f"{c.duration_s:.1f}", f"{c.speed.mean():.3f}",
            f"{np.percentile(c.speed, 90):.3f}", f"{c.speed.max():.3f}",
            f"{np.mean(c.source_gate > GATE_THRESHOLD):.4f}", f"{np.mean(c.gate > GATE_THRESHOLD):.4f}",
            f"{c.qpos[:, 2].min():.3f}-{c.qpos[:, 2].max():.3f}",
            f"{c.limits.frames_any} ({c.limits.joints_over} joints)",
        ])
        notes += [f"  {c.name}: {line}" for line in c.limits.lines()]
    head = ["clip", "frames@30fps", f"frames@{POLICY_RATE_HZ:g}Hz", "duration_s", "speed_mean", "speed_p90",
            "speed_max", "gate@30fps", f"gate@{POLICY_RATE_HZ:g}Hz", "root_z_m", "limit_violations"]
    width = [max(len(r[i]) for r in [head] + rows) for i in range(len(head))]
    for r in [head] + rows:
        print("  ".join(v.ljust(w) if i == 0 else v.rjust(w) for i, (v, w) in enumerate(zip(r, width))))
    print(f"speed: planar root speed in m/s at {POLICY_RATE_HZ:g} Hz; gate: fraction of frames with "
          f"|g_z + 1| > {GATE_THRESHOLD}; limit_violations: frames with a joint beyond the model's range"
          f"{' (clipped)' if args.clip_to_limits else ''}")
    if notes:
        print("joint-limit violations (frames, max excess):")
        print("\n".join(notes))
    return 0


def cmd_features(args) -> int:
    lib = MotionLibrary(args.dir, model_path=args.model)
    lib.save_cache(args.out)
    frames = ", ".join(f"{n} {c.num_frames}" for n, c in lib.clips.items())
    print(f"motions: wrote {args.out}: {FEATURE_DIM} features at {lib.rate_hz:g} Hz ({frames} frames), "
          f"key {lib.cache_key}")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("fetch", help="download (or copy --from DIR) the three clips and verify their SHA-256")
    p.add_argument("--from", dest="src", metavar="DIR", help="copy from this folder instead of downloading")
    p.add_argument("--out", default=str(sdamp.MOTIONS_DATA_DIR), help="destination folder (default motions/data)")
    p.add_argument("--quiet-if-present", action="store_true", help="one line and nothing else when all clips are there")
    p.add_argument("--force", action="store_true", help="fetch again even when a clip is present and verified")
    p.add_argument("--url", default=os.environ.get("SDAMP_MOTIONS_URL", DATASET_URL),
                   help="base URL of the dataset's g1/ folder (default $SDAMP_MOTIONS_URL or %(default)s)")
    p.set_defaults(run=cmd_fetch)
    p = sub.add_parser("check", help="validate clips and print a table per clip")
    p.add_argument("paths", nargs="+", metavar="DIR|FILE")
    p.add_argument("--model", default=None, help="robot MJCF (default assets/g1/g1_29dof.xml)")
    p.add_argument("--clip-to-limits", action="store_true", help="clip joint angles into the model's ranges")
    p.set_defaults(run=cmd_check)
    p = sub.add_parser("features", help="write the feature cache (npz) of the three clips in DIR")
    p.add_argument("dir")
    p.add_argument("--out", required=True)
    p.add_argument("--model", default=None, help="robot MJCF (default assets/g1/g1_29dof.xml)")
    p.set_defaults(run=cmd_features)
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except (MotionFormatError, FetchError, ModelError, OSError) as e:
        print(f"motions: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
