"""`make demo`: the default policy through the C++ deploy stack on the paper's sequence.

Picks the policy: the default shipped one (``sdamp.DEFAULT_POLICY``, policies/g1_paper/) if it
exists, else the newest exported bundle under runs/ (any folder with a bundle.json), else a
fixture made on the spot by tools/make_fixture_bundle.py (a random MLP: it will not get up;
the demo then shows the machinery, not a skill) and says which. Runs g1_sim --lockstep and
g1_fsm --sync (inside a private network namespace) on the evaluation's own sequence trial: lying on the back (or front)
in the first pose of the held-out bank of the seed (``sdamp.eval.posebank``, the release seed by
default: the release evaluation's ``sequence_supine_00``), its settle pushes, then get up -> walk
1 m/s -> fast mode, run 2.5 m/s -> walk -> stop. The pose is the bank's first, not one picked for
how it goes. Prints a metrics table that says when the robot fell (also before it stood for good)
and writes into out/demo/: metrics.json, report.md, the timeline plot and demo.mp4 (offscreen
MuJoCo on the CPU, 1280x720 by default, with the FSM state, command and measured speed drawn).

Usage: python tools/demo.py [--out DIR] [--bundle DIR] [--start supine|prone] [--seed S]
                            [--no-video] [--width PX] [--height PX] [--meshes DIR] [--build-dir DIR]
Exit status 2 when something it needs is missing or a flag is bad (it names it), 1 if the deploy
stack fails.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("MUJOCO_GL", "osmesa")  # before mujoco is imported: CPU rendering

from sdamp import DEFAULT_POLICY  # noqa: E402  (sdamp imports no mujoco)

SHIPPED = DEFAULT_POLICY
RUNS = ROOT / "runs"
DEFAULT_MESHES = ROOT.parent / "shared" / "robots" / "g1_29dof" / "meshes"


def fail(msg: str) -> int:
    print(f"demo: {msg}", file=sys.stderr)
    return 2


def choose_bundle(out: Path, explicit: str | None) -> tuple[Path, str]:
    """(bundle dir, notice). Shipped policy > newest bundle under runs/ > a fresh fixture."""
    if explicit:
        return Path(explicit), f"policy: {explicit} (--bundle)"
    if (SHIPPED / "bundle.json").is_file():
        return SHIPPED, f"policy: the shipped policy {SHIPPED.relative_to(ROOT)}/"
    found = sorted(RUNS.glob("**/bundle.json"), key=lambda p: p.stat().st_mtime) if RUNS.is_dir() else []
    if found:
        b = found[-1].parent
        return b, (f"NOTICE: no shipped policy ({SHIPPED.relative_to(ROOT)}/ is missing); using the newest exported "
                   f"bundle {b.relative_to(ROOT)}/")
    fix = out / "fixture_bundle"
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "make_fixture_bundle.py"), "--out", str(fix)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"tools/make_fixture_bundle.py failed: {r.stderr.strip()}")
    return fix, ("NOTICE: no shipped policy and no exported bundle under runs/; using a FIXTURE made just now "
                 f"({fix}): a random network, so expect the robot to stay on the floor.")


def shown(path: Path) -> str:
    """``path`` relative to the repository when it is inside it."""
    path = path.resolve()
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default=str(ROOT / "out" / "demo"))
    p.add_argument("--bundle", help="use this bundle instead of the automatic choice")
    p.add_argument("--start", choices=("supine", "prone"), default="supine")
    p.add_argument("--seed", type=int, default=None,
                   help="evaluation seed of the pose bank and the trial (default: the first release seed)")
    p.add_argument("--no-video", action="store_true")
    p.add_argument("--width", type=int, default=1280, help="video width, pixels (default 1280)")
    p.add_argument("--height", type=int, default=720, help="video height, pixels (default 720)")
    p.add_argument("--meshes", help=f"STL folder for the video (default {DEFAULT_MESHES} if present)")
    p.add_argument("--build-dir", help="build folder with g1_sim and g1_fsm (default $SDAMP_BUILD_DIR or build/)")
    a = p.parse_args(argv)
    for flag, v in (("--width", a.width), ("--height", a.height)):
        if not 64 <= v <= 4096:
            return fail(f"{flag}: expected 64..4096 pixels, got {v}")
    from sdamp.robot.seeds import EVAL_SEED_SETS
    if a.seed is None:
        a.seed = EVAL_SEED_SETS["release"].start
    from sdamp.eval.posebank import check_eval_seed
    try:
        check_eval_seed(a.seed, "--seed")
    except ValueError as e:
        return fail(str(e))
    from sdamp.cmake_build import build_dir as find_build_dir
    from sdamp.eval.backend_cpp import missing_binaries
    build_dir = find_build_dir(a.build_dir)
    miss = missing_binaries(build_dir)
    if miss:
        return fail("the deploy stack is not built: " + ", ".join(miss) + " (run `make build`)")
    if os.environ.get("SDAMP_IN_NETNS") != "1":
        netns = str(ROOT / "scripts" / "netns.sh")
        os.execv(netns, [netns, sys.executable, str(Path(__file__).resolve()), *argv])

    from sdamp.eval.video import ensure_gl
    ensure_gl()
    import numpy as np

    from sdamp.eval import metrics as M
    from sdamp.eval import report
    from sdamp.eval.backend_cpp import CppBackendError
    from sdamp.eval.policy import BundleError, load_bundle_json
    from sdamp.eval.runner import bundle_info, derived, trial_metrics
    from sdamp.eval.suites import steady_windows
    from sdamp.eval.video import record_poses, write_video
    from sdamp.robot import standing as ST

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    try:
        bundle_dir, notice = choose_bundle(out, a.bundle)
    except RuntimeError as e:
        return fail(str(e))
    print(f"demo: {notice}")
    try:
        bundle = load_bundle_json(bundle_dir)
    except BundleError as e:
        return fail(str(e))
    scenario = evaluation_sequence(a.seed, a.start, bundle)
    fps = 20.0
    print(f"demo: running {scenario.name} of seed {a.seed} (the evaluation's trial: bank pose {scenario.pose.family} "
          f"#0, {scenario.duration_s:g} s) through g1_sim --lockstep + g1_fsm --sync ...", flush=True)
    try:
        with ticking("demo: running the trial"):
            poses, rollout = record_poses(bundle_dir, bundle, scenario, fps, "cpp", build_dir)
    except CppBackendError as e:
        print(f"demo: {e}", file=sys.stderr)
        return 1
    cfg = ST.CriteriaCfg()
    t = trial_metrics(scenario, rollout, cfg)
    d = derived(rollout, cfg)
    falls = fall_times(rollout.t_s, d["fallen"])
    phases = []
    for w in steady_windows(scenario.commands, scenario.duration_s):
        if w.target[0] == 0.0:
            continue
        e = M.window_tracking_error(rollout.t_s, d["vel_b"], rollout.base_ang_vel_b, np.array(w.target), w.t0_s, w.t1_s,
                                    cfg.settle_s)
        phases.append({"phase": f"{w.mode} {w.target[0]:.1f} m/s, t {w.t0_s:.1f}-{w.t1_s:.1f} s", "cmd_vx": w.target[0],
                       "t0_s": w.t0_s, "t1_s": w.t1_s, "mean_vx_mps": e["mean_vx_mps"], "err_mps": e["err_mps"]})
    gate = M.gate_stats([d["gate"]], cfg.gate_threshold)
    metrics = {"bundle": bundle_info(bundle_dir, bundle), "backend": "cpp", "scenario": scenario.name, "seed": a.seed,
               "start_pose": {"family": scenario.pose.family, "index": 0}, "notice": notice, "trial": t,
               "falls_s": falls, "phases": phases, "gate": gate}
    report.write_metrics(out / "metrics.json", metrics)
    report.save_rollouts(out / "rollouts.npz", [rollout])
    timeline = report.plot_timeline(rollout, out / "timeline.png", cfg,
                                    f"{scenario.name}: {a.start} -> stand -> walk 1 m/s -> fast, run 2.5 m/s -> walk -> stop")
    video = None
    if not a.no_video:
        meshes = a.meshes or (str(DEFAULT_MESHES) if DEFAULT_MESHES.is_dir() else None)
        video = out / "demo.mp4"
        print(f"demo: drawing {len(poses)} frames at {a.width}x{a.height} into {video} "
              f"({'meshes' if meshes else 'collision shapes'}) ...", flush=True)
        write_video(poses, video, fps_of(bundle, fps), meshes, a.width, a.height, False, ROOT)
    context = (f"One trial, {scenario.name} of seed {a.seed}: the evaluation's own start (the first "
               f"{scenario.pose.family} pose of its held-out bank, its settle pushes), not one picked for how it goes. "
               + (f"How the policy does at its best and at its worst over every trial: the release evaluation "
                  f"({shown(bundle_dir / 'eval' / 'report.md')}, and the README's \"Where the shipped policies stand\")."
                  if (bundle_dir / "eval" / "report.md").is_file() else
                  "This bundle has no release evaluation (eval/report.md); tools/evaluate.py measures it over every trial."))
    lines = [f"# make demo: `{bundle['name']}` through g1_sim + g1_fsm", "", notice, "", context, "",
             "| metric | value |", "|---|---|",
             f"| stood up ({report.stand_rule(cfg, short=True)}) | {report._fmt(t['time_to_stand_s'] is not None)} |",
             f"| time to stand (s) | {report._fmt(t['time_to_stand_s'])} |",
             f"| fell, after having been up (s) | {', '.join(f'{x:.2f}' for x in falls) if falls else 'never'} |",
             f"| fell after standing for good at (s) | {report._fmt(t['fall_time_s']) if t['fall_time_s'] is not None else 'never'} |",
             f"| sequence success | {report._fmt(t['success'])} |",
             f"| top forward speed (m/s) | {report._fmt(t['max_speed_mps'])} |"]
    for ph in phases:
        lines.append(f"| {ph['phase']}: mean vx / error (m/s) | {report._fmt(ph['mean_vx_mps'])} / {report._fmt(ph['err_mps'])} |")
    lines.append(f"| share of time on the recovery branch | {report._fmt(gate['share_rec'])} |")
    lines += ["", f"![timeline]({timeline.name})", ""]
    if video:
        lines += [f"Video: [{video.name}]({video.name})", ""]
    (out / "report.md").write_text("\n".join(lines))
    print()
    print(f"demo: {context}")
    print("\n".join(x for x in lines if x.startswith("|")))
    print()
    print(f"demo: report {out / 'report.md'}")
    print(f"demo: metrics {out / 'metrics.json'}; timeline {timeline}")
    if video:
        print(f"demo: video {video}")
    return 0


def evaluation_sequence(seed: int, start: str, bundle: dict):
    """The full suite's sequence trial ``sequence_<start>_00`` of ``seed`` (nominal plant): the
    first pose of the bank family (the same draw as evaluate.py's bank, which is per family and
    index), the same trial seed, settle pushes and commands (``sdamp.eval.suites``)."""
    from sdamp.eval import suites
    from sdamp.eval.posebank import make_bank

    bank = make_bank(seed, suites.SUITES["full"].sequence_trials, families=tuple(suites.SEQUENCE_FAMILIES.values()))
    name = f"sequence_{start}_00"
    trials = suites.build_suite("full", seed, bundle["commands"]["normal"], bundle["commands"]["fast"], bank=bank)
    return next(s for s in trials if s.name == name)


def fall_times(t_s, fallen) -> list[float]:
    """Times (s) the robot went down after it had been up: each fallen sample after a not-fallen one."""
    import numpy as np

    f = np.asarray(fallen, dtype=bool)
    idx = np.flatnonzero(f[1:] & ~f[:-1]) + 1
    return [float(t_s[i]) for i in idx]


class ticking:
    """Context manager: prints ``what: still going after N s`` every 10 s while its block runs."""

    def __init__(self, what: str):
        import threading

        self.what, self.stop = what, threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        import time

        t0 = time.monotonic()
        while not self.stop.wait(10.0):
            print(f"{self.what}: still going after {time.monotonic() - t0:.0f} s", flush=True)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.thread.join()
        return False


def fps_of(bundle: dict, fps: float) -> float:
    """The video rate: the policy rate divided by a whole number of steps."""
    dt = float(bundle["timing"]["policy_dt_s"])
    return 1.0 / (max(1, int(round(1.0 / (fps * dt)))) * dt)


if __name__ == "__main__":
    sys.exit(main())
