"""`make demo`: the unified policy through the C++ deploy stack on the paper's sequence.

Picks the policy: the shipped one (policies/g1_unified/) if it exists, else the newest exported
bundle under runs/ (any folder with a bundle.json), else a fixture made on the spot by
tools/make_fixture_bundle.py (a random MLP: it will not get up; the demo then shows the
machinery, not a skill) and says which. Runs g1_sim --lockstep and g1_fsm --sync (inside a
private network namespace) on supine -> get up -> walk 1 m/s -> fast mode, run 2.5 m/s -> walk ->
stop, prints a short metrics table and writes into out/demo/: metrics.json, report.md, the
timeline plot and demo.mp4 (offscreen MuJoCo on the CPU).

Usage: python tools/demo.py [--out DIR] [--bundle DIR] [--start supine|prone] [--seed S]
                            [--no-video] [--meshes DIR] [--build-dir DIR]
Exit status 2 when something it needs is missing (it names it), 1 if the deploy stack fails.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("MUJOCO_GL", "osmesa")  # before mujoco is imported: CPU rendering

SHIPPED = ROOT / "policies" / "g1_unified"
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


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default=str(ROOT / "out" / "demo"))
    p.add_argument("--bundle", help="use this bundle instead of the automatic choice")
    p.add_argument("--start", choices=("supine", "prone"), default="supine")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-video", action="store_true")
    p.add_argument("--meshes", help=f"STL folder for the video (default {DEFAULT_MESHES} if present)")
    p.add_argument("--build-dir", help="build folder with g1_sim and g1_fsm (default $SDAMP_BUILD_DIR or build/)")
    a = p.parse_args(argv)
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
    from sdamp.eval.suites import demo_scenario, steady_windows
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
    scenario = demo_scenario(a.seed, a.start)
    fps = 20.0
    print(f"demo: running {scenario.name} ({scenario.duration_s:g} s) through g1_sim --lockstep + g1_fsm --sync ...")
    try:
        poses, rollout = record_poses(bundle_dir, bundle, scenario, fps, "cpp", build_dir)
    except CppBackendError as e:
        print(f"demo: {e}", file=sys.stderr)
        return 1
    cfg = ST.CriteriaCfg()
    t = trial_metrics(scenario, rollout, cfg)
    d = derived(rollout, cfg)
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
               "notice": notice, "trial": t, "phases": phases, "gate": gate}
    report.write_metrics(out / "metrics.json", metrics)
    report.save_rollouts(out / "rollouts.npz", [rollout])
    timeline = report.plot_timeline(rollout, out / "timeline.png", cfg,
                                    f"{scenario.name}: {a.start} -> stand -> walk 1 m/s -> fast, run 2.5 m/s -> walk -> stop")
    video = None
    if not a.no_video:
        meshes = a.meshes or (str(DEFAULT_MESHES) if DEFAULT_MESHES.is_dir() else None)
        video = out / "demo.mp4"
        print(f"demo: drawing {len(poses)} frames into {video} ({'meshes' if meshes else 'collision shapes'}) ...")
        write_video(poses, video, fps_of(bundle, fps), meshes, 320, 240, False, ROOT)
    lines = [f"# make demo: `{bundle['name']}` through g1_sim + g1_fsm", "", notice, "",
             "| metric | value |", "|---|---|",
             f"| stood up ({report.stand_rule(cfg, short=True)}) | {report._fmt(t['time_to_stand_s'] is not None)} |",
             f"| time to stand (s) | {report._fmt(t['time_to_stand_s'])} |",
             f"| fell after standing at (s) | {report._fmt(t['fall_time_s'])} |",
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
    print("\n".join(x for x in lines if x.startswith("|")))
    print()
    print(f"demo: report {out / 'report.md'}")
    print(f"demo: metrics {out / 'metrics.json'}; timeline {timeline}")
    if video:
        print(f"demo: video {video}")
    return 0


def fps_of(bundle: dict, fps: float) -> float:
    """The video rate: the policy rate divided by a whole number of steps."""
    dt = float(bundle["timing"]["policy_dt_s"])
    return 1.0 / (max(1, int(round(1.0 / (fps * dt)))) * dt)


if __name__ == "__main__":
    sys.exit(main())
