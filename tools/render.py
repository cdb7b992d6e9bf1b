"""Renders one evaluation scenario of a policy bundle to an MP4, offscreen on the CPU.

Usage:
    python tools/render.py --bundle DIR --scenario NAME --out FILE.mp4 [--meshes DIR]
                           [--backend python|cpp] [--seed S] [--fps F] [--width W --height H]

NAME is a scenario of tools/evaluate.py's suites (e.g. ``track_fast_vx+2.5_vy+0.0_wz+0.0``,
``recovery_prone_000``, ``sequence_supine_00``, ``push_30Ns_90deg``) or ``demo_supine`` /
``demo_prone`` (the make-demo sequence). ``--meshes`` draws the robot with the STL meshes
(the scene from tools/make_g1_mjcf.py --meshes); without it, the collision primitives. The
command given to the policy, the FSM state and the pelvis height are written on every frame.
MUJOCO_GL defaults to osmesa (egl also works). ``--backend cpp`` runs g1_sim + g1_fsm (inside a
private network namespace: the script re-executes itself under scripts/netns.sh).

Exit status 2 on bad arguments (unknown scenario, bad bundle, missing mesh folder).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("MUJOCO_GL", "osmesa")  # before mujoco is imported: CPU rendering


def fail(msg: str) -> int:
    print(f"render: {msg}", file=sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--bundle", required=True)
    p.add_argument("--scenario", required=True)
    p.add_argument("--out", required=True, help="output .mp4")
    p.add_argument("--meshes", help="STL mesh folder (e.g. ../shared/robots/g1_29dof/meshes)")
    p.add_argument("--backend", choices=("python", "cpp"), default="python")
    p.add_argument("--build-dir", help="build folder with g1_sim/g1_fsm (cpp backend)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--fps", type=float, default=25.0)
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--shadows", action="store_true", help="shadows and reflections (about 3x slower)")
    a = p.parse_args(argv)
    if not a.out.endswith(".mp4"):
        return fail(f"--out {a.out}: must end in .mp4")
    if a.meshes and not Path(a.meshes).is_dir():
        return fail(f"--meshes {a.meshes}: not a folder")
    if a.width < 16 or a.height < 16 or a.width % 8 or a.height % 8:
        return fail(f"--width/--height must be multiples of 8, >= 16 (got {a.width}x{a.height})")
    if a.backend == "cpp" and os.environ.get("SDAMP_IN_NETNS") != "1":
        netns = str(ROOT / "scripts" / "netns.sh")
        os.execv(netns, [netns, sys.executable, str(Path(__file__).resolve()), *argv])
    from sdamp.eval.video import ensure_gl
    ensure_gl()
    from sdamp.eval.policy import BundleError, load_bundle_json
    from sdamp.eval.suites import scenario_by_name
    try:
        bundle = load_bundle_json(a.bundle)
    except BundleError as e:
        return fail(str(e))
    try:
        scenario = scenario_by_name(a.scenario, a.seed, bundle["commands"]["normal"], bundle["commands"]["fast"])
    except ValueError as e:
        return fail(str(e))
    try:
        frames = render(a.bundle, bundle, scenario, Path(a.out), a.meshes, a.backend, a.build_dir, a.fps, a.width, a.height,
                        a.shadows)
    except ValueError as e:
        return fail(str(e))
    print(f"render: wrote {a.out} ({frames} frames, {a.fps:g} fps, scenario {scenario.name}, backend {a.backend})")
    return 0


def render(bundle_dir, bundle: dict, scenario, out: Path, meshes: str | None, backend: str = "python",
           build_dir: str | None = None, fps: float = 25.0, width: int = 640, height: int = 480,
           shadows: bool = False) -> int:
    """Runs ``scenario``, then draws the recorded poses into ``out``; returns the number of frames.

    Poses are recorded during the run and drawn after it: drawing takes longer than a control
    period on a CPU, and the cpp backend must not stall g1_fsm's 50 ms watchdog.
    """
    from sdamp.eval.video import record_poses, write_video
    poses, _ = record_poses(bundle_dir, bundle, scenario, fps, backend, build_dir)
    return write_video(poses, out, fps_of(bundle, fps), meshes, width, height, shadows, ROOT)


def fps_of(bundle: dict, fps: float) -> float:
    """The video rate actually used: the policy rate divided by a whole number of steps."""
    dt = float(bundle["timing"]["policy_dt_s"])
    return 1.0 / (max(1, int(round(1.0 / (fps * dt)))) * dt)


if __name__ == "__main__":
    sys.exit(main())
