"""Real-time factor of g1_sim at its default physics step: the plant alone (--freerun) and in lockstep
with g1_fsm --sync attached (the end-to-end loop), side by side; the last line is the lockstep
real-time factor with g1_fsm (goal >= 5x).

Both runs hang the robot from the elastic band in the STAND pose (no floor contact, same physics
load): the plant alone holds one STAND command (g1.py gains, --command-timeout 1e9), the attached
run gets it from g1_fsm every 20 ms, so the ratio isolates what lockstep costs (LCM round trip,
g1_fsm's tick, the Python-free loop). A third line is the attached run after the band
is taken off, standing on the floor. Each number is g1_sim's own count: simulated time since its
first command (or start) over wall time.

LCM traffic must stay on this machine, so the script re-runs itself inside scripts/netns.sh.
Also a small harness (Bus, start_plant, start_fsm, ...) for tests/integration.

Each configuration runs --repeats times and keeps the best (the development machine is shared).

Usage: python tools/bench_sim.py [--sim-seconds S] [--dt S] [--repeats N] [--policy BUNDLE_DIR]
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from sdamp import REPO_ROOT as ROOT, cmake_build
from sdamp.robot import deploy

BUILD = cmake_build.build_dir()

SIM_BIN = BUILD / "cpp" / "sim" / "g1_sim"
FSM_BIN = BUILD / "cpp" / "fsm" / "g1_fsm"
PYTHON = ROOT / ".venv" / "bin" / "python"
RTF_RE = re.compile(r"real-time factor ([0-9.]+) \(([0-9.]+) since the first command\)")


def in_netns() -> bool:
    """True inside scripts/netns.sh (a private network namespace: multicast stays on lo)."""
    return os.environ.get("SDAMP_IN_NETNS") == "1"


def lcm_url(port: int) -> str:
    """LCM URL on the default group with a per-run port, ttl 0."""
    return f"udpm://239.255.76.67:{port}?ttl=0"


class Bus:
    """One LCM instance that decodes and keeps every message of the channels it listens to.

    `msgs[channel]` is a list of (wall time s from time.monotonic(), decoded message, raw bytes).
    """

    def __init__(self, url: str):
        import lcm

        self.lc = lcm.LCM(url)
        self.msgs: dict[str, list] = {}

    def listen(self, channel: str, cls) -> None:
        self.msgs.setdefault(channel, [])

        def handler(_chan, data, cls=cls, store=self.msgs[channel]):
            store.append((time.monotonic(), cls.decode(data), bytes(data)))

        self.lc.subscribe(channel, handler)

    def publish(self, channel: str, msg) -> None:
        self.lc.publish(channel, msg.encode())

    def last(self, channel: str):
        lst = self.msgs.get(channel) or []
        return lst[-1][1] if lst else None

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.lc.handle_timeout(max(1, int(1000 * (end - time.monotonic()))))

    def wait(self, pred, timeout_s: float) -> bool:
        """Handles messages until pred() is true (returns True) or timeout_s passes (False)."""
        end = time.monotonic() + timeout_s
        while not pred():
            left = end - time.monotonic()
            if left <= 0:
                return False
            self.lc.handle_timeout(max(1, min(20, int(1000 * left))))
        return True


def start_plant(url: str, *args: str, stderr=subprocess.PIPE) -> subprocess.Popen:
    """Starts g1_sim (headless, no keyboard) on url with extra args."""
    cmd = [str(SIM_BIN), "--headless", "--no-keyboard", "--lcm-url", url, *args]
    return subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=stderr,
                            text=True)


def start_fsm(url: str, bundle: Path, *args: str) -> subprocess.Popen:
    """Starts g1_fsm --sync --no-keyboard with a policy bundle on url."""
    cmd = [str(FSM_BIN), "--sync", "--no-keyboard", "--policy", str(bundle), "--lcm-url", url, *args]
    return subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)


def make_fixture_bundle(out: Path) -> Path:
    """Writes a fixture policy bundle with tools/make_fixture_bundle.py; returns its folder."""
    subprocess.run([str(PYTHON if PYTHON.exists() else sys.executable),
                    str(ROOT / "tools" / "make_fixture_bundle.py"), "--out", str(out)],
                   check=True, stdout=subprocess.DEVNULL)
    return out


def stop(proc: subprocess.Popen, timeout_s: float = 5.0) -> str:
    """SIGINT, wait, return stderr (kill after timeout_s)."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    return err or ""


def operator_msg(seq: int, request_state: int = 0, estop: bool = False):
    g1lcm = cmake_build.lcm_types()

    m = g1lcm.operator_t()
    m.utime = time.monotonic_ns() // 1000
    m.seq = seq
    m.request_state = request_state
    m.fast_mode = g1lcm.operator_t.FAST_NO_CHANGE
    m.estop = estop
    return m


def control_msg(seq: int, action: int, impulse=(0.0, 0.0, 0.0), seed: int = 0, band_lower_m: float = 0.0):
    g1lcm = cmake_build.lcm_types()

    m = g1lcm.sim_control_t()
    m.utime = time.monotonic_ns() // 1000
    m.seq = seq
    m.action = action
    m.push_impulse_w = list(impulse)
    m.seed = seed
    m.band_lower_m = band_lower_m
    return m


def parse_rtf(stderr: str) -> tuple[float, float]:
    """(real-time factor over the whole run, since the first command) from g1_sim's summary."""
    m = RTF_RE.search(stderr)
    if not m:
        raise RuntimeError(f"no real-time factor in g1_sim's output:\n{stderr}")
    return float(m.group(1)), float(m.group(2))


