"""Latency through g1_bridge against the LCM-only path, in the same run: state in -> LCM out
(a LowState_ written on DDS rt/lowstate until g1_bridge's low_state_t with its tick arrives on
G1_LOW_STATE) and LCM in -> DDS out (a low_cmd_t on G1_LOW_CMD until g1_bridge's LowCmd_ with its
marker arrives on rt/lowcmd), each against one LCM hop of the same message type (what g1_sim
and g1_fsm do today without the bridge). One message in flight at a time; the four kinds are
interleaved so that they share the machine's load. Both ends are g1_bridge_probe (one process,
one clock: CLOCK_MONOTONIC); DDS and LCM stay on lo inside scripts/netns.sh (the script re-runs
itself there). Goal: p99 <= 0.5 ms through the bridge.

Usage: python tools/bench_bridge.py [--messages N] [--policy BUNDLE_DIR]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench_sim import BUILD, in_netns, lcm_url, make_fixture_bundle
from sdamp import REPO_ROOT as ROOT

BRIDGE_BIN = BUILD / "cpp" / "bridge" / "g1_bridge"
PROBE_BIN = BUILD / "cpp" / "bridge" / "g1_bridge_probe"
PATHS = (("state_bridge", "state in -> LCM out, through g1_bridge"), ("state_lcm", "state, one LCM hop"),
         ("cmd_bridge", "LCM in -> DDS out, through g1_bridge"), ("cmd_lcm", "command, one LCM hop"))
GOAL_P99_MS = 0.5


def run(messages: int, bundle: Path, domain: int, port: int) -> dict[str, np.ndarray]:
    """Latencies in microseconds per path (PATHS keys)."""
    url = lcm_url(port)
    with tempfile.TemporaryFile("w+") as log:
        bridge = subprocess.Popen([str(BRIDGE_BIN), "--policy", str(bundle), "--network-interface", "lo",
                                   "--domain", str(domain), "--lcm-url", url, "--no-remote", "--status-period", "5"],
                                  stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=log)
        try:
            time.sleep(0.2)
            r = subprocess.run([str(PROBE_BIN), "--bench", str(messages), "--domain", str(domain),
                                "--network-interface", "lo", "--lcm-url", url],
                               capture_output=True, text=True, timeout=max(120, messages // 100))
        finally:
            bridge.terminate()
            bridge.wait(timeout=10)
        log.seek(0)
        if r.returncode != 0:
            raise RuntimeError(f"g1_bridge_probe failed ({r.returncode}):\n{r.stderr}\ng1_bridge:\n{log.read()}")
    out: dict[str, list[float]] = {k: [] for k, _ in PATHS}
    for line in r.stdout.splitlines():
        name, us = line.split()
        out[name].append(float(us))
    return {k: np.asarray(v) for k, v in out.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=10000, help="messages per path (default 10000)")
    parser.add_argument("--policy", type=Path, default=None,
                        help="bundle for g1_bridge (damping kd, command ranges; default: a fixture bundle)")
    parser.add_argument("--domain", type=int, default=41, help="DDS domain (default 41)")
    args = parser.parse_args(argv)
    if args.messages < 1:
        print("bench_bridge.py: --messages must be >= 1", file=sys.stderr)
        return 2
    if not in_netns():
        os.execv(str(ROOT / "scripts" / "netns.sh"),
                 [str(ROOT / "scripts" / "netns.sh"), sys.executable, str(Path(__file__).resolve()),
                  *(argv if argv is not None else sys.argv[1:])])
    for b in (BRIDGE_BIN, PROBE_BIN):
        if not b.exists():
            print(f"bench_bridge.py: {b} not built (SDAMP_WITH_DDS; set SDAMP_BUILD_DIR)", file=sys.stderr)
            return 2
    with tempfile.TemporaryDirectory() as tmp:
        bundle = args.policy or make_fixture_bundle(Path(tmp) / "bundle")
        lat = run(args.messages, bundle, args.domain, 7931)
    print(f"{'path':<42} {'N':>6} {'p50 ms':>8} {'p99 ms':>8} {'max ms':>8}")
    for key, label in PATHS:
        v = lat[key] / 1000.0
        print(f"{label:<42} {v.size:>6} {np.percentile(v, 50):>8.3f} {np.percentile(v, 99):>8.3f} {v.max():>8.3f}")
    for kind in ("state", "cmd"):
        b, l = lat[f"{kind}_bridge"] / 1000.0, lat[f"{kind}_lcm"] / 1000.0
        print(f"added by the bridge, {kind}: p50 {np.percentile(b, 50) - np.percentile(l, 50):.3f} ms, "
              f"p99 {np.percentile(b, 99) - np.percentile(l, 99):.3f} ms")
    worst = max(np.percentile(lat[k] / 1000.0, 99) for k in ("state_bridge", "cmd_bridge"))
    print(f"goal p99 <= {GOAL_P99_MS} ms through the bridge: {'met' if worst <= GOAL_P99_MS else 'NOT met'} "
          f"(worst p99 {worst:.3f} ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
