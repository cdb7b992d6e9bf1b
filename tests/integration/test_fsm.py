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
FAULT_FROZEN, FAULT_OVERFLOW = S.FAULT_FROZEN_STATE, S.FAULT_OPERATOR_OVERFLOW
POSE_OFFSET_RAD = 0.05   # the robot stands this far from default_pos in every joint
RATE_VX = deploy.FSM_RATE_LIMIT[0]       # m/s^2
STALE_US = deploy.FSM_STALE_LIMIT_US     # no low state for longer -> DAMP
SYNC_WALL_US = deploy.FSM_SYNC_WALL_LIMIT_US  # --sync: no new low state for this wall time -> DAMP
QUEUE = deploy.FSM_OPERATOR_QUEUE_SIZE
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
        self.frozen: low_state_t | None = None
        self.tick: int | None = None  # low_state_t.tick of every state (the source's clock)
        self.last_pub_us = 0
        self.max_gap_us = 0  # longest pause of the 500 Hz publisher (a loaded machine can stall it)
        self.pub_lock = threading.Lock()
        self.threads = [threading.Thread(target=self._handle_loop, daemon=True)]
        self.threads.append(threading.Thread(target=self._publish_loop, daemon=True))
        for t in self.threads:
            t.start()

    def state_msg(self, seq: int, utime_us: int | None = None) -> low_state_t:
        """Low state ``seq`` of the still robot; utime: the sender's clock (default: now; a
        plant's time in --sync tests)."""
        m = low_state_t()
        m.utime = now_us() if utime_us is None else utime_us
        m.seq = seq
        m.q = [float(v) for v in self.q]
        m.dq = [0.0] * 29
        m.tau_est = [0.0] * 29
        m.imu_quat_wxyz = [1.0, 0.0, 0.0, 0.0]
        m.imu_gyro_b = [0.0, 0.0, 0.0]
        m.imu_acc_b = [0.0, 0.0, 9.81]
        m.tick = 0 if self.tick is None else self.tick  # 0: no source clock (not checked)
        return m

    def publish_state(self, msg: low_state_t | None = None) -> int:
        with self.pub_lock:
            if msg is None and self.frozen is not None:
                msg = self.frozen  # a stuck driver: the same seq and the same bytes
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


