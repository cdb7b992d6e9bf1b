"""g1_fsm end to end: the real binary on a fixture bundle over LCM, this file playing the robot.

The robot side publishes G1_LOW_STATE at 500 Hz from a thread (a still robot at the bundle's
default pose plus a known offset) and records G1_LOW_CMD and G1_FSM_STATUS. Oracles are the
bundle's own numbers (gains and limits mapped through motor_index), the transition table of
docs/fsm.md, the stale-state watchdog and the command rate limit (sdamp.robot.deploy, the
source of g1_fsm's defaults).

Run inside the private network namespace: scripts/netns.sh .venv/bin/python -m pytest tests/integration
The binary: $SDAMP_G1_FSM, else $SDAMP_BUILD_DIR/cpp/fsm/g1_fsm (default build/).
"""

from __future__ import annotations

import itertools
import json
import os
import shutil
import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from sdamp.cmake_build import build_dir, lcm_types
from sdamp.robot import deploy

ROOT = Path(__file__).resolve().parents[2]
BUILD = build_dir()
FSM_BIN = Path(os.environ.get("SDAMP_G1_FSM", BUILD / "cpp" / "fsm" / "g1_fsm"))

lcm = pytest.importorskip("lcm", reason="the lcm Python package is a pinned requirement")
_T = lcm_types()
fsm_status_t, low_cmd_t, low_state_t, operator_t = _T.fsm_status_t, _T.low_cmd_t, _T.low_state_t, _T.operator_t

S = fsm_status_t
PASSIVE, STAND, POLICY, FAST, DAMP = S.PASSIVE, S.STAND, S.POLICY, S.FAST, S.DAMP
FAULT_STALE, FAULT_NAN_STATE, FAULT_ESTOP = S.FAULT_STALE_STATE, S.FAULT_NAN_STATE, S.FAULT_ESTOP
POSE_OFFSET_RAD = 0.05   # the robot stands this far from default_pos in every joint
RATE_VX = deploy.FSM_RATE_LIMIT[0]       # m/s^2
STALE_US = deploy.FSM_STALE_LIMIT_US     # no low state for longer -> DAMP
PERIOD_US = 20000
_ports = itertools.count(7711)
TIMING: dict[str, object] = {}


def now_us() -> int:
    """CLOCK_MONOTONIC in microseconds: the clock of fsm_status_t.utime."""
    return time.monotonic_ns() // 1000


def require_netns() -> None:
    if os.environ.get("SDAMP_IN_NETNS") != "1":
        pytest.fail("LCM tests send multicast: run them through scripts/netns.sh")


def require_binary() -> None:
    if not FSM_BIN.is_file():
        pytest.fail(f"g1_fsm not built: {FSM_BIN} (set SDAMP_BUILD_DIR or SDAMP_G1_FSM)")


def permuted_bundle(src: Path, dst: Path) -> dict:
    """Copies the bundle at src to dst with the action order reversed (motor_index[i] = 28 - i):
    a valid bundle whose per-joint arrays differ from motor order, so a command that ignores
    motor_index is visibly wrong."""
    shutil.copytree(src, dst)
    b = json.loads((dst / "bundle.json").read_text())
    order = [b["motor_index"].index(m) for m in range(29)][::-1]
    b["joint_names"] = [b["joint_names"][i] for i in order]
    b["motor_index"] = [b["motor_index"][i] for i in order]
    for group, keys in (("joints", ("kp", "kd", "effort_limit", "default_pos", "action_scale",
                                    "action_offset", "pos_lower", "pos_upper")),
                        ("stand", ("kp", "kd")), ("damping", ("kd",))):
        for k in keys:
            b[group][k] = [b[group][k][i] for i in order]
    (dst / "bundle.json").write_text(json.dumps(b))
    return b


def motor_order(bundle: dict, values) -> np.ndarray:
    """Per-joint array (joint_names order) -> motor order, as float32 (the wire type)."""
    out = np.zeros(29, dtype=np.float32)
    out[np.asarray(bundle["motor_index"])] = np.asarray(values, dtype=np.float32)
    return out


@pytest.fixture(scope="module")
def fixture_bundle(fixture_bundle_dir, tmp_path_factory) -> tuple[Path, dict]:
    dst = tmp_path_factory.mktemp("bundle") / "permuted"
    return dst, permuted_bundle(fixture_bundle_dir, dst)


