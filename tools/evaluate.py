"""Evaluates a policy bundle: velocity tracking, getting up, the paper's sequences, pushes, gait
and gate statistics, in the training simulator (python) or through the C++ deploy stack (cpp).

Usage:
    python tools/evaluate.py --bundle DIR --backend {python,cpp,both} --suite {quick,full}
                             [--seeds {dev,release} | --seed S] [--conditions nominal,randomized]
                             [--bank FILE] [--out DIR] [--kinds tracking,recovery,sequence,push]
                             [--compare OTHER_OUT_DIR] [--build-dir DIR] [--sim-dt S] [--no-style]
                             [--no-progress]

Seeds: ``dev`` (the default) screens checkpoints, ``release`` reports a shipped policy
(tools/ship_policy.py takes only release reports); ``--seed S`` picks one seed inside either set.
The recovery trials and the sequences start from the held-out pose bank drawn from the seed
(``--bank FILE`` reads one written by tools/make_pose_bank.py instead). ``--conditions`` runs the
whole suite once per plant condition (``randomized``: per-trial friction, masses, gains, motor
strength, sensor noise and latency; sdamp.eval.conditions).

Writes into --out: metrics.json (exact floats), report.md, PNG plots, rollouts.npz. With
``--backend both`` the two runs go to OUT/python and OUT/cpp, and OUT/report.md is the cpp report
with the python-versus-cpp table (each backend's report also gets it). The cpp backend needs
g1_sim and g1_fsm built (``make build``) and runs inside a private network namespace: this
script re-executes itself under scripts/netns.sh. See docs/eval.md.

Exit status 0 on success, 2 on bad arguments or a bundle that does not validate, 1 when the deploy
stack fails during the run.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

from sdamp.robot import deploy

from sdamp import REPO_ROOT as ROOT
from sdamp.eval.conditions import CONDITIONS
from sdamp.robot.seeds import EVAL_SEED_SETS, seed_set

KINDS = ("tracking", "recovery", "sequence", "push")


def parse_args(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--bundle", required=True, help="policy bundle directory (bundle.json + policy.onnx)")
    p.add_argument("--backend", choices=("python", "cpp", "both"), default="python")
    p.add_argument("--suite", choices=("quick", "full"), default="quick")
    p.add_argument("--seeds", choices=tuple(EVAL_SEED_SETS), default="dev",
                   help="evaluation seed set: dev (screening, the default) or release (a shipped policy's report); "
                        "its first seed is used")
    p.add_argument("--seed", type=int, default=None,
                   help="one evaluation seed inside the dev or release set (overrides --seeds)")
    p.add_argument("--conditions", default="nominal", help="comma-separated plant conditions: " + ",".join(CONDITIONS))
    p.add_argument("--bank", help="pose bank file of tools/make_pose_bank.py (default: drawn from the seed)")
    p.add_argument("--no-style", action="store_true", help="skip the style section (it needs the motion clips)")
    p.add_argument("--out", help="output directory (default out/eval/<bundle folder>_<suite>_<seed>)")
    p.add_argument("--kinds", default=",".join(KINDS), help="comma-separated subset of " + ",".join(KINDS))
    p.add_argument("--compare", help="another evaluation's output directory (its metrics.json) for the difference table")
    p.add_argument("--build-dir", help="CMake build folder with g1_sim and g1_fsm (default $SDAMP_BUILD_DIR or build/)")
    p.add_argument("--sim-dt", type=float, metavar="S",
                   help=f"--backend cpp/both: g1_sim's physics step, s (default: g1_sim's own, {deploy.SIM_DT_S!r}); "
                        "the bundle's policy period must be a whole number of steps. The bundle's timing.sim_dt_s "
                        "is the training sim's step")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--jobs", type=int, choices=(1, 2), default=2,
                   help="--backend both: 2 (default) runs the python backend in a second process beside the cpp "
                        "backend; 1 runs them one after the other")
    return p.parse_args(argv)


def fail(msg: str) -> int:
    print(f"evaluate: {msg}", file=sys.stderr)
    return 2


def flag_error(args: argparse.Namespace) -> str | None:
    """The first bad flag value in words, or None; sets ``args.seed`` from ``--seeds`` and parses
    ``args.conditions`` and ``args.kinds`` into lists."""
    if args.seed is None:
        args.seed = EVAL_SEED_SETS[args.seeds].start
    elif seed_set(args.seed) is None:
        ranges = ", ".join(f"{n} [{r.start}, {r.stop})" for n, r in EVAL_SEED_SETS.items())
        return f"--seed: {args.seed} is not an evaluation seed ({ranges}); any other seed may be training's"
    text, args.conditions = args.conditions, [c for c in args.conditions.split(",") if c]
    if any(c not in CONDITIONS for c in args.conditions) or not args.conditions \
            or len(set(args.conditions)) != len(args.conditions):
        return f"--conditions: {text!r}: choose a comma-separated subset of {','.join(CONDITIONS)}"
    text, args.kinds = args.kinds, [k for k in args.kinds.split(",") if k]
    bad = [k for k in args.kinds if k not in KINDS]
    if bad or not args.kinds:
        return f"--kinds: unknown {bad or text!r}; choose from {','.join(KINDS)}"
    if args.sim_dt is not None:
        if args.backend == "python":
            return "--sim-dt: sets g1_sim's step; use it with --backend cpp or both"
        if not (math.isfinite(args.sim_dt) and args.sim_dt > 0.0):
            return f"--sim-dt: {args.sim_dt} must be a finite number of seconds > 0"
    return None


def load_inputs(args: argparse.Namespace) -> tuple[dict, tuple[int, list] | None]:
    """(bundle.json, (seed, poses) of --bank or None); ValueError naming the flag or file."""
    from sdamp.eval.policy import BundleError, load_bundle_json
    from sdamp.eval.posebank import PoseBankError, load_bank

    try:
        bundle = load_bundle_json(args.bundle)
    except BundleError as e:
        raise ValueError(str(e)) from None
    if args.sim_dt is not None:
        period = float(bundle["timing"]["policy_dt_s"])
        steps = period / args.sim_dt
        if round(steps) < 1 or abs(steps - round(steps)) > 1e-6:
            raise ValueError(f"--sim-dt: {args.sim_dt} s does not divide the bundle's policy period "
                             f"timing.policy_dt_s {period} s into whole steps")
    try:
        return bundle, None if args.bank is None else load_bank(args.bank)
    except PoseBankError as e:
        raise ValueError(f"--bank: {e}") from None


def write_both_reports(out: Path, results: dict) -> None:
    """Each backend's report with the other's difference table; OUT/report.md is cpp's."""
    from sdamp.eval import report

    for name, other in (("python", "cpp"), ("cpp", "python")):
        report.write_report(out / name, results[name], sorted((out / name).glob("*.png")), results[other])
    (out / "report.md").write_text((out / "cpp" / "report.md").read_text().replace("](", "](cpp/"))


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = parse_args(argv)
    err = flag_error(args)
    if err:
        return fail(err)
    conditions, kinds = args.conditions, args.kinds
    compare = None
    if args.compare:
        f = Path(args.compare) / "metrics.json" if Path(args.compare).is_dir() else Path(args.compare)
        try:
            compare = json.loads(f.read_text())
        except (OSError, json.JSONDecodeError) as e:
            return fail(f"--compare {f}: cannot read metrics.json ({e})")

    from sdamp.cmake_build import build_dir as find_build_dir
    from sdamp.eval.backend_cpp import CppBackendError, missing_binaries
    try:
        bundle, bank_file = load_inputs(args)
    except ValueError as e:
        return fail(str(e))
    build_dir = find_build_dir(args.build_dir)
    if args.backend in ("cpp", "both"):
        miss = missing_binaries(build_dir)
        if miss:
            return fail("--backend cpp: not built: " + ", ".join(miss) + " (run `make build` or pass --build-dir)")
        if os.environ.get("SDAMP_IN_NETNS") != "1":
            netns = str(ROOT / "scripts" / "netns.sh")
            if shutil.which("unshare") is None:
                return fail("--backend cpp needs `unshare` (util-linux) for the private network namespace")
            os.execv(netns, [netns, sys.executable, str(Path(__file__).resolve()), *argv])
    out = Path(args.out) if args.out else (ROOT / "out" / "eval"
                                           / f"{Path(args.bundle).resolve().name}_{args.suite}_{args.seed}")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        return fail(f"--out {out}: cannot create ({e.strerror})")

    from sdamp.eval.backend_cpp import CppBackend
    from sdamp.eval.backend_python import PythonBackend
    from sdamp.eval.runner import evaluate_backend

    from sdamp.eval.posebank import make_bank
    from sdamp.eval.suites import SUITES

    progress = not args.no_progress
    bank_seed, bank = bank_file or (args.seed, make_bank(args.seed, SUITES[args.suite].bank_per_family))
    common = dict(conditions=tuple(conditions), bank=bank, bank_seed=bank_seed, style=not args.no_style)
    results = {}
    child = None
    if args.backend == "both" and args.jobs == 2:
        # the python backend in a child process on the other core, the cpp backend here
        cmd = [sys.executable, str(Path(__file__).resolve()), *python_backend_argv(argv, out / "python")]
        log = open(out / "python.log", "w")
        print(f"evaluate: python backend in a second process (log {out / 'python.log'})", flush=True)
        child = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
    try:
        if args.backend in ("python", "both") and child is None:
            od = out / "python" if args.backend == "both" else out
            results["python"] = evaluate_backend(PythonBackend(args.bundle, bundle), args.bundle, bundle, args.suite,
                                                 args.seed, od, kinds, progress, compare=compare, **common)
        if args.backend in ("cpp", "both"):
            od = out / "cpp" if args.backend == "both" else out
            od.mkdir(parents=True, exist_ok=True)
            with CppBackend(args.bundle, bundle, build_dir=build_dir, log_dir=od, sim_dt_s=args.sim_dt) as be:
                results["cpp"] = evaluate_backend(be, args.bundle, bundle, args.suite, args.seed, od, kinds, progress,
                                                  compare=results.get("python", compare), **common)
    except CppBackendError as e:
        print(f"evaluate: {e}", file=sys.stderr)
        if child is not None:
            child.terminate()
        return 1
    if child is not None:
        if child.wait() != 0:
            print(f"evaluate: the python backend failed (status {child.returncode}); see {out / 'python.log'}",
                  file=sys.stderr)
            return 1
        results["python"] = json.loads((out / "python" / "metrics.json").read_text())
    if args.backend == "both":
        write_both_reports(out, results)
    for name, m in results.items():
        print_summary(name, m)
    where = out / "report.md"
    print(f"report: {where}")
    return 0


def python_backend_argv(argv: list[str], out: Path) -> list[str]:
    """This call's arguments for the python backend alone, writing into ``out``."""
    drop = {"--backend": 1, "--out": 1, "--jobs": 1, "--build-dir": 1, "--sim-dt": 1, "--compare": 1}
    rest, i = [], 0
    while i < len(argv):
        flag = argv[i].split("=", 1)[0]
        if flag in drop:
            i += 1 + (drop[flag] if "=" not in argv[i] else 0)
            continue
        rest.append(argv[i])
        i += 1
    return rest + ["--backend", "python", "--out", str(out), "--no-progress"]


def print_summary(name: str, m: dict) -> None:
    """The report's headline figures on stdout, per condition."""
    from sdamp.eval import report

    for cond, sections in report.conditions_of(m).items():
        for label, value in report.headline(sections).items():
            print(f"[{name} {cond}] {label}: {value}")


if __name__ == "__main__":
    sys.exit(main())
