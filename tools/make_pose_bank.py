"""Make the evaluation's held-out start-pose bank (``sdamp.eval.posebank``, docs/eval.md).

    python tools/make_pose_bank.py --seed 2000000 [--per-family 25] [--out out/pose_bank_2000000.json]
                                   [--png out/pose_bank_2000000.png] [--sheet-index 0]

--seed must be an evaluation seed (``sdamp.robot.seeds.EVAL_SEED_SETS``: dev or release). Prints
the poses and the redraws of each family and the time it took; --png also writes a contact sheet
(pose --sheet-index of each family, collision geoms, rendered on the CPU). Exit 2 on a bad
argument.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROGRESS_AFTER_S = 10.0
PROGRESS_EVERY_S = 5.0


def contact_sheet(poses, out: Path, index: int, size: tuple[int, int] = (320, 240)) -> Path:
    """One rendered image of pose ``index`` of each family (the evaluation's scene, collision
    geoms), four to a row, labelled, as a PNG. MUJOCO_GL must be set before mujoco is imported
    (``sdamp.eval.video.ensure_gl``)."""
    import mujoco
    import numpy as np
    from PIL import Image

    from sdamp.envs.startpose import set_pose
    from sdamp.eval.posebank import default_model
    from sdamp.eval.video import overlay
    from sdamp.robot import g1

    model = default_model()
    data = mujoco.MjData(model)
    pelvis = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, g1.BASE_BODY)
    w, h = size
    renderer = mujoco.Renderer(model, height=h, width=w)
    cam = mujoco.MjvCamera()
    cam.distance, cam.azimuth, cam.elevation = 2.2, 135.0, -20.0
    chosen = [p for p in poses if p.index == index]
    tiles = []
    for p in chosen:
        set_pose(model, data, p.base_pos_w, p.base_quat_wxyz, p.joint_pos)
        cam.lookat[:] = (data.xpos[pelvis][0], data.xpos[pelvis][1], 0.35)
        renderer.update_scene(data, camera=cam)
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        tiles.append(overlay(renderer.render(), [f"{p.family} #{p.index}", f"pelvis z {p.base_pos_w[2]:.2f} m"]))
    renderer.close()
    cols = 4
    rows = (len(tiles) + cols - 1) // cols
    sheet = np.zeros((rows * h, cols * w, 3), dtype=np.uint8)
    for k, tile in enumerate(tiles):
        r, c = divmod(k, cols)
        sheet[r * h:(r + 1) * h, c * w:(c + 1) * w] = tile
    out.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(sheet).save(out)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seed", type=int, required=True, help="evaluation seed (dev or release set)")
    p.add_argument("--per-family", type=int, default=25, help="poses per family (default %(default)s)")
    p.add_argument("--out", type=Path, default=None, help="bank JSON (default out/pose_bank_<seed>.json)")
    p.add_argument("--png", type=Path, default=None, help="contact sheet PNG (optional)")
    p.add_argument("--sheet-index", type=int, default=0, help="pose index of each family on the sheet (default 0)")
    args = p.parse_args(argv)

    if args.png is not None:
        from sdamp.eval.video import ensure_gl
        ensure_gl()
    from sdamp.eval import posebank

    try:
        posebank.check_eval_seed(args.seed, "--seed")
    except ValueError as e:
        print(f"make_pose_bank: {e}", file=sys.stderr)
        return 2
    if args.per_family < 1:
        print(f"make_pose_bank: --per-family {args.per_family} must be >= 1", file=sys.stderr)
        return 2
    if not 0 <= args.sheet_index < args.per_family:
        print(f"make_pose_bank: --sheet-index {args.sheet_index} must be in [0, --per-family)", file=sys.stderr)
        return 2
    out = args.out if args.out is not None else ROOT / "out" / f"pose_bank_{args.seed}.json"

    t0 = time.monotonic()
    shown = [t0 + PROGRESS_AFTER_S]

    def progress(done: int, total: int) -> None:
        now = time.monotonic()
        if now >= shown[0]:
            print(f"make_pose_bank: {done}/{total} poses, {now - t0:.0f} s", flush=True)
            shown[0] = now + PROGRESS_EVERY_S

    try:
        poses = posebank.make_bank(args.seed, args.per_family, progress=progress)
    except FileNotFoundError as e:
        print(f"make_pose_bank: {e}", file=sys.stderr)
        return 1
    elapsed = time.monotonic() - t0
    posebank.save_bank(out, poses, args.seed)
    print(f"make_pose_bank: seed {args.seed} ({posebank.seed_set(args.seed)}), {len(poses)} poses in {elapsed:.1f} s")
    for family in posebank.FAMILIES:
        fam = [q for q in poses if q.family == family]
        print(f"  {family:12s} {len(fam):4d} poses, {sum(q.redraws for q in fam):4d} redraws")
    print(f"make_pose_bank: wrote {out} ({out.stat().st_size} bytes)")
    if args.png is not None:
        sheet = contact_sheet(poses, args.png, args.sheet_index)
        print(f"make_pose_bank: wrote {sheet}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