class Robot:
    """The robot side over LCM: low states at 500 Hz from a thread, statuses and commands recorded."""

    def __init__(self, url: str, bundle: dict, publish: bool = True):
        self.bundle = bundle
        self.pub = lcm.LCM(url)
        self.sub = lcm.LCM(url)
        self.sub.subscribe("G1_FSM_STATUS", self._on_status)
        self.sub.subscribe("G1_LOW_CMD", self._on_cmd)
        self.q = motor_order(bundle, bundle["joints"]["default_pos"]) + np.float32(POSE_OFFSET_RAD)
        self.statuses: list[fsm_status_t] = []
        self.cmds: list[low_cmd_t] = []
        self.cond = threading.Condition()
        self.publishing = threading.Event()
        if publish:
            self.publishing.set()
        self.stop = threading.Event()
        self.seq = 0
        self.last_pub_us = 0
        self.max_gap_us = 0  # longest pause of the 500 Hz publisher (a loaded machine can stall it)
        self.pub_lock = threading.Lock()
        self.threads = [threading.Thread(target=self._handle_loop, daemon=True)]
        self.threads.append(threading.Thread(target=self._publish_loop, daemon=True))
        for t in self.threads:
            t.start()

    def state_msg(self, seq: int) -> low_state_t:
        m = low_state_t()
        m.utime = now_us()
        m.seq = seq
        m.q = [float(v) for v in self.q]
        m.dq = [0.0] * 29
        m.tau_est = [0.0] * 29
        m.imu_quat_wxyz = [1.0, 0.0, 0.0, 0.0]
        m.imu_gyro_b = [0.0, 0.0, 0.0]
        m.imu_acc_b = [0.0, 0.0, 9.81]
        return m

    def publish_state(self, msg: low_state_t | None = None) -> int:
        with self.pub_lock:
            if msg is None:
                self.seq += 1
                msg = self.state_msg(self.seq)
            self.pub.publish("G1_LOW_STATE", msg.encode())
            t = now_us()
            if self.last_pub_us and self.publishing.is_set():
                self.max_gap_us = max(self.max_gap_us, t - self.last_pub_us)
            self.last_pub_us = t
            return msg.seq

    def publish_raw(self, channel: str, data: bytes) -> None:
        with self.pub_lock:
            self.pub.publish(channel, data)

    def _publish_loop(self) -> None:
        next_t = time.monotonic()
        while not self.stop.is_set():
            if self.publishing.is_set():
                self.publish_state()
            next_t += 0.002
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                next_t = time.monotonic()

    def _handle_loop(self) -> None:
        while not self.stop.is_set():
            self.sub.handle_timeout(20)

    def _on_status(self, _channel, data) -> None:
        msg = fsm_status_t.decode(data)
        with self.cond:
            self.statuses.append(msg)
            self.cond.notify_all()

    def _on_cmd(self, _channel, data) -> None:
        msg = low_cmd_t.decode(data)
        with self.cond:
            self.cmds.append(msg)
            self.cond.notify_all()

    def operator(self, request=0, fast=-1, vx=0.0, vy=0.0, wz=0.0, estop=False) -> int:
        m = operator_t()
        m.utime = now_us()
        m.request_state, m.fast_mode = request, fast
        m.vx, m.vy, m.wz, m.estop = vx, vy, wz, estop
        t = now_us()
        self.publish_raw("G1_OPERATOR", m.encode())
        return t

    def mark(self) -> int:
        with self.cond:
            return len(self.statuses)

    def wait_status(self, pred, since: int = 0, timeout: float = 3.0) -> fsm_status_t:
        """The first status at index >= since that satisfies pred."""
        deadline = time.monotonic() + timeout
        with self.cond:
            while True:
                for s in self.statuses[since:]:
                    if pred(s):
                        return s
                since = max(since, len(self.statuses))
                left = deadline - time.monotonic()
                if left <= 0:
                    last = self.statuses[-1] if self.statuses else None
                    fields = {k: getattr(last, k) for k in last.__slots__} if last else None
                    raise AssertionError(f"no matching status in {timeout} s (longest pause of the "
                                         f"robot's publisher {self.max_gap_us} us); last: {fields}")
                self.cond.wait(left)

    def cmd_after(self, status: fsm_status_t, timeout: float = 1.0) -> low_cmd_t:
        """The low command published in the same tick as status (same utime)."""
        deadline = time.monotonic() + timeout
        with self.cond:
            while time.monotonic() < deadline:
                for c in reversed(self.cmds):
                    if c.utime == status.utime:
                        return c
                self.cond.wait(0.05)
        raise AssertionError("no low_cmd for that tick")

    def close(self) -> None:
        self.stop.set()
        for t in self.threads:
            t.join(timeout=2)