@pytest.mark.parametrize("rig", [("--sync",)], indirect=True)
def test_walks_passive_stand_policy_fast_policy(rig):
    """The walk through the states in lockstep (--sync: one tick per low state, the plant's time),
    so that no step depends on how fast the machine is: gains and targets per state, STAND's
    interpolation in ticks, the fast exit ramp and the command rate limit exact per tick."""
    robot, _fsm, b = rig
    lower = motor_order(b, b["joints"]["pos_lower"])
    upper = motor_order(b, b["joints"]["pos_upper"])
    dt = b["timing"]["policy_dt_s"]
    p = SyncStepper(robot)

    def cmd_of(status):
        return robot.cmd_after(status)

    s = p.step()
    assert s.state == PASSIVE
    c = cmd_of(s)
    np.testing.assert_array_equal(c.kp, np.zeros(29))
    np.testing.assert_array_equal(np.float32(c.kd), motor_order(b, b["damping"]["kd"]))
    np.testing.assert_array_equal(np.float32(c.q_des), np.clip(robot.q, lower, upper))

    robot.operator(request=STAND)
    s = p.step()
    assert s.state == STAND
    c = cmd_of(s)
    np.testing.assert_array_equal(np.float32(c.kp), motor_order(b, b["stand"]["kp"]))
    np.testing.assert_array_equal(np.float32(c.kd), motor_order(b, b["stand"]["kd"]))
    np.testing.assert_array_equal(np.float32(c.q_des), np.clip(robot.q, lower, upper))  # alpha = 0
    for _ in range(round(b["stand"]["duration_s"] / dt)):
        s = p.step()
    np.testing.assert_array_equal(np.float32(cmd_of(s).q_des),
                                  np.clip(motor_order(b, b["joints"]["default_pos"]), lower, upper))

    robot.operator(request=POLICY)
    s = p.step()
    assert s.state == POLICY
    c = cmd_of(s)
    np.testing.assert_array_equal(np.float32(c.kp), motor_order(b, b["joints"]["kp"]))
    np.testing.assert_array_equal(np.float32(c.kd), motor_order(b, b["joints"]["kd"]))

    robot.operator(fast=1, vx=2.0)
    s = p.step()
    assert s.state == FAST and s.fast_mode and not s.fast_exit_ramp
    seen = [s]
    while seen[-1].cmd_vx < 1.5:
        assert len(seen) < 2.0 / (RATE_VX * dt), "the command never reached 1.5 m/s"
        seen.append(p.step())
    assert seen[-1].state == FAST and seen[-1].cmd_vx <= 3.0
    robot.operator(fast=0, vx=2.0)
    ramp = p.step()
    assert ramp.state == FAST and ramp.fast_mode and ramp.fast_exit_ramp
    seen.append(ramp)
    while seen[-1].state != POLICY:
        assert len(seen) < 10.0 / dt, "the fast exit ramp never ended"
        seen.append(p.step())
    back = seen[-1]
    assert not back.fast_mode
    assert 1.0 - RATE_VX * dt - 1e-6 <= back.cmd_vx <= 1.0 + 1e-6
    vx = np.array([m.cmd_vx for m in seen])
    assert np.all(np.abs(np.diff(vx)) <= RATE_VX * dt + 1e-5), "command rate limit, per tick"
    in_ramp = [m for m in seen if m.fast_exit_ramp]
    assert in_ramp and all(m.state == FAST and m.cmd_vx > 1.0 for m in in_ramp)
    TIMING["fast_exit_ramp_ticks"] = len(in_ramp)

    with robot.cond:
        cmds = list(robot.cmds)
    q = np.array([c.q_des for c in cmds], dtype=np.float32)
    assert np.all(q >= lower) and np.all(q <= upper)
    assert all(np.isfinite(c.q_des).all() for c in cmds)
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
    assert STALE_US / 1000.0 < detect_ms
    assert s.fault_bits & FAULT_STALE
    # Measured on g1_fsm's own clock, whatever the machine's load: the first tick that saw the
    # newest state older than the limit damped (the tick before it saw it within the limit).
    with robot.cond:
        before = [m for m in robot.statuses[since:] if m.seq < s.seq]
    assert STALE_US < s.low_state_age_us
    if before and before[-1].seq == s.seq - 1:
        assert before[-1].state == STAND and before[-1].low_state_age_us <= STALE_US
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


