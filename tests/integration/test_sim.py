"""g1_sim as a process over LCM, driven by a Python client (no g1_fsm): CLI errors, the motor
order, lockstep stepping and determinism, limp on stale and non-finite commands, the scenarios,
real-time pacing. Runs only inside scripts/netns.sh (multicast stays on lo)."""

from __future__ import annotations

import math
import re
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

import bench_sim as harness
from sdamp.cmake_build import lcm_types
from sdamp.robot import deploy, g1

pytestmark = pytest.mark.skipif(not harness.in_netns(),
                                reason="LCM tests run inside scripts/netns.sh (private network namespace)")

SCENE = harness.ROOT / "assets" / "g1" / "scene.xml"
SUBSTEPS = round(deploy.SIM_CONTROL_PERIOD_S / deploy.SIM_DT_S)  # per control period, g1_sim's defaults
PORTS = iter(range(7820, 7900))


@pytest.fixture(scope="module")
def msgs():
    assert harness.SIM_BIN.exists(), f"{harness.SIM_BIN} not built (set SDAMP_BUILD_DIR)"
    assert SCENE.exists(), f"{SCENE} missing"
    return lcm_types()


def stand_cmd(msgs, seq: int, tau_ff=None, kp=None):
    c = msgs.low_cmd_t()
    c.utime = 0
    c.seq = seq
    c.q_des = [float(x) for x in g1.DEFAULT_JOINT_POS]
    c.dq_des = [0.0] * 29
    c.kp = [float(x) for x in (g1.STAND_KP if kp is None else kp)]
    c.kd = [float(x) for x in g1.STAND_KD]
    c.tau_ff = [0.0] * 29 if tau_ff is None else list(tau_ff)
    return c


class Lockstep:
    """A g1_sim --lockstep process and a client that answers each low_state by seq."""

    def __init__(self, msgs, *args: str):
        self.msgs = msgs
        self.url = harness.lcm_url(next(PORTS))
        self.bus = harness.Bus(self.url)
        self.bus.listen("G1_LOW_STATE", msgs.low_state_t)
        self.bus.listen("G1_SIM_TRUTH", msgs.sim_truth_t)
        self.proc = harness.start_plant(self.url, "--lockstep", *args)
        self.last_seq = -1

    def next_state(self, timeout_s: float = 5.0):
        """The newest low state with a seq above the last one returned. g1_sim --lockstep
        re-sends its state after --resend wall seconds without a command (a loaded machine),
        so the same seq may arrive more than once: taken once, by seq, never by arrival count."""
        states = self.bus.msgs["G1_LOW_STATE"]
        assert self.bus.wait(lambda: states and states[-1][1].seq > self.last_seq, timeout_s), "no low_state from g1_sim"
        _, s, raw = max((m for m in states if m[1].seq > self.last_seq), key=lambda m: m[1].seq)
        self.last_seq = s.seq
        return s, raw

    def truth(self, seq: int):
        truths = self.bus.msgs["G1_SIM_TRUTH"]
        assert self.bus.wait(lambda: any(t.seq == seq for _, t, _ in truths), 5.0)
        return next(t for _, t, _ in truths if t.seq == seq)

    def close(self) -> str:
        return harness.stop(self.proc)


def run_g1_sim(*args: str, timeout: float = 20.0) -> subprocess.CompletedProcess:
    return subprocess.run([str(harness.SIM_BIN), "--no-keyboard", *args], capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL)


@pytest.mark.parametrize("args, needle", [
    (["--dt", "abc"], "--dt"),
    (["--dt", "0"], "--dt"),
    (["--scenario", "moon"], "moon"),
    (["--frobnicate"], "--frobnicate"),
    (["--lockstep", "--control-period", "0.003"], "--control-period"),
    (["--seed", "x"], "--seed"),
])
def test_bad_flags_exit_2_naming_them(msgs, args, needle):
    r = run_g1_sim(*args)
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr


def test_help_exits_0_and_lists_the_cli(msgs):
    r = run_g1_sim("--help")
    assert r.returncode == 0
    for flag in ("--model", "--dt", "--lockstep", "--realtime", "--lcm-url", "--scenario", "--seed",
                 "--duration", "--headless"):
        assert flag in r.stdout


