"""g1_sim's viewer under Xvfb (a virtual X display, Debian's xvfb, installed by make setup): the real
g1_sim --viewer draws the standing robot and its overlay, and the frame it writes (--screenshot)
is checked against simple expectations: the robot's grey pixels in the middle of the picture,
the overlay's white text on its dark box at the top left, and that overlay changing when a real
g1_fsm publishes G1_FSM_STATUS. Runs only inside scripts/netns.sh."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import bench_sim as harness

pytestmark = [
    pytest.mark.skipif(not harness.in_netns(),
                       reason="LCM tests run inside scripts/netns.sh (private network namespace)"),
    pytest.mark.skipif(shutil.which("Xvfb") is None,
                       reason="Xvfb is not installed (Debian package xvfb; `make setup` installs it)"),
]

W, H = 640, 360


@pytest.fixture(scope="module")
def display():
    """A private Xvfb display; its number comes back on a pipe (-displayfd), so none is guessed."""
    r, w = os.pipe()
    proc = subprocess.Popen(["Xvfb", "-displayfd", str(w), "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
                            pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(w)
    with os.fdopen(r) as f:
        number = f.readline().strip()
    assert number, "Xvfb did not start"
    yield f":{number}"
    proc.terminate()
    proc.wait(timeout=10)


def read_ppm(path: Path) -> np.ndarray:
    data = path.read_bytes()
    parts = data.split(maxsplit=4)
    assert parts[0] == b"P6" and parts[3] == b"255", parts[:4]
    w, h = int(parts[1]), int(parts[2])
    return np.frombuffer(parts[4], dtype=np.uint8, count=w * h * 3).reshape(h, w, 3)


def screenshot(display: str, out: Path, url: str, with_fsm_bundle: Path | None) -> tuple[np.ndarray, str]:
    fsm = None
    if with_fsm_bundle is not None:
        fsm = subprocess.Popen([str(harness.FSM_BIN), "--no-keyboard", "--policy", str(with_fsm_bundle),
                                "--lcm-url", url], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    try:
        env = dict(os.environ, DISPLAY=display)
        r = subprocess.run([str(harness.SIM_BIN), "--viewer", "--realtime", "--scenario", "stand", "--duration", "1.5",
                            "--no-keyboard", "--width", str(W), "--height", str(H), "--lcm-url", url,
                            "--screenshot", str(out)], env=env, stdin=subprocess.DEVNULL,
                           capture_output=True, text=True, timeout=120)
    finally:
        if fsm is not None:
            fsm.terminate()
            fsm.wait(timeout=10)
    assert r.returncode == 0, r.stderr
    assert "viewer on" in r.stderr, r.stderr
    return read_ppm(out), r.stderr


def test_viewer_draws_the_robot_and_the_overlay(display, tmp_path, fixture_bundle_dir):
    img, err = screenshot(display, tmp_path / "alone.ppm", harness.lcm_url(7951), None)
    assert img.shape == (H, W, 3)
    rgb = img.astype(int)
    # The robot (collision capsules, rgba 0.6 0.6 0.7): bright grey pixels, in the middle, where the
    # follow camera keeps the pelvis; the floor's checker is blue (b well above r), the sky black.
    def is_grey(px):
        return (px.min(axis=-1) > 100) & (px.max(axis=-1) < 235) & (px.max(axis=-1) - px.min(axis=-1) < 50)

    mid = rgb[H // 4: 3 * H // 4, W // 3: 2 * W // 3]
    grey = is_grey(mid)
    assert grey.sum() > 500, f"no robot in the middle of the frame ({grey.sum()} grey pixels)"
    # The sides, below the top overlay and above the bottom one (the key hint).
    edge = np.concatenate([rgb[H // 3: H - 40, : W // 8].reshape(-1, 3), rgb[H // 3: H - 40, -W // 8:].reshape(-1, 3)])
    edge_grey = is_grey(edge)
    assert edge_grey.sum() < 0.2 * grey.sum(), "grey everywhere: not a robot in the middle"
    # The overlay: white text on a dark box at the top left.
    box = rgb[: H // 5, : W // 2]
    white = (box.min(axis=2) > 200).sum()
    dark = (box.max(axis=2) < 40).sum()
    assert white > 200, f"no overlay text ({white} white pixels)"
    assert dark > 0.3 * box.shape[0] * box.shape[1], "no overlay box"
    assert "viewer: " in err and " frames" in err

    # With a real g1_fsm on the bus the overlay shows its state (other text: other pixels there).
    img2, _ = screenshot(display, tmp_path / "with_fsm.ppm", harness.lcm_url(7952), fixture_bundle_dir)
    top2 = img2.astype(int)[: H // 5, : W // 2]
    assert (np.abs(top2 - box).max(axis=2) > 100).sum() > 100, "the overlay did not change with G1_FSM_STATUS"
    shutil.copy(tmp_path / "with_fsm.ppm", Path(os.environ.get("SDAMP_VIEWER_SHOT", tmp_path / "shot.ppm")))


def test_viewer_without_a_display_exits_2_saying_why(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    r = subprocess.run([str(harness.SIM_BIN), "--viewer", "--duration", "0.1", "--no-keyboard"], env=env,
                       stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert "--viewer" in r.stderr and "display" in r.stderr, r.stderr
    r = subprocess.run([str(harness.SIM_BIN), "--screenshot", str(tmp_path / "x.ppm")], stdin=subprocess.DEVNULL,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--screenshot needs --viewer" in r.stderr, r.stderr
