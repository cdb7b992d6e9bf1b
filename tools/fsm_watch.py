"""A status view of the deploy stack from LCM alone: G1_FSM_STATUS (g1_fsm) and, on g1_sim,
G1_SIM_TRUTH, printed as a few lines redrawn twice a second (or one line each time without a
terminal). It only listens, so it can run anywhere on the same network (namespace) as g1_fsm,
the robot's or the plant's; scripts/g1_tmux.sh runs it in its third pane.

Usage: python tools/fsm_watch.py [--lcm-url URL] [--seconds S]
Exit status 0 (stopped by Ctrl-C or after --seconds), 2 when the LCM types are not built.
"""

from __future__ import annotations

import argparse
import math
import select
import sys
import time


def heading_speed(truth) -> tuple[float, float, float]:
    """Measured base speed in the pelvis' heading frame: (vx, vy) m/s, wz rad/s (body z)."""
    w, x, y, z = truth.base_quat_wxyz
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    vxw, vyw = truth.base_lin_vel_w[0], truth.base_lin_vel_w[1]
    return (math.cos(yaw) * vxw + math.sin(yaw) * vyw, -math.sin(yaw) * vxw + math.cos(yaw) * vyw,
            truth.base_ang_vel_b[2])


def fault_names(S, bits: int) -> str:
    """Fault bits by their fsm_status_t constant names, "none" for 0."""
    names = [n[len("FAULT_"):] for n in dir(S) if n.startswith("FAULT_") and bits & getattr(S, n)]
    return "|".join(sorted(names)) if names else ("none" if bits == 0 else f"0x{bits:x}")


def render(S, status, truth, age_s: float | None) -> list[str]:
    """The view's lines from the newest messages (either may be None)."""
    states = {S.PASSIVE: "PASSIVE", S.STAND: "STAND", S.POLICY: "POLICY", S.FAST: "FAST", S.DAMP: "DAMP"}
    if status is None:
        lines = ["g1_fsm: no G1_FSM_STATUS yet (is g1_fsm running in this network namespace?)"]
    else:
        lines = [f"g1_fsm: {states.get(status.state, status.state)}"
                 f"{' fast' if status.fast_mode else ''}{' (exit ramp)' if status.fast_exit_ramp else ''}"
                 f"   faults {fault_names(S, status.fault_bits)}   tick {status.seq}"
                 f"{'' if age_s is None else f'   ({age_s:.1f} s ago)'}",
                 f"  command to the policy  vx {status.cmd_vx:+.2f} m/s  vy {status.cmd_vy:+.2f} m/s  "
                 f"wz {status.cmd_wz:+.2f} rad/s",
                 f"  timing  period {status.period_us / 1e3:.1f} ms  latency {status.latency_us / 1e3:.2f} ms  "
                 f"overruns {status.overruns}   refused {status.refused_requests}  dropped {status.dropped_messages}"]
    if truth is not None:
        vx, vy, wz = heading_speed(truth)
        lines.append(f"g1_sim: t {truth.sim_time_s:.1f} s  measured vx {vx:+.2f} m/s  vy {vy:+.2f} m/s  "
                     f"wz {wz:+.2f} rad/s  pelvis z {truth.base_pos_w[2]:.2f} m"
                     f"{'  (band on)' if truth.band_active else ''}{'  motors limp' if truth.motors_limp else ''}")
    else:
        lines.append("g1_sim: no G1_SIM_TRUTH (on the robot there is none)")
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--lcm-url", default="", help="LCM provider (default: LCM's default)")
    p.add_argument("--seconds", type=float, default=0.0, help="stop after this many seconds (default: never)")
    a = p.parse_args(argv)
    import lcm

    from sdamp.cmake_build import lcm_types
    try:
        T = lcm_types()
    except Exception as e:  # noqa: BLE001 - the message says to build
        print(f"fsm_watch: {e}", file=sys.stderr)
        return 2
    S = T.fsm_status_t
    newest = {"status": None, "truth": None, "status_t": None}

    def on_status(_c, data):
        newest["status"], newest["status_t"] = S.decode(data), time.monotonic()

    def on_truth(_c, data):
        newest["truth"] = T.sim_truth_t.decode(data)

    lc = lcm.LCM(a.lcm_url) if a.lcm_url else lcm.LCM()
    lc.subscribe("G1_FSM_STATUS", on_status)
    lc.subscribe("G1_SIM_TRUTH", on_truth)
    tty = sys.stdout.isatty()
    t0 = next_draw = time.monotonic()
    drawn = 0
    try:
        while a.seconds <= 0 or time.monotonic() - t0 < a.seconds:
            r, _, _ = select.select([lc.fileno()], [], [], 0.05)
            if r:
                lc.handle()
            now = time.monotonic()
            if now < next_draw:
                continue
            next_draw = now + 0.5
            age = None if newest["status_t"] is None else now - newest["status_t"]
            lines = render(S, newest["status"], newest["truth"], age)
            if tty:
                sys.stdout.write(("\x1b[%dA" % drawn if drawn else "") + "".join(f"\r{ln}\x1b[K\n" for ln in lines))
                drawn = len(lines)
            else:
                sys.stdout.write(" | ".join(lines) + "\n")
            sys.stdout.flush()
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