class Fsm:
    def __init__(self, bundle_dir: Path, url: str, *extra: str, stdin=subprocess.DEVNULL):
        require_binary()
        keyboard = [] if stdin is not subprocess.DEVNULL else ["--no-keyboard"]
        self.proc = subprocess.Popen([str(FSM_BIN), "--policy", str(bundle_dir), "--lcm-url", url,
                                      *keyboard, *extra], stdin=stdin,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def close(self) -> tuple[int, str]:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            _, err = self.proc.communicate(timeout=5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            _, err = self.proc.communicate()
        return self.proc.returncode, err


@pytest.fixture
def rig(fixture_bundle, request):
    """(robot, fsm, bundle): g1_fsm started on its own LCM port with the robot publishing."""
    require_netns()
    bundle_dir, bundle = fixture_bundle
    url = f"udpm://239.255.76.67:{next(_ports)}?ttl=0"
    extra = getattr(request, "param", ())
    robot = Robot(url, bundle, publish="--sync" not in extra)
    fsm = Fsm(bundle_dir, url, *extra)
    yield robot, fsm, bundle
    robot.close()
    rc, err = fsm.close()
    assert rc == 0, f"g1_fsm exited {rc} on SIGTERM:\n{err}"


def request_and_wait(robot: Robot, state: int, **op) -> tuple[fsm_status_t, float]:
    """Sends an operator request, returns the first status in `state` and the request-to-status ms."""
    since = robot.mark()
    t = robot.operator(**op)
    s = robot.wait_status(lambda m: m.state == state, since)
    return s, (s.utime - t) / 1000.0


def test_walks_passive_stand_policy_fast_policy(rig):
    robot, _fsm, b = rig
    lower = motor_order(b, b["joints"]["pos_lower"])
    upper = motor_order(b, b["joints"]["pos_upper"])

    s = robot.wait_status(lambda m: m.state == PASSIVE and m.last_low_state_seq > 0)
    c = robot.cmd_after(s)
    np.testing.assert_array_equal(c.kp, np.zeros(29))
    np.testing.assert_array_equal(np.float32(c.kd), motor_order(b, b["damping"]["kd"]))
    np.testing.assert_array_equal(np.float32(c.q_des), np.clip(robot.q, lower, upper))

    s, ms_stand = request_and_wait(robot, STAND, request=STAND)
    c = robot.cmd_after(s)
    np.testing.assert_array_equal(np.float32(c.kp), motor_order(b, b["stand"]["kp"]))
    np.testing.assert_array_equal(np.float32(c.kd), motor_order(b, b["stand"]["kd"]))
    np.testing.assert_array_equal(np.float32(c.q_des), np.clip(robot.q, lower, upper))  # alpha = 0
    t_stand = s.utime
    duration_us = b["stand"]["duration_s"] * 1e6
    end = robot.wait_status(lambda m: m.utime - t_stand >= duration_us, timeout=duration_us / 1e6 + 2)
    np.testing.assert_array_equal(np.float32(robot.cmd_after(end).q_des),
                                  np.clip(motor_order(b, b["joints"]["default_pos"]), lower, upper))

    s, ms_policy = request_and_wait(robot, POLICY, request=POLICY)
    c = robot.cmd_after(s)
    np.testing.assert_array_equal(np.float32(c.kp), motor_order(b, b["joints"]["kp"]))
    np.testing.assert_array_equal(np.float32(c.kd), motor_order(b, b["joints"]["kd"]))

    s, ms_fast = request_and_wait(robot, FAST, fast=1, vx=2.0)
    assert s.fast_mode and not s.fast_exit_ramp
    i_fast = robot.mark()
    robot.operator(vx=2.0)
    s = robot.wait_status(lambda m: m.cmd_vx >= 1.5, i_fast, timeout=4.0)
    assert s.state == FAST and s.cmd_vx <= 3.0
    since = robot.mark()
    t_leave = robot.operator(fast=0, vx=2.0)
    ramp = robot.wait_status(lambda m: m.fast_exit_ramp, since)
    assert ramp.state == FAST and ramp.fast_mode
    back = robot.wait_status(lambda m: m.state == POLICY, since, timeout=4.0)
    assert not back.fast_mode
    assert 1.0 - RATE_VX * PERIOD_US * 1e-6 - 1e-6 <= back.cmd_vx <= 1.0 + 1e-6
    with robot.cond:
        seen = [m for m in robot.statuses[i_fast:] if m.seq <= back.seq]
    vx = np.array([m.cmd_vx for m in seen])
    ticks = np.diff([m.seq for m in seen])
    # Rate limit: at most RATE_VX * dt per tick, dt capped at two periods for a late tick.
    assert np.all(np.abs(np.diff(vx)) <= RATE_VX * 0.04 * ticks + 1e-5), "command rate limit"
    in_ramp = [m for m in seen if m.fast_exit_ramp]
    assert all(m.state == FAST and m.cmd_vx > 1.0 for m in in_ramp)
    ramp_s = (back.utime - t_leave) / 1e6

    with robot.cond:
        cmds = list(robot.cmds)
        policy_statuses = [m for m in robot.statuses if m.state in (POLICY, FAST)]
    q = np.array([c.q_des for c in cmds], dtype=np.float32)
    assert np.all(q >= lower) and np.all(q <= upper)
    assert all(np.isfinite(c.q_des).all() for c in cmds)
    lat = np.array([m.latency_us for m in policy_statuses])
    jit = np.array([m.jitter_us for m in policy_statuses])
    TIMING.update({
        "transition_ms": {"PASSIVE->STAND": ms_stand, "STAND->POLICY": ms_policy,
                          "POLICY->FAST": ms_fast},
        "fast_exit_ramp_s": {"from_cmd_vx": float(ramp.cmd_vx), "duration_s": ramp_s},
        "policy_ticks": int(lat.size),
        "latency_us": {"median": float(np.median(lat)), "p99": float(np.percentile(lat, 99)),
                       "max": float(lat.max())},
        "jitter_us": {"median": float(np.median(jit)), "p99": float(np.percentile(jit, 99)),
                      "max": float(jit.max())},
    })
    print("g1_fsm timing:", json.dumps(TIMING))


def test_fast_requested_in_stand_is_refused_and_reported(rig):
    robot, _fsm, _b = rig
    robot.wait_status(lambda m: m.last_low_state_seq > 0)
    request_and_wait(robot, STAND, request=STAND)
    since = robot.mark()
    robot.operator(fast=1)
    s = robot.wait_status(lambda m: m.refused_requests == 1, since)
    assert s.state == STAND and not s.fast_mode
    assert (s.last_refused_state, s.last_refused_from, s.last_refused_reason) == (FAST, STAND, 1)


def test_silent_robot_damps_within_100_ms(rig):
    robot, _fsm, b = rig
    robot.wait_status(lambda m: m.last_low_state_seq > 0)
    request_and_wait(robot, STAND, request=STAND)
    robot.publishing.clear()
    time.sleep(0.005)
    t_last = robot.last_pub_us
    since = robot.mark()
    s = robot.wait_status(lambda m: m.state == DAMP, since, timeout=1.0)
    detect_ms = (s.utime - t_last) / 1000.0
    TIMING["stale_to_damp_ms"] = detect_ms
    print(f"g1_fsm: last low state -> DAMP status {detect_ms:.1f} ms, age {s.low_state_age_us} us")
    assert STALE_US / 1000.0 < detect_ms <= 100.0
    assert s.fault_bits & FAULT_STALE
    assert STALE_US < s.low_state_age_us <= 100000
    c = robot.cmd_after(s)
    np.testing.assert_array_equal(c.kp, np.zeros(29))
    np.testing.assert_array_equal(np.float32(c.kd), motor_order(b, b["damping"]["kd"]))
    # DAMP leaves only to PASSIVE, and only once low states are back.
    since = robot.mark()
    robot.operator(request=PASSIVE)
    s = robot.wait_status(lambda m: m.refused_requests >= 1, since)
    assert s.state == DAMP and s.last_refused_reason == 2
    robot.publishing.set()
    time.sleep(0.05)
    s, _ = request_and_wait(robot, PASSIVE, request=PASSIVE)
    assert s.fault_bits == 0


def test_garbage_on_state_and_operator_channels_is_counted_and_ignored(rig):
    robot, _fsm, _b = rig
    robot.wait_status(lambda m: m.last_low_state_seq > 0)
    rng = np.random.default_rng(5)
    for n in range(20):
        robot.publish_raw("G1_LOW_STATE", rng.bytes(int(rng.integers(0, 600))))
        robot.publish_raw("G1_OPERATOR", rng.bytes(int(rng.integers(0, 60))))
    op = operator_t()
    op.request_state = STAND
    robot.publish_raw("G1_LOW_STATE", op.encode())                  # wrong type
    robot.publish_raw("G1_LOW_STATE", robot.state_msg(1).encode()[:-3])  # truncated
    robot.publish_raw("G1_OPERATOR", robot.state_msg(1).encode())   # wrong type
    op.request_state = 9
    robot.publish_raw("G1_OPERATOR", op.encode())                   # out-of-range field
    s = robot.wait_status(lambda m: m.dropped_low_state == 22 and m.dropped_operator == 22)
    assert s.dropped_messages == 44
    assert s.state == PASSIVE and s.refused_requests == 0 and s.fault_bits == 0
    later = robot.wait_status(lambda m: m.seq >= s.seq + 10)
    assert later.state == PASSIVE and later.last_low_state_seq > s.last_low_state_seq


def test_nan_low_state_damps(rig):
    robot, _fsm, _b = rig
    robot.wait_status(lambda m: m.last_low_state_seq > 0)
    request_and_wait(robot, POLICY, request=POLICY)
    bad = robot.state_msg(10 ** 6)
    bad.dq[4] = float("nan")
    since = robot.mark()
    robot.publish_state(bad)
    s = robot.wait_status(lambda m: m.state == DAMP, since)
    assert s.fault_bits & FAULT_NAN_STATE and s.nonfinite_low_states == 1
    assert np.isfinite(robot.cmd_after(s).q_des).all()


def test_estop_damps_from_policy_and_only_passive_leaves_damp(rig):
    robot, _fsm, _b = rig
    robot.wait_status(lambda m: m.last_low_state_seq > 0)
    request_and_wait(robot, POLICY, request=POLICY)
    s, ms = request_and_wait(robot, DAMP, estop=True)
    TIMING["estop_to_damp_ms"] = ms
    assert s.fault_bits & FAULT_ESTOP
    since = robot.mark()
    robot.operator(request=STAND)
    robot.operator(request=POLICY)
    s = robot.wait_status(lambda m: m.refused_requests == 2, since)
    assert s.state == DAMP and s.last_refused_state == POLICY
    s, _ = request_and_wait(robot, PASSIVE, request=PASSIVE)
    assert s.fault_bits == 0


@pytest.mark.parametrize("rig", [("--sync",)], indirect=True)
def test_sync_mode_answers_each_low_state_once_and_is_deterministic(rig):
    robot, _fsm, b = rig

    def step(seq: int) -> low_cmd_t:
        """Publishes low state `seq` and returns the one low_cmd that answers it."""
        with robot.cond:
            n = len(robot.cmds)
        robot.publish_state(robot.state_msg(seq))
        with robot.cond:
            ok = robot.cond.wait_for(lambda: len(robot.cmds) > n, timeout=1.0)
            assert ok, f"no low_cmd for low_state {seq}"
            return robot.cmds[n]

    # Start-up: g1_fsm subscribes some time after it starts; offer low state 1 until it answers
    # (a repeated seq is answered with the same command, never a new tick).
    deadline = time.monotonic() + 10.0
    while not robot.cmds:
        assert time.monotonic() < deadline, "g1_fsm never answered low state 1"
        robot.publish_state(robot.state_msg(1))
        time.sleep(0.01)
    time.sleep(0.01)
    with robot.cond:
        assert {c.seq for c in robot.cmds} == {1}
        ticks_at_start = [m.seq for m in robot.statuses]
        del robot.cmds[:]
    assert ticks_at_start == [1], "only the first arrival of seq 1 is a tick"

    replies = [step(k) for k in range(2, 11)]
    assert [c.seq for c in replies] == list(range(2, 11))
    again = step(10)  # the same state again: the same command again, no new tick
    assert again.seq == 10 and list(again.q_des) == list(replies[-1].q_des)
    # STAND in control time: duration_s / policy_dt_s ticks to reach default_pos exactly.
    robot.operator(request=STAND)
    n_stand = round(b["stand"]["duration_s"] / b["timing"]["policy_dt_s"])
    default = np.clip(motor_order(b, b["joints"]["default_pos"]),
                      motor_order(b, b["joints"]["pos_lower"]), motor_order(b, b["joints"]["pos_upper"]))
    stand = [step(k) for k in range(11, 11 + n_stand + 2)]
    np.testing.assert_array_equal(np.float32(stand[0].q_des), np.clip(robot.q, -10, 10))
    assert not np.array_equal(np.float32(stand[n_stand - 1].q_des), default)
    np.testing.assert_array_equal(np.float32(stand[n_stand].q_des), default)
    with robot.cond:
        assert len(robot.cmds) == 9 + 1 + len(stand)
        statuses = list(robot.statuses)
    assert all(m.sync_mode for m in statuses)
    assert [m.state for m in statuses][-1] == STAND
    # The watchdog runs on the wall clock in --sync.
    t_last = robot.last_pub_us
    since = robot.mark()
    s = robot.wait_status(lambda m: m.state == DAMP, since, timeout=1.0)
    TIMING["sync_stale_to_damp_ms"] = (s.utime - t_last) / 1000.0
    assert STALE_US / 1000.0 < (s.utime - t_last) / 1000.0 <= 100.0


@pytest.mark.parametrize("rig", [("--sync",)], indirect=True)
def test_sync_mode_never_sends_a_command_no_tick_computed(rig):
    # A first low state that is non-finite gives g1_fsm nothing to act on: its repeats (a plant
    # re-sending it) must not be "answered again" with a command that was never computed.
    robot, _fsm, b = rig
    bad = robot.state_msg(0)
    bad.dq[3] = float("nan")
    deadline = time.monotonic() + 10.0
    while robot.mark() == 0:
        assert time.monotonic() < deadline, "g1_fsm never ticked on the non-finite low state"
        robot.publish_state(bad)
        time.sleep(0.01)
    for _ in range(5):
        robot.publish_state(bad)
        time.sleep(0.005)
    s = robot.wait_status(lambda m: m.nonfinite_low_states >= 6)
    assert s.state == DAMP and s.fault_bits & FAULT_NAN_STATE and s.last_low_state_seq == -1
    with robot.cond:
        assert robot.cmds == [], [c.seq for c in robot.cmds]
    # The first finite state is answered, once, with DAMP's command at its pose.
    with robot.cond:
        n = len(robot.cmds)
    robot.publish_state(robot.state_msg(1))
    with robot.cond:
        assert robot.cond.wait_for(lambda: len(robot.cmds) > n, timeout=1.0), "no low_cmd for low_state 1"
        c = robot.cmds[n]
    assert c.seq == 1
    np.testing.assert_array_equal(c.kp, np.zeros(29))
    np.testing.assert_array_equal(np.float32(c.kd), motor_order(b, b["damping"]["kd"]))
    np.testing.assert_array_equal(np.float32(c.q_des), np.clip(robot.q, motor_order(b, b["joints"]["pos_lower"]),
                                                              motor_order(b, b["joints"]["pos_upper"])))


def test_keyboard_in_a_terminal_drives_the_same_path_and_raw_mode_is_restored(fixture_bundle, tmp_path):
    """g1_fsm on a pseudo-terminal: keys 2, 3, f, w, x act like the operator channel; the
    terminal's settings are the same after SIGTERM as before; --log writes JSON lines."""
    require_netns()
    import pty
    import termios

    bundle_dir, bundle = fixture_bundle
    url = f"udpm://239.255.76.67:{next(_ports)}?ttl=0"
    master, slave = pty.openpty()
    before = termios.tcgetattr(slave)
    robot = Robot(url, bundle)
    log = tmp_path / "fsm.jsonl"
    fsm = Fsm(bundle_dir, url, "--log", str(log), stdin=slave)
    try:
        robot.wait_status(lambda m: m.last_low_state_seq > 0, timeout=5.0)
        assert termios.tcgetattr(slave)[3] & termios.ICANON == 0, "raw (non-canonical) while running"
        for key, state in ((b"2", STAND), (b"3", POLICY), (b"f", FAST)):
            since = robot.mark()
            os.write(master, key)
            robot.wait_status(lambda m, st=state: m.state == st, since)
        since = robot.mark()
        os.write(master, b"www")
        s = robot.wait_status(lambda m: m.cmd_vx > 0.0, since)
        assert s.state == FAST
        since = robot.mark()
        os.write(master, b"\x1b")  # a lone Esc is the e-stop
        s = robot.wait_status(lambda m: m.state == DAMP, since)
        assert s.fault_bits & FAULT_ESTOP
    finally:
        robot.close()
        rc, err = fsm.close()
    after = termios.tcgetattr(slave)
    os.close(master)
    os.close(slave)
    assert rc == 0, err
    assert after == before
    lines = [json.loads(line) for line in log.read_text().splitlines()]
    states = [line["state"] for line in lines if "state" in line]
    events = [line["event"] for line in lines if "event" in line]
    assert {"PASSIVE", "STAND", "POLICY", "FAST", "DAMP"} <= set(states)
    assert "POLICY -> FAST (request FAST)" in events
