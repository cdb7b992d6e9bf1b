"""scripts/g1_tmux.sh: g1_fsm, g1_sim and tools/fsm_watch.py in one tmux session in one network
namespace; a key sent to the g1_fsm pane reaches the plant (the status view shows the new state
and the plant's time). Runs only inside scripts/netns.sh (the script then stays in that one)."""

from __future__ import annotations

import os
import shutil
import subprocess
import time

import pytest

import bench_sim as harness
from sdamp import REPO_ROOT

pytestmark = [
    pytest.mark.skipif(not harness.in_netns(),
                       reason="LCM tests run inside scripts/netns.sh (private network namespace)"),
    pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed (make setup installs it)"),
]


def test_session_runs_the_stack_and_keys_reach_it(fixture_bundle_dir):
    sock = f"sdamp-test-{os.getpid()}"
    tmux = ["tmux", "-L", sock]

    def pane(i: int) -> str:
        return subprocess.run([*tmux, "capture-pane", "-p", "-t", f"g1:0.{i}"], capture_output=True,
                              text=True).stdout

    def wait(i: int, needle: str, timeout_s: float = 60.0) -> str:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            text = pane(i)
            if needle in text:
                return text
            time.sleep(0.2)
        raise AssertionError(f"pane {i} never showed {needle!r}:\n{pane(0)}\n---\n{pane(1)}\n---\n{pane(2)}")

    env = dict(os.environ, SDAMP_BUILD_DIR=str(harness.BUILD))
    r = subprocess.run([str(REPO_ROOT / "scripts" / "g1_tmux.sh"), "--detach", "--socket", sock, "--policy",
                        str(fixture_bundle_dir), "--scenario", "band"], capture_output=True, text=True, env=env,
                       timeout=60)
    try:
        assert r.returncode == 0, r.stderr
        wait(0, "| tick ")           # g1_fsm's status line
        wait(2, "g1_fsm: PASSIVE")   # the status view hears g1_fsm
        wait(2, "g1_sim: t ")        # ... and the plant
        subprocess.run([*tmux, "send-keys", "-t", "g1:0.0", "2"], check=True)
        wait(2, "g1_fsm: STAND")
        subprocess.run([*tmux, "send-keys", "-t", "g1:0.1", "w"], check=True)  # a robot key in the plant's pane
        wait(1, "'w' is a g1_fsm key")
    finally:
        subprocess.run([*tmux, "kill-server"], capture_output=True)
    r = subprocess.run([str(REPO_ROOT / "scripts" / "g1_tmux.sh"), "--policy", "/nonexistent"], capture_output=True,
                       text=True, env=env, timeout=60)
    assert r.returncode == 2 and "bundle.json" in r.stderr
