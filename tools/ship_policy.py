"""Assemble a shipped policy folder (policies/g1_unified) from a training run.

    python tools/ship_policy.py RUN_DIR [--out policies/g1_unified] [--checkpoint FILE]
                                [--eval EVAL_OUT_DIR] [--ablations ABLATIONS_MD]

Writes into --out:
- ``policy.onnx`` + ``bundle.json``: the newest checkpoint of RUN_DIR (or --checkpoint) exported
  as ``run.py export`` does (the bundle contract, docs/bundle.md);
- ``checkpoint.pt``: the slim checkpoint of that same iteration (weights, normalizers, counters,
  no optimizer moments or replay; a few MB), so a later session can continue with
  ``run.py --resume <out> --out runs/<new>``;
- the recipe that checkpoint was trained with (``sdamp.amp.runner.checkpoint_recipe``: its own
  copy, else the run dir's when no ``--set`` came after it): ``train_cfg.json``, ``env_cfg.json``,
  ``env_bundle_info.json``; and the history up to it: ``progress.jsonl.gz``,
  ``config_changes.jsonl``, and ``learning_curves.png`` with the per-segment table in
  ``training_segments.md`` (``tools/training_curves.py``);
- with --eval: that ``tools/evaluate.py`` output folder as ``eval/`` (reports, metrics, plots;
  the bulky ``rollouts.npz`` files are left out); with --ablations: that table as ``ablations.md``.

A training run may keep going while this runs: the checkpoint is chosen once and everything
exported comes from it. The hand-written ``training_log.md`` in --out is never touched.
Exit status 2 on a missing run dir, checkpoint or eval folder, and on a checkpoint that carries no
recipe when the run's config changed after it.
"""

from __future__ import annotations

import argparse
import gzip
import json
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python" / "train"))
sys.path.insert(0, str(ROOT / "tools"))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR")
    p.add_argument("--out", type=Path, default=ROOT / "policies" / "g1_unified")
    p.add_argument("--checkpoint", type=Path, default=None, help="checkpoint to ship (default: the run's newest)")
    p.add_argument("--eval", type=Path, default=None, help="tools/evaluate.py output folder to include as eval/")
    p.add_argument("--ablations", type=Path, default=None, help="tools/ablate.py table to include as ablations.md")
    args = p.parse_args(sys.argv[1:] if argv is None else argv)

    import torch

    import training_curves
    from sdamp.amp.glue import export_run
    from sdamp.amp.runner import CONFIG_CHANGES, atomic_torch_save, change_iteration, checkpoint_recipe, latest_checkpoint, slim_state

    def fail(msg: str) -> int:
        print(f"ship_policy: {msg}", file=sys.stderr)
        return 2

    if not (args.run_dir / "train_cfg.json").is_file():
        return fail(f"RUN_DIR: {args.run_dir / 'train_cfg.json'} not found (is {args.run_dir} a run directory?)")
    try:
        ckpt = args.checkpoint or latest_checkpoint(args.run_dir)
    except FileNotFoundError as e:
        return fail(str(e))
    if not ckpt.is_file():
        return fail(f"--checkpoint: {ckpt} is not a file")
    if args.eval is not None and not (args.eval / "report.md").is_file():
        return fail(f"--eval: {args.eval / 'report.md'} not found (is it a tools/evaluate.py output folder?)")
    if args.ablations is not None and not args.ablations.is_file():
        return fail(f"--ablations: {args.ablations} is not a file")

    torch.set_num_threads(1)
    loaded = torch.load(ckpt, map_location="cpu", weights_only=False)
    shipped_it = int(loaded["iter"])
    try:
        recipe = checkpoint_recipe(args.run_dir, loaded, ckpt)  # the recipe it was trained with
    except ValueError as e:
        return fail(str(e))
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_torch_save(loaded if loaded.get("slim") else slim_state(loaded), args.out / "checkpoint.pt")
    del loaded
    export_run(args.run_dir, args.out, ckpt=ckpt)
    for name, text in recipe.items():
        (args.out / name).write_text(text)
    # The history up to the shipped iteration (a run that goes on has written more).
    records, changes = training_curves.load(args.run_dir)
    records = [r for r in records if r["iteration"] <= shipped_it]
    changes = [c for c in changes if change_iteration(c) < shipped_it]
    # gzip: about 2 kB per iteration as text, a fifth of that compressed (mtime 0: same bytes, same blob).
    with gzip.GzipFile(args.out / "progress.jsonl.gz", "wb", compresslevel=9, mtime=0) as dst:
        dst.write("".join(json.dumps(r) + "\n" for r in records).encode())
    (args.out / CONFIG_CHANGES).write_text("".join(json.dumps(c) + "\n" for c in changes))
    segs = training_curves.segments(records, changes)
    training_curves.plot(records, segs, args.out / "learning_curves.png", 50)
    (args.out / "training_segments.md").write_text(
        f"Generated by `python tools/training_curves.py` from progress.jsonl and config_changes.jsonl "
        f"(shipped checkpoint: {ckpt.name}, iteration {shipped_it}). Means over the last 50 iterations of each segment.\n\n"
        + training_curves.table(records, segs, 50) + "\n")
    if args.eval is not None:
        dst = args.out / "eval"
        if dst.exists():
            shutil.rmtree(dst)
        shutil.copytree(args.eval, dst, ignore=shutil.ignore_patterns("*.npz"))
    if args.ablations is not None:
        shutil.copy2(args.ablations, args.out / "ablations.md")
    size = (args.out / "checkpoint.pt").stat().st_size
    print(f"shipped {ckpt} -> {args.out} (checkpoint.pt {size / 2**20:.2f} MiB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
