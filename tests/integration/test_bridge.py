"""g1_bridge end to end: the real g1_fsm, g1_bridge and g1_sim --dds over LCM and DDS on lo.

- the shipped policy walks through g1_fsm + g1_bridge + g1_sim --dds (lockstep, g1_bridge
  --echo-tick) at 0.5 and 1.0 m/s within 10 % of the speeds of the LCM-only path (g1_sim on LCM),
  both measured in the plant's time from G1_SIM_TRUTH;
- a LowCmd_ with a bad CRC is dropped by the plant (and the same commands with a valid CRC are
  taken: the control);
- killing g1_bridge puts g1_fsm in DAMP within 100 ms (status utime) and the plant's motors go
  limp within its command timeout (plant time);
- the remote's e-stop combination (with garbage in every other byte) damps from FAST, after
  STAND, POLICY and FAST were requested with the remote's own combinations;
- --dry-run decodes (tick, remote buttons) and sends nothing on DDS or LCM; bad flags exit 2.

DDS stays inside scripts/netns.sh: every process is given the loopback `lo` (unicast discovery,
cpp/bridge/dds_link.cc). Runs only inside scripts/netns.sh; skips when g1_bridge is not built.
"""

from __future__ import annotations

import math
import signal
import struct
import subprocess
import time
from pathlib import Path

import pytest

import bench_sim as harness
from sdamp import DEFAULT_POLICY
from sdamp.cmake_build import lcm_types
from sdamp.robot import deploy

BRIDGE_BIN = harness.BUILD / "cpp" / "bridge" / "g1_bridge"
PROBE_BIN = harness.BUILD / "cpp" / "bridge" / "g1_bridge_probe"
SHIPPED = DEFAULT_POLICY  # what an owner puts on the robot

pytestmark = [
    pytest.mark.skipif(not harness.in_netns(),
                       reason="LCM/DDS tests run inside scripts/netns.sh (private network namespace)"),
    pytest.mark.skipif(not BRIDGE_BIN.exists(),
                       reason=f"{BRIDGE_BIN} not built (g1_bridge; SDAMP_WITH_DDS, set SDAMP_BUILD_DIR)"),
]

# Remote button bits (cpp/bridge/remote.h, unitree_sdk2's BtnUnion order).
R1, L2, A, B, X, UP = 1 << 0, 1 << 5, 1 << 8, 1 << 9, 1 << 10, 1 << 12


def dds_args(domain: int) -> list[str]:
    return ["--dds", "--dds-domain", str(domain), "--dds-interface", "lo"]


def start_bridge(url: str, bundle: Path, domain: int, log: Path, *extra: str) -> subprocess.Popen:
    cmd = [str(BRIDGE_BIN), "--policy", str(bundle), "--network-interface", "lo", "--domain", str(domain),
           "--lcm-url", url, "--status-period", "1", *extra]
    return subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=open(log, "w"))


def start(cmd: list[str], log: Path) -> subprocess.Popen:
    return subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=open(log, "w"))