@pytest.mark.parametrize("rig", [("--sync",)], indirect=True)
def test_garbage_on_state_and_operator_channels_is_counted_and_ignored(rig):
    """In lockstep, so that the counts are read from the tick after the garbage, whatever the
    machine's speed: undecodable messages are counted per channel and change nothing."""
    robot, _fsm, _b = rig
    p = SyncStepper(robot)
    rng = np.random.default_rng(5)
    for n in range(20):
        robot.publish_raw("G1_LOW_STATE", rng.bytes(int(rng.integers(0, 600))))
        robot.publish_raw("G1_OPERATOR", rng.bytes(int(rng.integers(0, 60))))
        time.sleep(0.001)
    op = operator_t()
    op.request_state = STAND
    robot.publish_raw("G1_LOW_STATE", op.encode())                  # wrong type
    robot.publish_raw("G1_LOW_STATE", robot.state_msg(1).encode()[:-3])  # truncated
    robot.publish_raw("G1_OPERATOR", robot.state_msg(1).encode())   # wrong type
    op.request_state = 9
    robot.publish_raw("G1_OPERATOR", op.encode())                   # out-of-range field
    s = p.step()
    assert s.dropped_low_state == 22 and s.dropped_operator == 22 and s.dropped_messages == 44
    assert s.state == PASSIVE and s.refused_requests == 0 and s.fault_bits == 0
    for _ in range(10):
        later = p.step()
    assert later.state == PASSIVE and later.last_low_state_seq == s.last_low_state_seq + 10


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
        """Publishes low state `seq` (plant time seq * 20 ms) and returns the one low_cmd that answers it."""
        with robot.cond:
            n = len(robot.cmds)
        robot.publish_state(robot.state_msg(seq, seq * PERIOD_US))
        with robot.cond:
            ok = robot.cond.wait_for(lambda: len(robot.cmds) > n, timeout=1.0)
            assert ok, f"no low_cmd for low_state {seq}"
            return robot.cmds[n]

    # Start-up: g1_fsm subscribes some time after it starts; offer low state 1 until it answers
    # (a repeated seq is answered with the same command, never a new tick).
    deadline = time.monotonic() + 10.0
    while not robot.cmds:
        assert time.monotonic() < deadline, "g1_fsm never answered low state 1"
        robot.publish_state(robot.state_msg(1, PERIOD_US))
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
    # Staleness is in the plant's time: a pause of the plant on the wall clock (a busy machine)
    # longer than the stale limit is no fault...
    time.sleep(3 * STALE_US / 1e6)
    k = 11 + len(stand)
    c = step(k)
    assert c.seq == k and list(c.kp) == list(stand[-1].kp)
    s = robot.wait_status(lambda m: m.last_low_state_seq == k)
    assert s.state == STAND and s.fault_bits == 0
    # ... but a plant that ran more than the stale limit of its own time without us is,
    robot.publish_state(robot.state_msg(k + 1, (k + 1) * PERIOD_US + STALE_US))
    s = robot.wait_status(lambda m: m.last_low_state_seq == k + 1, timeout=2.0)
    assert s.state == DAMP and s.fault_bits == FAULT_STALE
    robot.publish_state(robot.state_msg(k + 2, (k + 2) * PERIOD_US + STALE_US))
    s = robot.wait_status(lambda m: m.last_low_state_seq == k + 2, timeout=2.0)
    assert s.state == DAMP
    robot.operator(request=PASSIVE)
    robot.publish_state(robot.state_msg(k + 3, (k + 3) * PERIOD_US + STALE_US))
    s = robot.wait_status(lambda m: m.last_low_state_seq == k + 3, timeout=2.0)
    assert s.state == PASSIVE
    # ... and a dead plant is caught by the wall-clock bound (FSM_SYNC_WALL_LIMIT_US).
    t_last = robot.last_pub_us
    since = robot.mark()
    s = robot.wait_status(lambda m: m.state == DAMP, since, timeout=SYNC_WALL_US / 1e6 + 5.0)
    TIMING["sync_dead_plant_to_damp_ms"] = (s.utime - t_last) / 1000.0
    assert (s.utime - t_last) > SYNC_WALL_US and s.fault_bits == FAULT_STALE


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


class SyncStepper:
    """Drives g1_fsm --sync as a lockstep plant: each step is one low state (plant time seq * 20 ms)
    answered by one low_cmd; operator messages sent before a step land in that step's tick."""

    def __init__(self, robot: Robot):
        self.robot = robot
        self.seq = 1
        deadline = time.monotonic() + 10.0
        while not robot.cmds:
            assert time.monotonic() < deadline, "g1_fsm never answered low state 1"
            robot.publish_state(robot.state_msg(1, PERIOD_US))
            time.sleep(0.01)

    def step(self) -> fsm_status_t:
        """The next low state; returns the status of the tick that answered it."""
        self.seq += 1
        seq = self.seq
        self.robot.publish_state(self.robot.state_msg(seq, seq * PERIOD_US))
        return self.robot.wait_status(lambda m: m.last_low_state_seq == seq, timeout=5.0)

    def burst(self, ops: list[dict]) -> None:
        """Operator messages, paced (5 per ms) so that the kernel's socket buffer (about 200
        datagrams) does not overflow while g1_fsm waits for a core on a loaded machine. They
        all precede the next step's low state, so they land in one tick however long they take
        (well inside the 1 s wall-clock bound)."""
        for i, op in enumerate(ops):
            self.robot.operator(**op)
            if i % 5 == 4:
                time.sleep(0.001)


