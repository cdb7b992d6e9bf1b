"""Offscreen MuJoCo video of a trial with the command and the FSM state written on each frame.

Rendering runs on the CPU: MUJOCO_GL must be ``egl`` or ``osmesa`` before mujoco is imported
(``ensure_gl`` sets osmesa unless the caller chose). Frames come from a render model (the
collision scene, or the visual scene with the STL meshes) posed from the simulation's qpos (python
backend) or from g1_sim's ground truth and joint angles (cpp backend).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from sdamp.eval.fsm_states import NAMES as FSM_NAMES
from sdamp.robot import g1


def ensure_gl() -> str:
    """Sets MUJOCO_GL to osmesa if unset (must run before the first ``import mujoco``)."""
    if "mujoco" in sys.modules and "MUJOCO_GL" not in os.environ:
        raise RuntimeError("video: set MUJOCO_GL (egl or osmesa) before importing mujoco")
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    if os.environ["MUJOCO_GL"] == "osmesa":
        os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    return os.environ["MUJOCO_GL"]


def visual_scene(meshes: Path, work_dir: Path, repo_root: Path) -> Path:
    """The scene with visual meshes: assets/g1/scene_visual.xml if the model tool wrote it there,
    else written into ``work_dir`` by ``tools/make_g1_mjcf.py --meshes DIR --out work_dir``."""
    committed = repo_root / "assets" / "g1" / "scene_visual.xml"
    if committed.is_file():
        return committed
    work_dir.mkdir(parents=True, exist_ok=True)
    r = subprocess.run([sys.executable, str(repo_root / "tools" / "make_g1_mjcf.py"), "--meshes", str(meshes),
                        "--out", str(work_dir)], capture_output=True, text=True)
    if r.returncode != 0:
        raise ValueError(f"--meshes {meshes}: tools/make_g1_mjcf.py failed: {r.stderr.strip()}")
    return work_dir / "scene_visual.xml"


class VideoWriter:
    """Renders posed frames of ``model_path`` and writes an H.264 MP4 (imageio-ffmpeg).

    Args:
        model_path: MJCF used for drawing only (same joints as the simulated model).
        out_file: .mp4 path.
        fps: frames per second of the video; ``every`` = policy steps per frame is chosen by the
            caller.
        width, height: pixels.
        shadows: draw shadows and reflections (about 3x slower on a CPU renderer).
    """

    def __init__(self, model_path: Path, out_file: Path, fps: float, width: int = 640, height: int = 480,
                 shadows: bool = False):
        ensure_gl()
        import imageio.v2 as imageio
        import mujoco
        self.mj = mujoco
        self.model = mujoco.MjModel.from_xml_path(str(model_path))
        self.model.vis.global_.offwidth = max(self.model.vis.global_.offwidth, width)
        self.model.vis.global_.offheight = max(self.model.vis.global_.offheight, height)
        self.data = mujoco.MjData(self.model)
        self.renderer = mujoco.Renderer(self.model, height=height, width=width)
        self.cam = mujoco.MjvCamera()
        self.cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        self.cam.trackbodyid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, g1.BASE_BODY)
        if self.cam.trackbodyid < 0:
            raise ValueError(f"{model_path}: no body {g1.BASE_BODY!r} for the tracking camera")
        self.cam.distance = 3.0
        self.cam.azimuth = 135.0
        self.cam.elevation = -15.0
        self.out_file = Path(out_file)
        self.out_file.parent.mkdir(parents=True, exist_ok=True)
        self.writer = imageio.get_writer(str(self.out_file), fps=fps, codec="libx264", quality=7,
                                         macro_block_size=8, ffmpeg_log_level="error")
        self.frames = 0
        self.shadows = shadows
        self.opt = mujoco.MjvOption()
        if np.any((self.model.geom_group == 1) & (self.model.geom_type == mujoco.mjtGeom.mjGEOM_MESH)):
            self.opt.geomgroup[2] = 0  # visual meshes present: hide the collision primitives

    def joint_qpos_adr(self, joint_names) -> np.ndarray:
        """qpos index of each named hinge joint in the render model."""
        ids = [self.mj.mj_name2id(self.model, self.mj.mjtObj.mjOBJ_JOINT, n) for n in joint_names]
        missing = [n for n, i in zip(joint_names, ids) if i < 0]
        if missing:
            raise ValueError(f"render model has no joints {missing}")
        return np.array([self.model.jnt_qposadr[i] for i in ids])

    def frame(self, base_pos_w, base_quat_wxyz, q, q_adr, lines: list[str]) -> None:
        """Poses the render model (free joint + hinge angles at q_adr), draws, writes text, appends."""
        d = self.data
        d.qpos[0:3] = base_pos_w
        d.qpos[3:7] = base_quat_wxyz
        d.qpos[q_adr] = q
        self.mj.mj_forward(self.model, d)
        self.renderer.update_scene(d, camera=self.cam, scene_option=self.opt)
        if not self.shadows:
            # Software GL: shadows and the floor reflection cost 3x the frame time.
            self.renderer.scene.flags[self.mj.mjtRndFlag.mjRND_SHADOW] = 0
            self.renderer.scene.flags[self.mj.mjtRndFlag.mjRND_REFLECTION] = 0
        img = self.renderer.render()
        self.writer.append_data(overlay(img, lines))
        self.frames += 1

    def close(self) -> None:
        self.writer.close()
        self.renderer.close()


def overlay(img: np.ndarray, lines: list[str]) -> np.ndarray:
    """Text lines in the top-left corner on a dark box, the font sized to the frame (a line is
    1/36 of its height, at least 11 px). img: (H, W, 3) uint8."""
    from PIL import Image, ImageDraw, ImageFont
    im = Image.fromarray(img)
    dr = ImageDraw.Draw(im)
    size = max(11, img.shape[0] // 36)
    font = ImageFont.load_default(size=size)
    step = int(size * 1.3)
    w = max((dr.textlength(s, font=font) for s in lines), default=0)
    dr.rectangle([4, 4, 12 + w, 10 + step * len(lines)], fill=(0, 0, 0))
    for i, s in enumerate(lines):
        dr.text((8, 6 + step * i), s, fill=(255, 255, 255), font=font)
    return np.asarray(im)


def heading_vx(base_lin_vel_w, base_quat_wxyz) -> float:
    """Forward speed of the pelvis in its heading frame (yaw only), m/s."""
    w, x, y, z = (float(v) for v in base_quat_wxyz)
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return float(np.cos(yaw) * base_lin_vel_w[0] + np.sin(yaw) * base_lin_vel_w[1])


def caption(name: str, t_s: float, cmd, fsm_state: int, height_m: float, meas_vx: float | None = None) -> list[str]:
    """The overlay text of one frame: scenario and time, FSM state and command, the measured
    forward speed (heading frame) when given, pelvis height."""
    lines = [f"{name}  t = {t_s:5.2f} s",
             f"state {FSM_NAMES.get(int(fsm_state), str(fsm_state))}   cmd vx {cmd[0]:+.2f} m/s  vy {cmd[1]:+.2f}  wz {cmd[2]:+.2f} rad/s"]
    if meas_vx is not None:
        lines.append(f"measured vx {meas_vx:+.2f} m/s")
    return lines + [f"pelvis height {height_m:.2f} m"]


def record_poses(bundle_dir, bundle: dict, scenario, fps: float, backend: str = "python", build_dir=None):
    """Runs ``scenario`` on a backend and keeps one pose per video frame.

    Returns:
        (poses, rollout): poses is a list of (base_pos_w (3,), base_quat_wxyz (4,), q (29,) motor
        order, caption lines); rollout is the backend's Rollout of the trial.
    """
    policy_dt = float(bundle["timing"]["policy_dt_s"])
    every = max(1, int(round(1.0 / (fps * policy_dt))))
    poses: list = []
    step = {"k": 0}
    if backend == "python":
        from sdamp.eval.backend_python import PythonBackend
        be = PythonBackend(bundle_dir, bundle)

        def on_step(d, info):
            if step["k"] % every == 0:
                poses.append((d.qpos[0:3].copy(), d.qpos[3:7].copy(), d.qpos[be.qadr].copy(),
                              caption(scenario.name, info["t_s"], info["cmd"], info["fsm_state"], d.qpos[2],
                                      heading_vx(d.qvel[0:3], d.qpos[3:7]))))
            step["k"] += 1

        rollout = be.run(scenario, on_step=on_step)
    elif backend == "cpp":
        from sdamp.eval.backend_cpp import CppBackend

        def on_step(_, info):
            if info["t_s"] == 0.0:  # a trial started over after a stale-state fault: drop the old frames
                poses.clear()
                step["k"] = 0
            if step["k"] % every == 0:
                tr, st = info["truth"], info["state"]
                poses.append((np.array(tr.base_pos_w), np.array(tr.base_quat_wxyz), np.array(st.q),
                              caption(scenario.name, info["t_s"], info["cmd"], info["fsm_state"], tr.base_pos_w[2],
                                      heading_vx(tr.base_lin_vel_w, tr.base_quat_wxyz))))
            step["k"] += 1

        with CppBackend(bundle_dir, bundle, build_dir=build_dir) as be:
            rollout = be.run(scenario, on_step=on_step)
    else:
        raise ValueError(f"backend {backend!r}: python or cpp")
    return poses, rollout


def write_video(poses: list, out: Path, fps: float, meshes: str | None, width: int, height: int, shadows: bool,
                repo_root: Path, progress: bool = True) -> int:
    """Draws recorded poses into an MP4 (visual meshes when ``meshes`` is a folder). Returns frames."""
    import shutil
    import tempfile

    from tqdm import tqdm

    tmp = Path(tempfile.mkdtemp(prefix="sdamp_render_"))
    try:
        model = visual_scene(Path(meshes), tmp, repo_root) if meshes else repo_root / "assets" / "g1" / "scene.xml"
        vw = VideoWriter(model, out, fps=fps, width=width, height=height, shadows=shadows)
        adr = vw.joint_qpos_adr(g1.JOINT_NAMES)
        import sys
        import time
        tty = sys.stderr.isatty()
        last = t0 = time.monotonic()
        for k, (pos, quat, q, lines) in enumerate(tqdm(poses, desc="render", unit="frame",
                                                        disable=None if progress else True, dynamic_ncols=True)):
            vw.frame(pos, quat, q, adr, lines)
            if progress and not tty and time.monotonic() - last >= 10.0:  # tqdm draws nothing without a terminal
                last = time.monotonic()
                print(f"render: {k + 1}/{len(poses)} frames after {last - t0:.0f} s", file=sys.stderr, flush=True)
        vw.close()
        return vw.frames
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