@pytest.mark.parametrize("drop, needle", [
    ('<accelerometer name="imu_acc"', "missing sensor 'imu_acc'"),
    ('<touch name="right_foot_touch"', "missing sensor 'right_foot_touch'"),
    ('<motor name="left_knee_joint"', "missing actuator 'left_knee_joint'"),
])
def test_model_without_a_needed_item_exits_2_naming_it(msgs, tmp_path: Path, drop, needle):
    robot = (SCENE.parent / "g1_29dof.xml").read_text()
    lines = [ln for ln in robot.splitlines() if drop not in ln]
    assert len(lines) == len(robot.splitlines()) - 1, f"{drop!r} not found once in the model"
    (tmp_path / "g1_29dof.xml").write_text("\n".join(lines))
    (tmp_path / "scene.xml").write_text(SCENE.read_text())
    r = run_g1_sim("--model", str(tmp_path / "scene.xml"), "--lockstep")
    assert r.returncode == 2
    assert needle in r.stderr, r.stderr


def test_motor_order_and_effort_limits_are_g1_py(msgs):
    r = run_g1_sim("--list-motors")
    assert r.returncode == 0, r.stderr
    rows = [ln.split() for ln in r.stdout.splitlines()]
    assert [row[1] for row in rows] == list(g1.JOINT_NAMES)
    np.testing.assert_array_equal([float(row[3]) for row in rows], g1.EFFORT_LIMIT)
    np.testing.assert_array_equal([float(row[2]) for row in rows], -g1.EFFORT_LIMIT)


def test_lockstep_stands_ten_seconds_with_g1_stand_gains(msgs):
    """The plant alone under g1.py's STAND gains at the default pose, one command per state."""
    ls = Lockstep(msgs, "--duration", "10")
    try:
        first, _ = ls.next_state()
        assert first.seq == 0
        assert list(ls.truth(0).support_substeps) == [0, 0, 0, 0]  # no physics step yet
        prev = first
        min_z = math.inf
        for n in range(500):
            ls.bus.publish("G1_LOW_CMD", stand_cmd(msgs, prev.seq))
            s, _ = ls.next_state()
            assert s.seq == prev.seq + 1
            assert s.utime - prev.utime == 20000  # one control period of simulated time, us
            # every physics step of the period on both feet
            assert list(ls.truth(s.seq).support_substeps) == [SUBSTEPS] * 4
            min_z = min(min_z, ls.truth(s.seq).base_pos_w[2])
            prev = s
        t = ls.truth(prev.seq)
        print(f"pelvis height after 10 s (lockstep, g1.py STAND gains): {t.base_pos_w[2]:.4f} m, "
              f"min {min_z:.4f} m")
        assert t.sim_time_s == pytest.approx(10.0, abs=1e-9)
        assert min_z >= 0.7
        assert not t.motors_limp
        assert list(t.foot_contact) == [1, 1]
        total_weight = sum(t.foot_force_n)
        assert 250.0 < total_weight < 450.0  # about m g of a 33 kg robot on two feet
    finally:
        err = ls.close()
    assert "commands taken 500" in err


def run_recorded(msgs, periods: int) -> list[bytes]:
    ls = Lockstep(msgs, "--scenario", "band", "--noise-q", "0.01", "--noise-gyro", "0.01",
                  "--latency", "0.004", "--seed", "3")
    out = []
    try:
        s, raw = ls.next_state()
        out.append(raw)
        rng = np.random.default_rng(1)
        for n in range(periods):
            if n == 30:
                ls.bus.publish("G1_SIM_CONTROL", harness.control_msg(1, msgs.sim_control_t.BAND_OFF))
            if n == 60:
                ls.bus.publish("G1_SIM_CONTROL",
                               harness.control_msg(2, msgs.sim_control_t.PUSH, impulse=(15.0, -5.0, 0.0)))
            cmd = stand_cmd(msgs, s.seq, tau_ff=rng.uniform(-2, 2, 29))
            ls.bus.publish("G1_LOW_CMD", cmd)
            s, raw = ls.next_state()
            out.append(raw + ls.truth(s.seq).encode())
    finally:
        ls.close()
    return out


def test_two_lockstep_runs_are_bit_identical(msgs):
    a = run_recorded(msgs, 100)
    b = run_recorded(msgs, 100)
    assert len(a) == len(b) == 101
    assert a == b