def stand_command(seq: int):
    """g1.py's STAND gains at the default pose, motor order (the robot's LCM order)."""
    g1lcm = cmake_build.lcm_types()
    from sdamp.robot import g1

    c = g1lcm.low_cmd_t()
    c.seq = seq
    c.q_des = [float(x) for x in g1.DEFAULT_JOINT_POS]
    c.dq_des = [0.0] * 29
    c.kp = [float(x) for x in g1.STAND_KP]
    c.kd = [float(x) for x in g1.STAND_KD]
    c.tau_ff = [0.0] * 29
    return c


def bench_alone(sim_s: float, dt: float, port: int) -> float:
    """--freerun on the band holding one STAND command (no command timeout): the physics of the
    attached run's band phase without the LCM round trip and g1_fsm."""
    g1lcm = cmake_build.lcm_types()

    url = lcm_url(port)
    bus = Bus(url)
    bus.listen("G1_SIM_TRUTH", g1lcm.sim_truth_t)
    proc = start_plant(url, "--freerun", "--scenario", "band", "--dt", str(dt), "--duration", str(sim_s),
                       "--command-timeout", "1e9")
    bus.wait(lambda: bus.last("G1_SIM_TRUTH") is not None, 10.0)
    bus.publish("G1_LOW_CMD", stand_command(0))
    _, err = proc.communicate(timeout=600)
    if proc.returncode != 0:
        raise RuntimeError(f"g1_sim --freerun exited {proc.returncode}:\n{err}")
    return parse_rtf(err)[1]


def bench_with_fsm(sim_s: float, dt: float, port: int, bundle: Path, band_off: bool) -> float:
    g1lcm = cmake_build.lcm_types()

    url = lcm_url(port)
    bus = Bus(url)
    bus.listen("G1_FSM_STATUS", g1lcm.fsm_status_t)
    bus.listen("G1_SIM_TRUTH", g1lcm.sim_truth_t)
    settle_s = 6.0 if band_off else 0.0
    plant = start_plant(url, "--lockstep", "--scenario", "band", "--dt", str(dt),
                        "--duration", str(sim_s + settle_s))
    fsm = start_fsm(url, bundle)
    try:
        ok = bus.wait(lambda: (bus.last("G1_FSM_STATUS") is not None
                               and bus.last("G1_FSM_STATUS").state == g1lcm.fsm_status_t.PASSIVE
                               and bus.last("G1_FSM_STATUS").last_low_state_seq >= 0), 20.0)
        if not ok:
            raise RuntimeError("g1_fsm did not reach PASSIVE with the plant: " + stop(fsm))
        bus.publish("G1_OPERATOR", operator_msg(1, g1lcm.operator_t.STATE_STAND))
        if band_off:
            bus.wait(lambda: (bus.last("G1_SIM_TRUTH") or g1lcm.sim_truth_t()).sim_time_s > 3.5, 60.0)
            bus.publish("G1_SIM_CONTROL", control_msg(1, g1lcm.sim_control_t.BAND_LOWER, band_lower_m=0.1))
            bus.wait(lambda: bus.last("G1_SIM_TRUTH").sim_time_s > 4.5, 60.0)
            bus.publish("G1_SIM_CONTROL", control_msg(2, g1lcm.sim_control_t.BAND_OFF))
        bus.msgs["G1_SIM_TRUTH"].clear()
        _, err = plant.communicate(timeout=600)
        if plant.returncode != 0:
            raise RuntimeError(f"g1_sim --lockstep exited {plant.returncode}:\n{err}")
        return parse_rtf(err)[1]
    finally:
        if plant.poll() is None:
            stop(plant)
        stop(fsm)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim-seconds", type=float, default=20.0, help="simulated seconds per run")
    parser.add_argument("--dt", type=float, default=deploy.SIM_DT_S, help="physics step, s (default: g1_sim's)")
    parser.add_argument("--repeats", type=int, default=3, help="runs per configuration; the best is kept")
    parser.add_argument("--policy", type=Path, default=None,
                        help="policy bundle for g1_fsm (default: a fixture bundle)")
    args = parser.parse_args(argv)
    if not (args.sim_seconds > 0) or not (args.dt > 0) or args.repeats < 1:
        print("bench_sim.py: --sim-seconds, --dt and --repeats must be > 0", file=sys.stderr)
        return 2
    if not in_netns():
        os.execv(str(ROOT / "scripts" / "netns.sh"),
                 [str(ROOT / "scripts" / "netns.sh"), sys.executable, str(Path(__file__).resolve()),
                  *(argv if argv is not None else sys.argv[1:])])
    for b in (SIM_BIN, FSM_BIN):
        if not b.exists():
            print(f"bench_sim.py: {b} not built (set SDAMP_BUILD_DIR)", file=sys.stderr)
            return 2
    ports = iter(range(7711, 7800))
    best = lambda f: max(f() for _ in range(args.repeats))  # noqa: E731  (shared 2-core machine)
    alone = best(lambda: bench_alone(args.sim_seconds, args.dt, next(ports)))
    print(f"plant alone (--freerun, band, one STAND command), dt {args.dt} s: real-time factor {alone:.2f}",
          flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        bundle = args.policy or make_fixture_bundle(Path(tmp) / "bundle")
        floor = best(lambda: bench_with_fsm(args.sim_seconds, args.dt, next(ports), bundle, band_off=True))
        print(f"lockstep + g1_fsm, standing on the floor: real-time factor {floor:.2f}", flush=True)
        band = best(lambda: bench_with_fsm(args.sim_seconds, args.dt, next(ports), bundle, band_off=False))
    print(f"lockstep + g1_fsm --sync (band, STAND), dt {args.dt} s: real-time factor {band:.2f} "
          f"(plant alone {alone:.2f}, ratio {band / alone:.3f}; goal >= 5)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
