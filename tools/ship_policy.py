"""Assemble a shipped policy folder (policies/<name>) from a training run.

    python tools/ship_policy.py RUN_DIR --out policies/<name> [--checkpoint FILE]
                                [--eval EVAL_OUT_DIR] [--ablations ABLATIONS_MD] [--replace]

Writes into --out:
- ``policy.onnx`` + ``bundle.json``: the newest checkpoint of RUN_DIR (or --checkpoint) exported
  as ``run.py export`` does (the bundle contract, docs/bundle.md), the bundle named after --out's
  folder (``g1_unified``, ``g1_paper``);
- ``checkpoint.pt``: the slim checkpoint of that same iteration (weights, normalizers, counters,
  no optimizer moments or replay; a few MB), so a later run can continue with
  ``run.py --resume <out> --out runs/<new>``;
- the recipe that checkpoint was trained with (``sdamp.amp.runner.checkpoint_recipe``: its own
  copy, else the run dir's when no ``--set`` came after it): ``train_cfg.json``, ``env_cfg.json``,
  ``env_bundle_info.json``; and the history up to it: ``progress.jsonl.xz``,
  ``config_changes.jsonl``, and ``learning_curves.png`` with the per-segment table in
  ``training_segments.md`` (``tools/training_curves.py``);
- with --eval: that ``tools/evaluate.py`` output folder as ``eval/`` (reports, metrics, plots;
  the bulky ``rollouts*.npz`` files are left out); every metrics.json in it must be of the
  policy shipped (its ``bundle.onnx_sha256``) and must have been made with a release seed
  (``--seeds release``: checkpoints are screened on the dev seeds, and the report of a shipped
  policy comes from seeds it was never picked on); with --ablations: that table as
  ``ablations.md``.

A training run may keep going while this runs: the checkpoint is chosen once and everything
exported comes from it. The hand-written ``training_log.md`` in --out is never touched.

The ship rule: a ship commits one policy directory's binaries (``BINARIES``: policy.onnx,
checkpoint.pt, progress.jsonl.xz, bundle.json) once; every commit of them stays in the clone of
everyone after. Candidates are shipped into the ignored ``runs/`` (``--out runs/<name>``) and
evaluated there; only the one chosen goes into ``policies/`` and is committed. So everything is
first written to a staging folder next to --out, and the ship is refused (exit 2, nothing
written) when a binary differs from the version of that file committed in git (``git show
HEAD:<path>`` in the repository that holds --out, ``git -C <dir> rev-parse --show-toplevel``),
unless ``--replace`` is given. Writing the committed bytes again is allowed, and a bundle.json
that differs only in its ``provenance`` (the same policy exported again: time, commit, checkpoint
path) keeps its committed bytes. A file HEAD does not have (a new directory, one under the ignored
runs/) is never a conflict, and a --out that no git repository holds (no ``.git`` above it) is not
checked. When --out has a ``.git`` above it but git cannot answer (git not installed, or ``git
rev-parse`` fails), the ship is refused unless ``--replace`` is given (without git, --replace also
needs ``GIT_PYTHON_REFRESH=quiet``: rsl-rl imports GitPython, which refuses to load).

Exit status 2 on a missing run dir, checkpoint or eval folder, on an eval folder not of the
policy shipped or not made with release seeds, on a checkpoint that carries no recipe when the
run's config changed after it, and on a refusal by the ship rule.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

BINARIES = ("policy.onnx", "checkpoint.pt", "progress.jsonl.xz", "bundle.json")
"""The files of a policy folder that a ship commits once (the ship rule, module docstring)."""
REPLACE_HELP = ("replace binaries (policy.onnx, checkpoint.pt, progress.jsonl.xz, bundle.json) that differ from "
                "their committed versions in git HEAD; without it such a ship is refused (exit 2) and nothing is "
                "written. Ship candidates into the ignored runs/ instead. A --out that no git repository holds "
                "is never checked; one with a .git above it needs git to check it (refused without --replace)")


def git_work_tree(path: Path) -> tuple[Path | None, str | None]:
    """(root of the git work tree that holds ``path``, None); (None, None) when no repository
    holds it; (None, why) when one seems to (a ``.git`` above it) but git cannot say (not
    installed, or ``git rev-parse`` fails). ``path`` need not exist yet."""
    import subprocess

    d = path.resolve()
    while not d.is_dir():
        d = d.parent
    try:
        r = subprocess.run(["git", "-C", str(d), "rev-parse", "--show-toplevel"], capture_output=True, text=True)
    except FileNotFoundError:
        r = None
    if r is not None and r.returncode == 0:
        return Path(r.stdout.strip()).resolve(), None
    if not any((p / ".git").exists() for p in (d, *d.parents)):
        return None, None
    return None, "git is not installed" if r is None else f"git rev-parse failed ({r.stderr.strip()})"


def committed_bytes(top: Path, path: Path) -> bytes | None:
    """The bytes of ``path`` in commit HEAD of the work tree rooted at ``top``; None when HEAD has
    no such file (or there is no commit yet)."""
    import subprocess

    rel = path.resolve().relative_to(top).as_posix()
    r = subprocess.run(["git", "-C", str(top), "show", f"HEAD:{rel}"], capture_output=True)
    return r.stdout if r.returncode == 0 else None


def same_policy_bundle(a: bytes, b: bytes) -> bool:
    """True when two bundle.json texts differ at most in ``provenance`` (when, from which commit
    and from which checkpoint path they were written): the same policy exported again."""
    try:
        da, db = json.loads(a), json.loads(b)
    except ValueError:
        return False
    if not isinstance(da, dict) or not isinstance(db, dict):
        return False
    da.pop("provenance", None)
    db.pop("provenance", None)
    return da == db


def ship_conflicts(out: Path, staged: Path, top: Path) -> tuple[list[Path], dict[str, bytes]]:
    """The ship rule on the ``BINARIES`` in ``staged``, bound for ``out`` in the work tree rooted
    at ``top``: (the paths in ``out`` whose committed version differs, {name: committed bytes} of
    the bundle.json to keep because only its provenance differs)."""
    conflicts, keep = [], {}
    for name in BINARIES:
        if not (staged / name).is_file():
            continue
        old = committed_bytes(top, out / name)
        new = (staged / name).read_bytes()
        if old is None or new == old:
            continue
        if name == "bundle.json" and same_policy_bundle(new, old):
            keep[name] = old
        else:
            conflicts.append(out / name)
    return conflicts, keep


def not_release_reports(eval_dir: Path) -> list[str]:
    """The metrics.json files under ``eval_dir`` not made with a release seed (or none found),
    each as ``path (seed S: set)``."""
    import json

    from sdamp.robot.seeds import seed_set

    files = sorted(eval_dir.rglob("metrics.json"))
    if not files:
        return [f"{eval_dir}: no metrics.json"]
    out = []
    for f in files:
        try:
            seed = json.loads(f.read_text()).get("seed")
        except (OSError, ValueError) as e:
            out.append(f"{f} (unreadable: {e})")
            continue
        kind = seed_set(seed) if isinstance(seed, int) else None
        if kind != "release":
            out.append(f"{f} (seed {seed}: {kind or 'not an evaluation seed'})")
    return out


def other_policy_reports(eval_dir: Path, onnx: Path) -> list[str]:
    """The metrics.json files under ``eval_dir`` whose ``bundle.onnx_sha256`` is not ``onnx``'s
    sha256 (an evaluation of another policy), each as ``path (onnx_sha256 X, shipped Y)``."""
    import hashlib
    import json

    shipped = hashlib.sha256(onnx.read_bytes()).hexdigest()
    out = []
    for f in sorted(eval_dir.rglob("metrics.json")):
        bundle = json.loads(f.read_text()).get("bundle")
        sha = bundle.get("onnx_sha256") if isinstance(bundle, dict) else None
        if sha != shipped:
            out.append(f"{f} (onnx_sha256 {sha}, shipped {shipped})")
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                epilog="The ship rule: a ship commits one policy directory's binaries once; "
                                       "candidates live in the ignored runs/ (see --replace).")
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR")
    p.add_argument("--out", type=Path, required=True,
                   help="policy folder to write (a ship: policies/<name>; a candidate: runs/<name>)")
    p.add_argument("--checkpoint", type=Path, default=None, help="checkpoint to ship (default: the run's newest)")
    p.add_argument("--eval", type=Path, default=None, help="tools/evaluate.py output folder to include as eval/")
    p.add_argument("--ablations", type=Path, default=None, help="tools/ablate.py table to include as ablations.md")
    p.add_argument("--replace", action="store_true", help=REPLACE_HELP)
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    top, why = (None, None) if args.replace else git_work_tree(args.out)
    if why is not None:  # checked first: the imports below need git too (rsl-rl imports GitPython)
        print(f"ship_policy: --out: {args.out} has a .git above it but {why}, so its committed binaries cannot be "
              f"checked (the ship rule); install git, or pass --replace to write them anyway", file=sys.stderr)
        return 2

    import torch

    import training_curves
    from sdamp.amp.glue import export_run
    from sdamp.amp.runner import (CONFIG_CHANGES, SHIPPED_PROGRESS, atomic_torch_save, change_iteration, checkpoint_recipe,
                                  latest_checkpoint, load_checkpoint, slim_state, write_shipped_progress)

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
    if args.eval is not None:
        if not (args.eval / "report.md").is_file():
            return fail(f"--eval: {args.eval / 'report.md'} not found (is it a tools/evaluate.py output folder?)")
        bad = not_release_reports(args.eval)
        if bad:
            return fail("--eval: a shipped policy is reported on the release seeds only (tools/evaluate.py "
                        "--seeds release); these were not: " + "; ".join(bad))
    if args.ablations is not None and not args.ablations.is_file():
        return fail(f"--ablations: {args.ablations} is not a file")

    torch.set_num_threads(1)
    loaded = load_checkpoint(ckpt)
    shipped_it = int(loaded["iter"])
    try:
        recipe = checkpoint_recipe(args.run_dir, loaded, ckpt)  # the recipe it was trained with
    except ValueError as e:
        return fail(str(e))
    import tempfile

    args.out.parent.mkdir(parents=True, exist_ok=True)
    # Staged next to --out (one file system: each file is moved in by a rename) and checked
    # against the ship rule before anything in --out changes.
    with tempfile.TemporaryDirectory(prefix=f".{args.out.name}.ship-", dir=args.out.parent) as tmp:
        stage = Path(tmp)
        atomic_torch_save(loaded if loaded.get("slim") else slim_state(loaded), stage / "checkpoint.pt")
        del loaded
        export_run(args.run_dir, stage, ckpt=ckpt, name=args.out.name)
        if args.eval is not None:
            bad = other_policy_reports(args.eval, stage / "policy.onnx")
            if bad:
                return fail("--eval: the report must be of the policy shipped (its bundle's onnx_sha256); "
                            "these were not: " + "; ".join(bad))
        for name, text in recipe.items():
            (stage / name).write_text(text)
        # The history up to the shipped iteration (a run that goes on has written more).
        records, changes = training_curves.load(args.run_dir)
        records = [r for r in records if r["iteration"] <= shipped_it]
        changes = [c for c in changes if change_iteration(c) < shipped_it]
        # about 2.5 kB per iteration as text, a seventh of that compressed (same records, same bytes).
        write_shipped_progress(stage / SHIPPED_PROGRESS, "".join(json.dumps(r) + "\n" for r in records))
        (stage / CONFIG_CHANGES).write_text("".join(json.dumps(c) + "\n" for c in changes))
        segs = training_curves.segments(records, changes)
        training_curves.plot(records, segs, stage / "learning_curves.png", 50)
        (stage / "training_segments.md").write_text(
            f"Generated by `python tools/training_curves.py` from progress.jsonl and config_changes.jsonl "
            f"(shipped checkpoint: {ckpt.name}, iteration {shipped_it}). Means over the last 50 iterations of each segment.\n\n"
            + training_curves.table(records, segs, 50) + "\n")
        if top is not None:
            conflicts, keep = ship_conflicts(args.out, stage, top)
            if conflicts:
                named = "; ".join(f"{c} differs from its committed version (git HEAD:{c.resolve().relative_to(top).as_posix()})"
                                  for c in conflicts)
                return fail(f"{named}. A ship commits a policy directory's binaries once: ship candidates into "
                            f"runs/ (--out runs/<name>), or pass --replace to replace the committed policy")
            for name, data in keep.items():
                (stage / name).write_bytes(data)
        args.out.mkdir(exist_ok=True)
        for f in sorted(stage.iterdir()):
            f.replace(args.out / f.name)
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