def test_stale_command_makes_the_motors_limp(msgs):
    """The command taken at a period's start is (period - dt) old at the sampled substep: with a
    period of g1_sim's command timeout + 5 dt it is 4 substeps over the timeout, so the state
    reports zero torque; with timeout - 5 dt it is 6 substeps under."""
    tau_ff = [1.0] * 29
    dt, timeout = deploy.SIM_DT_S, deploy.SIM_COMMAND_TIMEOUT_S
    for period, limp in ((timeout + 5 * dt, True), (timeout - 5 * dt, False)):
        ls = Lockstep(msgs, "--control-period", f"{period:.9g}", "--scenario", "band")
        try:
            s, _ = ls.next_state()
            ls.bus.publish("G1_LOW_CMD", stand_cmd(msgs, s.seq, tau_ff=tau_ff, kp=np.zeros(29)))
            s, _ = ls.next_state()
            t = ls.truth(s.seq)
            assert t.motors_limp == limp
            if limp:
                assert list(s.tau_est) == [0.0] * 29
            else:
                assert all(abs(x) > 0 for x in s.tau_est)
        finally:
            ls.close()


def test_nonfinite_command_is_dropped_counted_and_limp(msgs):
    ls = Lockstep(msgs, "--scenario", "band")
    try:
        s, _ = ls.next_state()
        ls.bus.publish("G1_LOW_CMD", stand_cmd(msgs, s.seq, tau_ff=[1.0] * 29, kp=np.zeros(29)))
        s, _ = ls.next_state()
        assert not ls.truth(s.seq).motors_limp
        bad = stand_cmd(msgs, s.seq)
        bad.kd[5] = float("nan")
        ls.bus.publish("G1_LOW_CMD", bad)
        s, _ = ls.next_state()
        t = ls.truth(s.seq)
        assert t.motors_limp
        assert t.commands_dropped == 1
        assert t.commands_applied == 1
        assert list(s.tau_est) == [0.0] * 29
        inf = stand_cmd(msgs, s.seq)
        inf.q_des[0] = float("inf")
        ls.bus.publish("G1_LOW_CMD", inf)
        s, _ = ls.next_state()
        assert ls.truth(s.seq).commands_dropped == 2
    finally:
        err = ls.close()
    assert "dropped 2 (non-finite 2" in err


def advance(ls: Lockstep, s, periods: int, cmd=None):
    for _ in range(periods):
        c = cmd(s.seq) if cmd else stand_cmd(ls.msgs, s.seq, kp=np.zeros(29))
        c.seq = s.seq
        ls.bus.publish("G1_LOW_CMD", c)
        s, _ = ls.next_state()
    return s


def test_scenarios_over_g1_sim_control(msgs):
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(SCENE))
    mass = model.body_subtreemass[model.body("pelvis").id]
    pelvis_mass = model.body_mass[model.body("pelvis").id]
    stand_z = model.key("stand").qpos[2]
    sc = msgs.sim_control_t
    ls = Lockstep(msgs)
    try:
        s, _ = ls.next_state()
        ls.bus.publish("G1_SIM_CONTROL", harness.control_msg(1, sc.RESET_PRONE))
        ls.bus.spin(0.05)
        s = advance(ls, s, 1)
        q = ls.truth(s.seq).base_quat_wxyz
        body_x_world_z = 2 * (q[1] * q[3] - q[0] * q[2])
        assert body_x_world_z < -0.9  # face down
        assert ls.truth(s.seq).base_pos_w[2] < 0.35

        ls.bus.publish("G1_SIM_CONTROL", harness.control_msg(2, sc.RESET_SUPINE))
        ls.bus.spin(0.05)
        s = advance(ls, s, 1)
        q = ls.truth(s.seq).base_quat_wxyz
        assert 2 * (q[1] * q[3] - q[0] * q[2]) > 0.9  # face up

        poses = []
        for seed in (4, 4, 5):
            ls.bus.publish("G1_SIM_CONTROL", harness.control_msg(3, sc.RESET_FALLEN, seed=seed))
            ls.bus.spin(0.05)
            ls.bus.publish("G1_LOW_CMD", stand_cmd(msgs, s.seq, kp=np.zeros(29)))
            s, _ = ls.next_state()
            poses.append(ls.truth(s.seq).base_quat_wxyz)
        assert poses[0] == poses[1] and poses[0] != poses[2]

        ls.bus.publish("G1_SIM_CONTROL", harness.control_msg(4, sc.RESET_STAND))
        ls.bus.publish("G1_SIM_CONTROL", harness.control_msg(5, sc.BAND_ON))
        ls.bus.spin(0.05)
        s = advance(ls, s, 150)  # 3 s hanging, motors limp (kp 0, kd stand)
        t = ls.truth(s.seq)
        assert t.band_active
        assert t.base_pos_w[2] == pytest.approx(stand_z + 0.1, abs=0.02)  # BandOptions hang clearance
        assert list(t.foot_contact) == [0, 0]
        assert list(t.support_substeps) == [SUBSTEPS, 0, 0, 0]  # a period off the floor

        ls.bus.publish("G1_SIM_CONTROL", harness.control_msg(6, sc.BAND_LOWER, band_lower_m=0.05))
        ls.bus.spin(0.05)
        s = advance(ls, s, 150)
        assert ls.truth(s.seq).base_pos_w[2] == pytest.approx(stand_z + 0.05, abs=0.02)

        v0 = ls.truth(s.seq).base_lin_vel_w[0]
        impulse = 20.0
        ls.bus.publish("G1_SIM_CONTROL", harness.control_msg(7, sc.PUSH, impulse=(impulse, 0.0, 0.0)))
        ls.bus.spin(0.05)
        s = advance(ls, s, 1)
        dv = ls.truth(s.seq).base_lin_vel_w[0] - v0
        # The pelvis takes the push: faster than the whole body's CoM would (J / M), slower than
        # the pelvis alone (J / m_pelvis) since the limbs follow it through the damped joints.
        assert impulse / mass < dv < impulse / pelvis_mass

        ls.bus.publish("G1_SIM_CONTROL", harness.control_msg(8, sc.BAND_OFF))
        ls.bus.publish("G1_SIM_CONTROL", harness.control_msg(9, 99))
        ls.bus.publish("G1_SIM_CONTROL", harness.control_msg(10, sc.BAND_LOWER, band_lower_m=-1.0))
        ls.bus.spin(0.05)
        s = advance(ls, s, 1)
        t = ls.truth(s.seq)
        assert not t.band_active
        assert t.controls_dropped == 2
    finally:
        err = ls.close()
    assert "unknown action 99" in err


def test_realtime_paces_to_the_wall_clock_and_publishes_at_500_hz(msgs):
    url = harness.lcm_url(next(PORTS))
    bus = harness.Bus(url)
    bus.listen("G1_LOW_STATE", msgs.low_state_t)
    t0 = time.monotonic()
    proc = harness.start_plant(url, "--realtime", "--state-rate", "500", "--duration", "1.0", "--scenario", "band")
    bus.wait(lambda: proc.poll() is not None, 20.0)
    bus.spin(0.1)
    wall = time.monotonic() - t0
    err = proc.communicate()[1]
    assert proc.returncode == 0, err
    seqs = [m.seq for _, m, _ in bus.msgs["G1_LOW_STATE"]]
    # seq 0 at start, then one every 2 ms of simulated time for 1 s: 501 published. This process
    # may miss some on a loaded machine (its socket buffer overflows while it is not scheduled),
    # so the oracle is the plant's own count: the last seq, in order, none twice.
    assert seqs[-1] == 500 and seqs == sorted(set(seqs)) and set(seqs) <= set(range(501))
    assert len(seqs) >= 250, f"received only {len(seqs)} of 501 low states"
    assert wall >= 1.0  # paced: never faster than the wall clock
    rtf = float(re.search(r"real-time factor ([0-9.]+)", err).group(1))
    assert rtf <= 1.01


def zero_cmd(msgs, seq: int, tau_ff=None):
    """No PD (kp = kd = 0): the motors apply tau_ff only."""
    c = stand_cmd(msgs, seq, tau_ff=tau_ff, kp=np.zeros(29))
    c.kd = [0.0] * 29
    return c


def pose_msg(msgs, seq: int, pos, quat_wxyz, joints):
    m = harness.control_msg(seq, msgs.sim_control_t.RESET_POSE)
    m.pose_base_pos_w = [float(x) for x in pos]
    m.pose_base_quat_wxyz = [float(x) for x in quat_wxyz]
    m.pose_joint_pos = [float(x) for x in joints]
    return m


def randomize_msg(msgs, seq: int, **fields):
    """RANDOMIZE with nominal values (the model as loaded, no noise, no latency) but ``fields``."""
    m = harness.control_msg(seq, msgs.sim_control_t.RANDOMIZE)
    m.kp_scale = m.kd_scale = m.motor_strength = 1.0
    for k, v in fields.items():
        setattr(m, k, v)
    m.num_bodies = len(m.body_mass_scale)
    return m


def assert_truth_joint_fields(t, s):
    """sim_truth_t's joint fields are there and finite; with no latency or noise they are the
    low state's q, dq and tau_est (those are float32 casts of the same sample)."""
    for field in (t.joint_pos, t.joint_vel, t.joint_tau):
        assert len(field) == 29 and np.isfinite(field).all()
    assert math.isfinite(t.nonfoot_force_max_n) and t.nonfoot_force_max_n >= 0.0
    np.testing.assert_array_equal(np.float32(t.joint_pos), np.float32(s.q))
    np.testing.assert_array_equal(np.float32(t.joint_vel), np.float32(s.dq))
    np.testing.assert_array_equal(np.float32(t.joint_tau), np.float32(s.tau_est))


def test_truth_joint_fields_and_nonfoot_force(msgs):
    """Standing under the STAND gains only the feet touch the floor (nonfoot 0); lying prone,
    settled, a non-foot contact carries part of the weight (0 < force < m g)."""
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(SCENE))
    weight = model.body_subtreemass[model.body("pelvis").id] * -model.opt.gravity[2]
    ls = Lockstep(msgs)
    try:
        s, _ = ls.next_state()
        t = ls.truth(s.seq)
        assert_truth_joint_fields(t, s)
        assert list(t.joint_tau) == [0.0] * 29  # no command yet: limp
        for _ in range(25):
            s = advance(ls, s, 1, cmd=lambda q: stand_cmd(msgs, q))
            t = ls.truth(s.seq)
            assert_truth_joint_fields(t, s)
            assert t.nonfoot_force_max_n == 0.0
            assert (np.abs(t.joint_tau) <= g1.EFFORT_LIMIT).all() and np.abs(t.joint_tau).max() > 0.0
        ls.bus.publish("G1_SIM_CONTROL", harness.control_msg(1, msgs.sim_control_t.RESET_PRONE))
        ls.bus.spin(0.05)
        s = advance(ls, s, 100)  # 2 s limp (kp 0, stand kd)
        t = ls.truth(s.seq)
        assert_truth_joint_fields(t, s)
        assert 1.0 < t.nonfoot_force_max_n < 1.05 * weight
        assert t.controls_dropped == 0
    finally:
        ls.close()


def test_reset_pose_and_randomize_over_g1_sim_control(msgs):
    """RESET_POSE high above the floor: after one period of free fall with zero torque the joints
    are the pose (clamped into the ranges, in motor order), the quaternion normalized, the pelvis
    fallen by semi-implicit Euler's g dt^2 n (n + 1) / 2. RANDOMIZE: motor_strength halves the
    effort limits; a bad num_bodies or quaternion is refused and counted."""
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(SCENE))
    jid = [model.joint(n).id for n in g1.JOINT_NAMES]
    lo, hi = model.jnt_range[jid, 0], model.jnt_range[jid, 1]
    knee = g1.JOINT_NAMES.index("left_knee_joint")
    elbow = g1.JOINT_NAMES.index("right_elbow_joint")
    joints = np.array(g1.DEFAULT_JOINT_POS, dtype=np.float64)
    joints[knee] = 10.0    # past the range: clamped to its upper end
    joints[elbow] = -10.0  # to its lower end
    joints[0] = 0.5 * (lo[0] + hi[0])
    want = np.clip(joints, lo, hi)
    assert want[knee] == hi[knee] and want[elbow] == lo[elbow]
    a = 0.3
    quat = [2 * math.cos(a), 2 * math.sin(a), 0.0, 0.0]  # norm 2
    z0 = 3.0
    ls = Lockstep(msgs)
    try:
        s, _ = ls.next_state()
        ls.bus.publish("G1_SIM_CONTROL", pose_msg(msgs, 1, (0.5, -0.3, z0), quat, joints))
        ls.bus.spin(0.05)
        s = advance(ls, s, 1, cmd=lambda q: zero_cmd(msgs, q))
        t = ls.truth(s.seq)
        assert t.controls_dropped == 0
        np.testing.assert_allclose(t.joint_pos, want, rtol=0, atol=1e-6)
        np.testing.assert_allclose(t.joint_vel, 0.0, atol=1e-4)
        np.testing.assert_allclose(t.base_quat_wxyz, [math.cos(a), math.sin(a), 0.0, 0.0], atol=1e-9)
        n, dt = SUBSTEPS, deploy.SIM_DT_S
        g = -model.opt.gravity[2]
        assert t.base_pos_w[0] == pytest.approx(0.5, abs=1e-9)
        assert t.base_pos_w[1] == pytest.approx(-0.3, abs=1e-9)
        assert t.base_pos_w[2] == pytest.approx(z0 - g * dt * dt * n * (n + 1) / 2, abs=1e-9)

        # Half strength: a saturating tau_ff gives half of every effort limit.
        ls.bus.publish("G1_SIM_CONTROL", randomize_msg(msgs, 2, motor_strength=0.5))
        ls.bus.spin(0.05)
        s = advance(ls, s, 1, cmd=lambda q: zero_cmd(msgs, q, tau_ff=[1000.0] * 29))
        t = ls.truth(s.seq)
        assert t.controls_dropped == 0
        np.testing.assert_array_equal(t.joint_tau, np.float32(0.5 * g1.EFFORT_LIMIT))
        np.testing.assert_array_equal(s.tau_est, np.float32(0.5 * g1.EFFORT_LIMIT))

        ls.bus.publish("G1_SIM_CONTROL", randomize_msg(msgs, 3, body_mass_scale=[1.0] * (model.nbody - 1)))
        ls.bus.publish("G1_SIM_CONTROL", pose_msg(msgs, 4, (0.0, 0.0, 1.0), (0.3, 0.0, 0.0, 0.0), joints))
        ls.bus.spin(0.05)
        s = advance(ls, s, 1, cmd=lambda q: zero_cmd(msgs, q, tau_ff=[1000.0] * 29))
        t = ls.truth(s.seq)
        assert t.controls_dropped == 2
        np.testing.assert_array_equal(t.joint_tau, np.float32(0.5 * g1.EFFORT_LIMIT))  # still half
        assert t.base_pos_w[2] < z0 - 0.01  # still falling from the first pose, not reset

        ls.bus.publish("G1_SIM_CONTROL", randomize_msg(msgs, 5, body_mass_scale=[1.0] * model.nbody))
        ls.bus.spin(0.05)
        s = advance(ls, s, 1, cmd=lambda q: zero_cmd(msgs, q, tau_ff=[1000.0] * 29))
        t = ls.truth(s.seq)
        assert t.controls_dropped == 2
        np.testing.assert_array_equal(t.joint_tau, np.float32(g1.EFFORT_LIMIT))  # nominal again
    finally:
        err = ls.close()
    assert "num_bodies: must be 0" in err
    assert "pose_base_quat_wxyz: norm must be >= 0.5" in err
    assert "controls dropped 2" in err


def test_a_num_bodies_the_payload_cannot_hold_is_undecodable(msgs):
    """A forged count (negative, or more bodies than bytes) is dropped before LCM's decoder would
    size an array by it; the plant goes on."""
    m = randomize_msg(msgs, 1)
    a = m.encode()
    m.body_mass_scale, m.num_bodies = [1.0], 1
    b = m.encode()
    at = next(i for i in range(len(a)) if a[i] != b[i]) - 3  # num_bodies, a big-endian int32
    ls = Lockstep(msgs)
    try:
        s, _ = ls.next_state()
        for k, count in enumerate((-1, 2**31 - 1, 1)):
            raw = a[:at] + count.to_bytes(4, "big", signed=True) + a[at + 4:]
            ls.bus.lc.publish("G1_SIM_CONTROL", raw)
            ls.bus.spin(0.05)
            s = advance(ls, s, 1)
            assert ls.truth(s.seq).controls_dropped == k + 1
    finally:
        err = ls.close()
    assert err.count("undecodable message on G1_SIM_CONTROL dropped") == 3