@pytest.mark.parametrize("rig", [("--sync",)], indirect=True)
def test_operator_burst_coalesces_set_points_keeps_requests_and_reports_overflow(rig):
    """Issue 32, item 1: in one tick, a burst of set points ending in vx = 0 leaves vx = 0 (the
    newest wins); a request after hundreds of set points is acted on; more distinct requests
    than the queue holds damp (FAULT_OPERATOR_OVERFLOW), counted in operator_overflow and on
    stderr. --sync makes "one tick" exact: every message of a burst precedes the low state."""
    robot, fsm, _b = rig
    p = SyncStepper(robot)
    robot.operator(request=POLICY)
    assert p.step().state == POLICY
    for burst in (100, 300):
        p.burst([{"vx": 1.0}] * burst + [{"vx": 0.0}])
        s = p.step()
        assert s.state == POLICY and s.operator_overflow == 0
        for _ in range(10):
            s = p.step()
            assert s.cmd_vx == 0.0, "the newest set point (vx = 0) was lost"
    assert 0 < s.operator_coalesced <= 100 + 300
    p.burst([{"vx": 0.5}] * 300 + [{"request": PASSIVE}])
    s = p.step()
    assert s.state == PASSIVE and s.refused_requests == 0 and s.operator_overflow == 0
    # More distinct requests than the queue holds: DAMP, counted on its own, said on stderr.
    robot.operator(request=STAND)
    assert p.step().state == STAND
    before = s.operator_coalesced
    p.burst([{"request": POLICY if i % 2 else STAND} for i in range(QUEUE + 100)])
    s = p.step()
    assert s.state == DAMP and s.fault_bits & FAULT_OVERFLOW and s.refused_requests == 0
    # Of the 100 beyond the queue, those that repeat the newest queued request merge into it
    # (half, if none is lost on the way); the others are counted on their own.
    assert s.operator_overflow >= 1 and s.operator_overflow + s.operator_coalesced - before <= 100
    # An e-stop inside a flood acts.
    robot.operator(request=PASSIVE)
    assert p.step().state == PASSIVE
    robot.operator(request=POLICY)
    assert p.step().state == POLICY
    p.burst([{"vx": 1.0}] * 200 + [{"estop": True}] + [{"request": POLICY}] * 200)
    s = p.step()
    assert s.state == DAMP and s.fault_bits & FAULT_ESTOP
    rc, err = fsm.close()
    assert rc == 0 and "operator queue full" in err, err


def test_frozen_low_state_source_damps_and_a_backward_seq_is_dropped(rig):
    """Issue 32, item 2: a low state that keeps arriving with the same seq and bytes (a stuck
    driver) damps with FAULT_FROZEN_STATE; after it, a restarted source (seq from 1 again)
    can bring g1_fsm back to PASSIVE; a single older seq later is dropped and counted."""
    robot, _fsm, _b = rig
    robot.wait_status(lambda m: m.last_low_state_seq > 0)
    request_and_wait(robot, POLICY, request=POLICY)
    with robot.pub_lock:
        robot.frozen = robot.state_msg(robot.seq)
        robot.max_gap_us = 0
    since = robot.mark()
    s = robot.wait_status(lambda m: m.state == DAMP, since, timeout=5.0)
    assert s.last_low_state_seq == robot.frozen.seq and s.repeated_low_states > 0
    if robot.max_gap_us < STALE_US:  # the publisher kept repeating within the limit
        assert s.fault_bits == FAULT_FROZEN, s.fault_bits
    else:  # a stall of this process longer than the limit reads as silence
        assert s.fault_bits & (FAULT_FROZEN | FAULT_STALE)
    with robot.pub_lock:
        robot.frozen = None
        robot.seq = 0  # the driver restarts: seq from 1, below the held one
    s = robot.wait_status(lambda m: m.backward_low_states > 0 and 0 < m.last_low_state_seq < 1000)
    assert s.state == DAMP
    s, _ = request_and_wait(robot, PASSIVE, request=PASSIVE)
    assert s.fault_bits == 0
    before = s.backward_low_states
    robot.publish_state(robot.state_msg(1))
    s = robot.wait_status(lambda m: m.backward_low_states == before + 1)
    assert s.state == PASSIVE and s.last_low_state_seq > 1


def test_new_seqs_with_a_stuck_source_tick_damp_as_frozen(rig):
    """Issue 32, item 2, the bridge's case: new seqs whose low_state_t.tick (the robot's own
    clock, passed on by g1_bridge) no longer advances are a frozen source too."""
    robot, _fsm, _b = rig
    robot.wait_status(lambda m: m.last_low_state_seq > 0)
    request_and_wait(robot, POLICY, request=POLICY)
    with robot.pub_lock:
        robot.tick = 123456  # from now on every state carries the same tick
        robot.max_gap_us = 0
    since = robot.mark()
    s = robot.wait_status(lambda m: m.state == DAMP, since, timeout=5.0)
    assert s.repeated_low_states == 0  # every seq was new
    if robot.max_gap_us < STALE_US:
        assert s.fault_bits == FAULT_FROZEN, s.fault_bits
    else:
        assert s.fault_bits & (FAULT_FROZEN | FAULT_STALE)
    with robot.pub_lock:
        robot.tick = None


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