def stop_all(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    for p in procs:
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def heading_vx(t) -> float:
    """Forward speed in the heading frame (yaw of the pelvis), m/s."""
    w, x, y, z = t.base_quat_wxyz
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return math.cos(yaw) * t.base_lin_vel_w[0] + math.sin(yaw) * t.base_lin_vel_w[1]


class Rig:
    """The test's LCM side: status and truth, operator and scenario requests."""

    def __init__(self, url: str):
        self.T = lcm_types()
        self.bus = harness.Bus(url)
        self.bus.listen("G1_FSM_STATUS", self.T.fsm_status_t)
        self.bus.listen("G1_SIM_TRUTH", self.T.sim_truth_t)
        self.seq = 0

    def status(self):
        return self.bus.last("G1_FSM_STATUS")

    def truth(self):
        return self.bus.last("G1_SIM_TRUTH")

    def operator(self, request: int = 0, vx: float = 0.0, estop: bool = False) -> None:
        m = self.T.operator_t()
        self.seq += 1
        m.utime, m.seq = time.monotonic_ns() // 1000, self.seq
        m.request_state = request
        m.fast_mode = self.T.operator_t.FAST_NO_CHANGE
        m.vx, m.vy, m.wz = float(vx), 0.0, 0.0
        m.estop = estop
        self.bus.publish("G1_OPERATOR", m)

    def control(self, action: int) -> None:
        self.seq += 1
        m = harness.control_msg(self.seq, action)
        m.kp_scale = m.kd_scale = m.motor_strength = 1.0
        self.bus.publish("G1_SIM_CONTROL", m)

    def remote(self, buttons: int, garbage: bool = False) -> None:
        """G1_SIM_REMOTE: the 40 bytes g1_sim puts into LowState_.wireless_remote."""
        raw = bytearray(b"\xff" * 40) if garbage else bytearray(40)
        raw[2:4] = struct.pack("<H", buttons)
        m = self.T.sim_remote_t()
        self.seq += 1
        m.utime, m.seq = time.monotonic_ns() // 1000, self.seq
        m.wireless_remote = bytes(raw)
        self.bus.publish("G1_SIM_REMOTE", m)

    def wait_state(self, state: int, timeout_s: float = 30.0) -> None:
        ok = self.bus.wait(lambda: self.status() is not None and self.status().state == state, timeout_s)
        assert ok, f"g1_fsm not in state {state} (last status {vars(self.status()) if self.status() else None})"

    def wait_sim(self, seconds: float, timeout_s: float = 120.0) -> None:
        assert self.bus.wait(lambda: self.truth() is not None, 30.0), "no G1_SIM_TRUTH from the plant"
        t0 = self.truth().sim_time_s
        assert self.bus.wait(lambda: self.truth().sim_time_s >= t0 + seconds, timeout_s), "the plant stopped"

    def wait_fsm_up(self) -> None:
        ok = self.bus.wait(lambda: self.status() is not None and self.status().last_low_state_seq >= 0, 30.0)
        assert ok, "g1_fsm never used a low state (through g1_bridge?)"


def walk(path: str, bundle: Path, port: int, domain: int, logs: Path) -> dict[float, float]:
    """Mean heading-frame speed at 0.5 and 1.0 m/s commands over 4 s (plant time) after 2 s to
    get there; path 'lcm' (g1_sim on LCM) or 'dds' (g1_sim --dds + g1_bridge --echo-tick)."""
    import json

    policy_dt = json.loads((bundle / "bundle.json").read_text())["timing"]["policy_dt_s"]
    stand_s = json.loads((bundle / "bundle.json").read_text())["stand"]["duration_s"]
    url = harness.lcm_url(port)
    rig = Rig(url)
    plant_cmd = [str(harness.SIM_BIN), "--headless", "--no-keyboard", "--lcm-url", url, "--lockstep",
                 "--scenario", "stand", "--control-period", repr(policy_dt)]
    if path == "dds":
        plant_cmd += dds_args(domain)
    procs = [start(plant_cmd, logs / f"{path}_g1_sim.log")]
    if path == "dds":
        procs.append(start_bridge(url, bundle, domain, logs / "dds_g1_bridge.log", "--echo-tick", "--no-remote"))
    procs.append(start([str(harness.FSM_BIN), "--sync", "--no-keyboard", "--policy", str(bundle), "--lcm-url", url],
                       logs / f"{path}_g1_fsm.log"))
    S, O = rig.T.fsm_status_t, rig.T.operator_t
    speeds = {}
    try:
        rig.wait_fsm_up()
        rig.operator(O.STATE_STAND)
        rig.wait_state(S.STAND)
        rig.wait_sim(stand_s + 0.5)
        rig.control(rig.T.sim_control_t.RESET_STAND)
        rig.wait_sim(1.0)
        rig.operator(O.STATE_POLICY)
        rig.wait_state(S.POLICY)
        for v in (0.5, 1.0):
            rig.operator(vx=v)
            rig.wait_sim(2.0)
            rig.bus.msgs["G1_SIM_TRUTH"].clear()
            rig.wait_sim(4.0)
            window = [t for _, t, _ in rig.bus.msgs["G1_SIM_TRUTH"]]
            speeds[v] = sum(heading_vx(t) for t in window) / len(window)
            assert rig.status().state == S.POLICY, f"{path}: left POLICY (fault bits {rig.status().fault_bits})"
            assert min(t.base_pos_w[2] for t in window) > 0.5, f"{path}: the robot fell at {v} m/s"
    finally:
        stop_all(procs[::-1])
    return speeds


def test_shipped_policy_walks_through_the_bridge_as_fast_as_over_lcm(tmp_path):
    assert (SHIPPED / "bundle.json").exists(), f"{SHIPPED} missing"
    lcm_only = walk("lcm", SHIPPED, 7921, 31, tmp_path)
    through = walk("dds", SHIPPED, 7922, 32, tmp_path)
    for v in (0.5, 1.0):
        rel = abs(through[v] - lcm_only[v]) / lcm_only[v]
        print(f"bridge: cmd {v} m/s: LCM-only {lcm_only[v]:.4f} m/s, through g1_bridge + DDS "
              f"{through[v]:.4f} m/s ({100 * rel:.2f} %)")
        assert lcm_only[v] > 0.5 * v, f"the LCM-only run did not walk at {v} m/s ({lcm_only[v]:.3f})"
        assert rel <= 0.10


def test_plant_ignores_a_lowcmd_with_a_bad_crc(tmp_path):
    url = harness.lcm_url(7923)
    domain = 33
    rig = Rig(url)
    plant = start([str(harness.SIM_BIN), "--headless", "--no-keyboard", "--lcm-url", url, "--realtime",
                   "--scenario", "band", *dds_args(domain)], tmp_path / "g1_sim.log")
    probe = [str(PROBE_BIN), "--domain", str(domain), "--network-interface", "lo", "--lcm-url", url,
             "--send-lowcmd", "50", "--q", "0.3", "--kp", "40", "--kd", "1", "--period-ms", "4"]
    try:
        rig.wait_sim(0.2)
        r = subprocess.run(probe + ["--bad-crc"], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        rig.wait_sim(0.2)
        bad = rig.truth()
        print(f"bridge: bad CRC: applied {bad.commands_applied}, dropped {bad.commands_dropped}")
        assert bad.commands_applied == 0
        assert bad.commands_dropped >= 45  # 50 sent, best-effort on lo
        assert all(t.motors_limp and not any(t.joint_tau) for _, t, _ in rig.bus.msgs["G1_SIM_TRUTH"])
        r = subprocess.run(probe, capture_output=True, text=True, timeout=60)  # the control: valid CRC
        assert r.returncode == 0, r.stderr
        rig.bus.wait(lambda: rig.truth().commands_applied >= 45, 5.0)
        good = rig.truth()
        print(f"bridge: valid CRC: applied {good.commands_applied}, dropped {good.commands_dropped}")
        assert good.commands_applied >= 45
        assert good.commands_dropped == bad.commands_dropped
        assert any(any(t.joint_tau) for _, t, _ in rig.bus.msgs["G1_SIM_TRUTH"])
    finally:
        stop_all([plant])
    assert "wrong CRC" in (tmp_path / "g1_sim.log").read_text()


def kill_bridge_trial(tmp_path: Path, bundle: Path, port: int, domain: int):
    """One trial: g1_sim --dds --realtime on the band, g1_bridge, g1_fsm (wall clock) in STAND;
    SIGKILL the bridge. None if g1_fsm had already faulted before the kill (the loaded machine
    stalled it past its 50 ms stale limit): the trial is then started over."""
    url = harness.lcm_url(port)
    rig = Rig(url)
    S, O = rig.T.fsm_status_t, rig.T.operator_t
    plant = start([str(harness.SIM_BIN), "--headless", "--no-keyboard", "--lcm-url", url, "--realtime",
                   "--scenario", "band", *dds_args(domain)], tmp_path / "g1_sim.log")
    bridge = start_bridge(url, bundle, domain, tmp_path / "g1_bridge.log")
    fsm = start([str(harness.FSM_BIN), "--no-keyboard", "--policy", str(bundle), "--lcm-url", url],
                tmp_path / "g1_fsm.log")
    try:
        rig.wait_fsm_up()
        rig.operator(O.STATE_STAND)
        rig.wait_state(S.STAND)
        rig.wait_sim(1.0)
        if rig.status().state != S.STAND or rig.status().fault_bits:
            return None
        assert not rig.truth().motors_limp
        n0 = len(rig.bus.msgs["G1_SIM_TRUTH"])  # 500 Hz: 100 samples = 0.2 s before the kill
        bridge.send_signal(signal.SIGKILL)
        t_kill_us = time.monotonic_ns() // 1000
        bridge.wait(timeout=5)
        assert rig.bus.wait(lambda: rig.status().state == S.DAMP, 2.0), "g1_fsm did not enter DAMP"
        damp = next(s for _, s, _ in rig.bus.msgs["G1_FSM_STATUS"] if s.utime >= t_kill_us and s.state == S.DAMP)
        before = [s for _, s, _ in rig.bus.msgs["G1_FSM_STATUS"] if s.utime < t_kill_us]
        if before[-1].state != S.STAND:
            return None
        assert damp.fault_bits & S.FAULT_STALE_STATE
        assert rig.bus.wait(lambda: rig.truth().motors_limp, 5.0), "the plant's motors never went limp"
        after = [t for _, t, _ in rig.bus.msgs["G1_SIM_TRUTH"][max(0, n0 - 100):]]
        final = after[-1].commands_applied
        k = next(i for i, t in enumerate(after) if t.commands_applied == final)  # the last command's sample
        assert k > 0, "no command was taken in the 0.2 s before the kill"
        limp = next(t for t in after[k:] if t.motors_limp)
        return (damp.utime - t_kill_us) / 1000.0, limp.sim_time_s - after[k].sim_time_s, \
            limp.sim_time_s - after[k - 1].sim_time_s
    finally:
        stop_all([fsm, plant, bridge])


def test_killing_the_bridge_damps_the_fsm_and_limps_the_plant(tmp_path, fixture_bundle_dir):
    for attempt in range(3):
        r = kill_bridge_trial(tmp_path, fixture_bundle_dir, 7924 + 10 * attempt, 34 + 10 * attempt)
        if r is not None:
            break
        print(f"bridge: g1_fsm faulted before the kill (machine stalled); trial {attempt + 1} started over")
    assert r is not None, "g1_fsm faulted before the kill in 3 trials (is the machine overloaded?)"
    delay_ms, gap, gap_prev = r
    print(f"bridge: killed -> g1_fsm DAMP after {delay_ms:.1f} ms (status utime); plant limp "
          f"{1000 * gap:.1f} ms (plant time) after the last command's sample")
    assert delay_ms <= 100.0
    assert gap <= deploy.SIM_COMMAND_TIMEOUT_S + 2 * deploy.SIM_DT_S + 1e-9
    assert gap_prev >= deploy.SIM_COMMAND_TIMEOUT_S - 1e-9


def test_remote_estop_combination_damps_from_fast(tmp_path, fixture_bundle_dir):
    url = harness.lcm_url(7925)
    domain = 35
    rig = Rig(url)
    S = rig.T.fsm_status_t
    plant = start([str(harness.SIM_BIN), "--headless", "--no-keyboard", "--lcm-url", url, "--lockstep",
                   "--scenario", "band", *dds_args(domain)], tmp_path / "g1_sim.log")
    bridge = start_bridge(url, fixture_bundle_dir, domain, tmp_path / "g1_bridge.log", "--echo-tick")
    fsm = start([str(harness.FSM_BIN), "--sync", "--no-keyboard", "--policy", str(fixture_bundle_dir),
                 "--lcm-url", url], tmp_path / "g1_fsm.log")

    def press(modifier: int, button: int, state: int) -> None:
        for buttons in (modifier, modifier | button, 0):
            rig.remote(buttons)
            rig.wait_sim(0.1)
        rig.wait_state(state, 10.0)

    try:
        rig.wait_fsm_up()
        rig.wait_sim(0.2)
        press(L2, UP, S.STAND)
        rig.wait_sim(3.5)
        press(R1, A, S.POLICY)
        rig.wait_sim(0.5)
        press(R1, X, S.FAST)
        rig.wait_sim(0.5)
        assert rig.status().state == S.FAST and rig.status().fast_mode
        seq0 = rig.status().last_low_state_seq
        rig.remote(L2 | B | 0xFFFF, garbage=True)  # every button, header and sticks 0xFF (NaN)
        rig.wait_state(S.DAMP, 10.0)
        damp = next(s for _, s, _ in rig.bus.msgs["G1_FSM_STATUS"] if s.state == S.DAMP)
        ticks = damp.last_low_state_seq - seq0
        print(f"bridge: remote e-stop (garbage elsewhere) from FAST -> DAMP after {ticks} low states "
              f"({ticks * 20} ms plant time)")
        assert damp.fault_bits & S.FAULT_ESTOP
        assert ticks <= 5
    finally:
        rig.remote(0)
        stop_all([fsm, bridge, plant])
    log = (tmp_path / "g1_bridge.log").read_text()
    assert "e-stops 1" in log, log[-2000:]


def test_dry_run_decodes_and_sends_nothing(tmp_path, fixture_bundle_dir):
    url = harness.lcm_url(7926)
    domain = 36
    rig = Rig(url)
    rig.bus.listen("G1_LOW_STATE", rig.T.low_state_t)
    rig.bus.listen("G1_OPERATOR", rig.T.operator_t)
    plant = start([str(harness.SIM_BIN), "--headless", "--no-keyboard", "--lcm-url", url, "--realtime",
                   "--scenario", "band", *dds_args(domain)], tmp_path / "g1_sim.log")
    bridge = start_bridge(url, fixture_bundle_dir, domain, tmp_path / "g1_bridge.log", "--dry-run")
    try:
        rig.wait_sim(0.2)
        rig.remote(L2 | B)  # even an e-stop is only printed
        rig.wait_sim(1.5)
        assert rig.truth().commands_applied == 0 and rig.truth().motors_limp
    finally:
        stop_all([bridge, plant])
    assert not rig.bus.msgs["G1_LOW_STATE"] and not rig.bus.msgs["G1_OPERATOR"]
    log = (tmp_path / "g1_bridge.log").read_text()
    assert "dry run: tick" in log and "remote buttons 0x0220" in log, log[-2000:]
    assert "crc bad 0" in log


def test_sim_on_lcm_fills_the_tick_in_simulated_ms(tmp_path):
    url = harness.lcm_url(7927)
    rig = Rig(url)
    rig.bus.listen("G1_LOW_STATE", rig.T.low_state_t)
    plant = start([str(harness.SIM_BIN), "--headless", "--no-keyboard", "--lcm-url", url, "--realtime",
                   "--scenario", "band"], tmp_path / "g1_sim.log")
    try:
        assert rig.bus.wait(lambda: len(rig.bus.msgs["G1_LOW_STATE"]) >= 50, 20.0), "no G1_LOW_STATE"
    finally:
        stop_all([plant])
    states = [m for _, m, _ in rig.bus.msgs["G1_LOW_STATE"]]
    truth = {t.seq: t for _, t, _ in rig.bus.msgs["G1_SIM_TRUTH"]}
    for m in states:
        if m.seq in truth:
            assert m.tick == round(truth[m.seq].sim_time_s * 1000)
    ticks = [m.tick for m in states]
    assert all(b - a == round(1000 * deploy.SIM_DT_S) for a, b in zip(ticks, ticks[1:]))  # 500 Hz: every substep


@pytest.mark.parametrize("args, needle", [
    (["--domain", "x"], "--domain"),
    (["--domain", "233"], "--domain"),
    (["--network-interface"], "--network-interface"),
    (["--network-interface", "eth0;rm"], "--network-interface"),
    (["--status-period", "0"], "--status-period"),
    (["--frobnicate"], "--frobnicate"),
    ([], "--policy"),
])
def test_bridge_bad_flags_exit_2_naming_them(args, needle, fixture_bundle_dir):
    base = [] if not args or args[0] == "--policy" else ["--policy", str(fixture_bundle_dir)]
    r = subprocess.run([str(BRIDGE_BIN), *base, *args], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr.splitlines()[0]


def test_bridge_bad_bundle_exits_2_naming_it(tmp_path):
    r = subprocess.run([str(BRIDGE_BIN), "--policy", str(tmp_path)], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2
    assert "bundle" in r.stderr and str(tmp_path) in r.stderr


def test_bridge_help_exits_0():
    r = subprocess.run([str(BRIDGE_BIN), "--help"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0 and "--network-interface" in r.stdout and "--dry-run" in r.stdout


@pytest.mark.parametrize("args, needle", [
    (["--dds-domain", "-1"], "--dds-domain"),
    (["--dds-interface", ""], "--dds-interface"),
    (["--mode-machine", "256"], "--mode-machine"),
])
def test_sim_bad_dds_flags_exit_2(args, needle):
    r = subprocess.run([str(harness.SIM_BIN), "--headless", "--no-keyboard", "--dds", *args],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr
