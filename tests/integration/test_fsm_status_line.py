"""g1_fsm's operator view: the status line in a terminal (a pty), driven by key presses, with the
real g1_sim --lockstep as the plant; and the same line on stderr without a terminal.

Times that matter are the plant's (the line carries G1_SIM_TRUTH's sim time); wall-clock limits
are only there so a broken run fails instead of hanging. Runs only inside scripts/netns.sh."""

from __future__ import annotations

import os
import pty
import re
import select
import signal
import subprocess
import time

import pytest

import bench_sim as harness
from sdamp.robot import deploy

pytestmark = [
    pytest.mark.skipif(not harness.in_netns(),
                       reason="LCM tests run inside scripts/netns.sh (private network namespace)"),
    pytest.mark.skipif(not harness.FSM_BIN.exists(),
                       reason=f"{harness.FSM_BIN} not built (g1_fsm; set SDAMP_BUILD_DIR)"),
]

LINE_RE = re.compile(
    r"(?P<state>PASSIVE|STAND|POLICY|FAST|DAMP) fast(?P<fast>[+-]) ramp(?P<ramp>[+-]) "
    r"\| set (?P<set>\S+ \S+ \S+) \| cmd (?P<cmd>\S+ \S+ \S+) "
    r"\| meas (?:(?P<meas>\S+ \S+ \S+) t=(?P<t>[0-9.]+)s|n/a) "
    r"\| faults (?P<faults>\S+) \| tick (?P<tick>\d+) ")
RATE_VX = deploy.FSM_RATE_LIMIT[0]  # m/s^2: how fast the command follows the set point
TICK_S = 0.02


class PtyFsm:
    """g1_fsm --sync with stdin, stdout and stderr on a pseudo-terminal, as in a terminal window."""

    def __init__(self, bundle, url: str):
        master, slave = pty.openpty()
        os.set_blocking(master, False)
        self.master = master
        self.proc = subprocess.Popen([str(harness.FSM_BIN), "--sync", "--policy", str(bundle), "--lcm-url", url],
                                     stdin=slave, stdout=slave, stderr=slave, start_new_session=True)
        os.close(slave)
        self.out = ""
        self.t0 = time.monotonic()

    def read(self, timeout_s: float = 0.05) -> None:
        r, _, _ = select.select([self.master], [], [], timeout_s)
        if r:
            try:
                self.out += os.read(self.master, 65536).decode(errors="replace")
            except OSError:
                pass

    def press(self, keys: str) -> None:
        os.write(self.master, keys.encode())

    def status(self):
        """The newest complete status line (a redraw ends where the next \\r or \\n starts)."""
        parts = re.split(r"[\r\n]", self.out)
        for part in reversed(parts[:-1]):
            m = LINE_RE.search(part)
            if m:
                return m
        return None

    def wait(self, pred, what: str, timeout_s: float = 60.0):
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            self.read()
            m = self.status()
            if m is not None and pred(m):
                return m
        raise AssertionError(f"status line never showed {what}; last line: "
                             f"{self.status().group(0) if self.status() else None!r}\n{self.out[-3000:]!r}")

    def close(self) -> str:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.read(0.2)
        os.close(self.master)
        return self.out


def floats(s: str) -> list[float]:
    return [float(v) for v in s.split()]


def test_status_line_follows_the_keys_in_a_terminal(fixture_bundle_dir):
    url = harness.lcm_url(7931)
    plant = harness.start_plant(url, "--lockstep", "--scenario", "band")
    fsm = PtyFsm(fixture_bundle_dir, url)
    try:
        m = fsm.wait(lambda m: m["state"] == "PASSIVE" and m["t"] is not None and int(m["tick"]) > 5,
                     "PASSIVE with the plant's sim time")
        assert m["faults"] == "none" and floats(m["set"]) == [0, 0, 0]
        assert "keys: 1 passive" in fsm.out  # the help line at start-up

        fsm.press("2")
        fsm.wait(lambda m: m["state"] == "STAND", "STAND after 2")
        fsm.press("3")
        m = fsm.wait(lambda m: m["state"] == "POLICY", "POLICY after 3")
        t_press = float(m["t"])  # the keys below reach g1_fsm no earlier than this plant time
        fsm.press("w" * 5)
        m = fsm.wait(lambda m: floats(m["set"])[0] == pytest.approx(0.5), "set point vx 0.50 after five w")
        m = fsm.wait(lambda m: floats(m["cmd"])[0] == pytest.approx(0.5), "command vx 0.50 (rate limited)")
        # The command follows at the rate limit, in plant time: 0.5 m/s takes 0.5 / rate seconds.
        assert float(m["t"]) - t_press >= 0.5 / RATE_VX - TICK_S, m.group(0)

        fsm.press("f")
        fsm.wait(lambda m: m["state"] == "FAST" and m["fast"] == "+", "FAST with fast+ after f")
        fsm.press("w" * 10)
        fsm.wait(lambda m: floats(m["set"])[0] == pytest.approx(1.5), "set point vx 1.50 after ten more w")

        fsm.press("x")
        fsm.wait(lambda m: m["state"] == "DAMP" and "ESTOP" in m["faults"], "DAMP with fault ESTOP after x")
        fsm.press("3")
        fsm.wait(lambda m: "in DAMP: press 1 for PASSIVE, then 3 for POLICY" in fsm.out, "the refusal's hint")
        fsm.press("S")
        fsm.wait(lambda m: "'S' is a g1_sim key" in fsm.out, "the wrong-terminal hint for S")
        fsm.press("1")
        fsm.wait(lambda m: m["state"] == "PASSIVE" and m["faults"] == "none", "PASSIVE after 1, faults cleared")
    finally:
        out = fsm.close()
        wall_s = time.monotonic() - fsm.t0
        plant.send_signal(signal.SIGTERM)
        plant.wait(timeout=10)
    # Redrawn in place (carriage return + erase to end of line), never more than 10 times a second.
    assert "\x1b[K" in out
    redraws = len(re.findall(r"\r[^\r\n]*\| tick \d+", out))
    assert redraws >= 5
    assert redraws <= 10 * wall_s + 2, (redraws, wall_s)  # + the first draw and the one at exit
    # Every status line fits one line: no newline inside a redraw.
    for seg in out.split("\r"):
        if "| tick " in seg:
            assert "\n" not in seg.split("| tick ")[0]


def test_without_a_terminal_the_same_line_goes_to_stderr(fixture_bundle_dir, tmp_path):
    url = harness.lcm_url(7932)
    plant = harness.start_plant(url, "--lockstep", "--scenario", "band")
    err = tmp_path / "fsm.err"
    with err.open("w") as f:
        fsm = subprocess.Popen([str(harness.FSM_BIN), "--sync", "--no-keyboard", "--policy", str(fixture_bundle_dir),
                                "--lcm-url", url], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=f)
        try:
            end = time.monotonic() + 60
            lines = []
            while time.monotonic() < end and len(lines) < 2:
                time.sleep(0.2)
                lines = [ln for ln in err.read_text().splitlines() if ln.startswith("g1_fsm: status: ")]
        finally:
            fsm.send_signal(signal.SIGTERM)
            fsm.wait(timeout=10)
            plant.send_signal(signal.SIGTERM)
            plant.wait(timeout=10)
    text = err.read_text()
    assert len(lines) >= 2, text
    assert "\x1b" not in text and "\r" not in text
    m = LINE_RE.search(lines[-1])
    assert m and m["state"] == "PASSIVE" and m["t"] is not None, lines[-1]
