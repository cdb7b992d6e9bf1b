"""C++ backend: the deploy stack, g1_sim --lockstep and g1_fsm --sync, over LCM.

Both binaries run as child processes on two LCM URLs (two ports of the default group) that this
process bridges, tick by tick: every low state of the plant goes to the controller after the
operator input of that tick, and every low command goes back after that tick's scenario
controls (reset, push). The binaries see ordinary LCM traffic (the channels and types of
cpp/msgs); the bridge only fixes the order, so an operator input or a push always lands at the
same control tick and a seeded run is deterministic (without the bridge the evaluator's messages
would race the lockstep loop by a tick).

Time: one tick = one control period of g1_sim (--control-period, = the bundle's policy dt).
A trial: bring g1_fsm to PASSIVE (FAST: leave first; DAMP: to PASSIVE), reset the plant, then
- standing start: STAND is requested before the reset and given the bundle's stand duration to
  reach the bundle's default pose; the plant is reset to that pose (``sdamp.eval.standing_start``:
  the keyframe for this project's bundles, RESET_STAND; a foreign bundle's default_pos through
  RESET_POSE) and held Scenario.settle_s; then POLICY;
- fallen start: reset to the pose (g1_sim's RESET_PRONE / RESET_SUPINE / RESET_SIDE(seed) /
  RESET_FALLEN(seed)),
  Scenario.settle_s limp in PASSIVE with the settle pushes; then POLICY.
t = 0 is the tick whose low state g1_fsm answered in POLICY for the first time. Ground truth
comes from G1_SIM_TRUTH; foot positions from MuJoCo forward kinematics of the truth base pose and
the low state's joint angles on the same model file; the command given to the policy, the mode
and the FSM state from G1_FSM_STATUS. g1_fsm --sync measures staleness in the plant's time, so a
busy machine does not trip it; a trial during which g1_fsm faulted at any point anyway (from the
start's preparation through the POLICY request to the last tick: g1_fsm's wall-clock bound on a
dead plant, ``sdamp.robot.deploy.FSM_SYNC_WALL_LIMIT_US``, or any other fault bit) is started
over, up to MAX_ATTEMPTS times; ``retries`` counts them and ``reruns`` says which trial, which
attempt, in which phase and with which fault bits; the report lists them.
"""

from __future__ import annotations

import os
import select
import subprocess
import time
from pathlib import Path

import mujoco
import numpy as np

from sdamp import ASSETS_DIR, REPO_ROOT, cmake_build
from sdamp.eval.rollout import MODE_FAST, MODE_NORMAL, Rollout
from sdamp.eval.standing_start import standing_start_pose
from sdamp.eval.suites import Scenario
from sdamp.robot import deploy, g1

SIM_PORT = 7667
FSM_PORT = 7668
GROUP = "239.255.76.67"
TICK_TIMEOUT_S = 5.0
STAND_EXTRA_S = 0.5
MAX_ATTEMPTS = 4


class CppBackendError(RuntimeError):
    """The deploy stack is missing, fails to start or stops answering; the message says which."""


def binaries(build_dir: Path) -> dict[str, Path]:
    """Paths of g1_sim and g1_fsm in a build folder (they may not exist)."""
    return {"g1_sim": build_dir / "cpp" / "sim" / "g1_sim", "g1_fsm": build_dir / "cpp" / "fsm" / "g1_fsm"}


def missing_binaries(build_dir: Path) -> list[str]:
    """Names of the binaries (and the lcm-gen Python types) not built in ``build_dir``."""
    out = [f"{n} ({p})" for n, p in binaries(build_dir).items() if not os.access(p, os.X_OK)]
    types = build_dir / "cpp" / "msgs" / "python" / "g1lcm" / "sim_truth_t.py"
    if not types.is_file():
        out.append(f"g1lcm Python types ({types.parent})")
    return out


class CppBackend:
    """Runs scenarios through g1_sim + g1_fsm. Use as a context manager (stops the children)."""

    name = "cpp"

    def __init__(self, bundle_dir: str | Path, bundle: dict, build_dir: str | Path | None = None,
                 model_path: str | Path | None = None, log_dir: str | Path | None = None,
                 sim_dt_s: float | None = None, port_offset: int = 0):
        self.bundle = bundle
        self.bundle_dir = Path(bundle_dir).resolve()
        self.build_dir = cmake_build.build_dir(build_dir)
        miss = missing_binaries(self.build_dir)
        if miss:
            raise CppBackendError("cpp backend: not built: " + ", ".join(miss) + " (run `make build`)")
        import lcm
        g1lcm = cmake_build.lcm_types(self.build_dir)
        sim_control_t = g1lcm.sim_control_t
        self.T = {"status": g1lcm.fsm_status_t, "cmd": g1lcm.low_cmd_t, "state": g1lcm.low_state_t,
                  "op": g1lcm.operator_t, "ctl": sim_control_t, "truth": g1lcm.sim_truth_t}
        # FSM states, fault bits and plant actions: the constants of the LCM types (cpp/msgs).
        self.S = g1lcm.fsm_status_t
        self.reset_action = {"stand": sim_control_t.RESET_STAND, "prone": sim_control_t.RESET_PRONE,
                             "supine": sim_control_t.RESET_SUPINE, "random": sim_control_t.RESET_FALLEN,
                             "side": sim_control_t.RESET_SIDE}
        self.push_action = sim_control_t.PUSH
        self.model_path = Path(model_path or ASSETS_DIR / "scene.xml").resolve()
        self.policy_dt = float(bundle["timing"]["policy_dt_s"])
        self.sim_dt_s = sim_dt_s
        """g1_sim's --dt when given, else None (g1_sim's own default)."""
        self.log_dir = Path(log_dir) if log_dir else None
        url = lambda p: f"udpm://{GROUP}:{p + port_offset}?ttl=0"  # noqa: E731
        self.sim_url, self.fsm_url = url(SIM_PORT), url(FSM_PORT)
        self.lc_sim = lcm.LCM(self.sim_url)
        self.lc_fsm = lcm.LCM(self.fsm_url)
        self._inbox: dict[str, object] = {}
        self.lc_sim.subscribe("G1_LOW_STATE", lambda c, d: self._put("state", d))
        self.lc_sim.subscribe("G1_SIM_TRUTH", lambda c, d: self._put("truth", d))
        self.lc_fsm.subscribe("G1_LOW_CMD", lambda c, d: self._put("cmd", d))
        self.lc_fsm.subscribe("G1_FSM_STATUS", lambda c, d: self._put("status", d))
        b = binaries(self.build_dir)
        sim_cmd = [str(b["g1_sim"]), "--lockstep", "--headless", "--no-keyboard", "--lcm-url", self.sim_url,
                   "--model", str(self.model_path), "--control-period", repr(self.policy_dt)]
        if sim_dt_s is not None:
            sim_cmd += ["--dt", repr(float(sim_dt_s))]
        fsm_cmd = [str(b["g1_fsm"]), "--policy", str(self.bundle_dir), "--no-keyboard", "--sync", "--lcm-url", self.fsm_url]
        self.procs: list[subprocess.Popen] = []
        self._logs = []
        for name, cmd in (("g1_sim", sim_cmd), ("g1_fsm", fsm_cmd)):
            log = open(self.log_dir / f"{name}.log", "w") if self.log_dir else subprocess.DEVNULL
            if self.log_dir:
                self._logs.append(log)
            self.procs.append(subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log, stderr=log, cwd=str(REPO_ROOT)))
        self.cmd_line = {"g1_sim": sim_cmd, "g1_fsm": fsm_cmd}
        self.fk_model = mujoco.MjModel.from_xml_path(str(self.model_path))
        self.fk_data = mujoco.MjData(self.fk_model)
        ids = [mujoco.mj_name2id(self.fk_model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in g1.JOINT_NAMES]
        self.fk_qadr = np.array([self.fk_model.jnt_qposadr[i] for i in ids])
        self.fk_sites = [mujoco.mj_name2id(self.fk_model, mujoco.mjtObj.mjOBJ_SITE, n) for n in ("left_foot", "right_foot")]
        self.state = None
        self.truth = None
        self.status = None
        self.tick_count = 0
        self.op_seq = 0
        self.ctl_seq = 0
        self.retries = 0
        self.reruns: list[dict] = []
        """One entry per re-run trial: {"trial", "attempt", "phase", "faults", "t_s"}."""
        self.stand_pose = standing_start_pose(self.fk_model, bundle)
        """None: standing starts reset to the keyframe (RESET_STAND); else the bundle's pose."""
        self._fault = None
        self._start_up()

    def __enter__(self) -> "CppBackend":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stops both children (SIGTERM, then SIGKILL after 3 s)."""
        for p in self.procs:
            if p.poll() is None:
                p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=3.0)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for f in self._logs:
            f.close()
        self.procs = []

    def _put(self, key: str, data: bytes) -> None:
        self._inbox.setdefault(key, []).append(data)

    def _check_alive(self) -> None:
        for name, p in zip(("g1_sim", "g1_fsm"), self.procs):
            if p.poll() is not None:
                where = f"; see {self.log_dir / (name + '.log')}" if self.log_dir else ""
                raise CppBackendError(f"cpp backend: {name} exited with status {p.returncode}{where} "
                                      f"(command: {' '.join(self.cmd_line[name])})")

    def _pump(self, timeout_s: float) -> None:
        r, _, _ = select.select([self.lc_sim.fileno(), self.lc_fsm.fileno()], [], [], timeout_s)
        if self.lc_sim.fileno() in r:
            self.lc_sim.handle_timeout(0)
        if self.lc_fsm.fileno() in r:
            self.lc_fsm.handle_timeout(0)

    def _take(self, key: str, pred, timeout_s: float, resend=None):
        """Waits for a message of ``key`` with pred(msg) true; older ones are dropped."""
        t_end = time.monotonic() + timeout_s
        t_resend = time.monotonic() + 0.02
        while True:
            for data in self._inbox.pop(key, []):
                msg = self.T[key].decode(data)
                if pred(msg):
                    return msg
            now = time.monotonic()
            if now > t_end:
                self._check_alive()
                raise CppBackendError(f"cpp backend: no {key} message within {timeout_s} s "
                                      f"(g1_sim {self.sim_url}, g1_fsm {self.fsm_url})")
            if resend is not None and now > t_resend:
                resend()
                t_resend = now + 0.02
            self._pump(0.005)

    def _start_up(self) -> None:
        """Waits for g1_sim's first low state and g1_fsm's first answer to it."""
        t0 = time.monotonic()
        self.truth = self._take("truth", lambda m: True, 20.0)
        self.state = self._take("state", lambda m: m.seq == self.truth.seq, 20.0)
        raw = self.state.encode()
        self._take("cmd", lambda m: m.seq == self.state.seq, 30.0, resend=lambda: self.lc_fsm.publish("G1_LOW_STATE", raw))
        self.status = self._take("status", lambda m: m.last_low_state_seq == self.state.seq, 5.0)
        self.startup_s = time.monotonic() - t0

    def _operator(self, vx=0.0, vy=0.0, wz=0.0, request=None, fast=None) -> None:
        """One operator_t to g1_fsm: absolute set point, a state request and a fast-mode event."""
        m = self.T["op"]()
        self.op_seq += 1
        m.utime = int(round(self.truth.sim_time_s * 1e6))
        m.seq = self.op_seq
        op_t = self.T["op"]
        m.request_state = op_t.REQUEST_NONE if request is None else request
        m.fast_mode = op_t.FAST_NO_CHANGE if fast is None else fast
        m.vx, m.vy, m.wz = float(vx), float(vy), float(wz)
        m.estop = False
        self.lc_fsm.publish("G1_OPERATOR", m.encode())

    def _control(self, action: int, impulse=(0.0, 0.0, 0.0), seed: int = 0, fields: dict | None = None) -> None:
        """One sim_control_t to g1_sim (applied before its next advance); ``fields``: the
        RESET_POSE / RANDOMIZE fields (the plant's parameters keep their nominal values
        otherwise: every scale 1)."""
        m = self.T["ctl"]()
        self.ctl_seq += 1
        m.utime = int(round(self.truth.sim_time_s * 1e6))
        m.seq = self.ctl_seq
        m.action = action
        m.push_impulse_w = [float(x) for x in impulse]
        m.seed = int(seed)
        m.band_lower_m = 0.0
        m.kp_scale = m.kd_scale = m.motor_strength = 1.0
        for k, v in (fields or {}).items():
            setattr(m, k, v)
        self.lc_sim.publish("G1_SIM_CONTROL", m.encode())

    def _plant_control(self, s: Scenario) -> tuple:
        """The RANDOMIZE control of the trial's plant conditions (nominal ones restore the model)."""
        pc = s.plant
        scale = [] if pc.body_mass_scale is None else [float(x) for x in pc.body_mass_scale]
        return (self.T["ctl"].RANDOMIZE, (0.0, 0.0, 0.0), pc.noise_seed, {
            "friction": 0.0 if pc.friction is None else float(pc.friction), "num_bodies": len(scale),
            "body_mass_scale": scale, "base_mass_add_kg": float(pc.base_mass_add_kg),
            "base_com_offset_m": [float(x) for x in pc.base_com_offset_m], "kp_scale": float(pc.kp_scale),
            "kd_scale": float(pc.kd_scale), "motor_strength": float(pc.motor_strength), "noise_q": float(pc.noise_q),
            "noise_dq": float(pc.noise_dq), "noise_gyro": float(pc.noise_gyro), "noise_acc": 0.0,
            "latency_s": float(pc.latency_s)})

    def _reset_control(self, s: Scenario) -> tuple:
        """The reset of the trial's start: RESET_POSE for a bank pose or a foreign bundle's
        standing pose, else g1_sim's own reset."""
        pose = None
        if s.pose is not None:
            pose = (s.pose.base_pos_w, s.pose.base_quat_wxyz, s.pose.joint_pos)
        elif s.start == "stand" and self.stand_pose is not None:
            pose = self.stand_pose
        if pose is not None:
            return (self.T["ctl"].RESET_POSE, (0.0, 0.0, 0.0), 0, {
                "pose_base_pos_w": [float(x) for x in pose[0]], "pose_base_quat_wxyz": [float(x) for x in pose[1]],
                "pose_joint_pos": [float(x) for x in pose[2]]})
        return (self.reset_action[s.start], (0.0, 0.0, 0.0), s.seed)

    def _faulted(self, phase: str, t_s: float | None = None) -> bool:
        """True (and the fault recorded for ``reruns``) when the newest status has a fault bit."""
        bits = int(self.status.fault_bits)
        if not bits:
            return False
        names = [n[len("FAULT_"):] for n in dir(self.S) if n.startswith("FAULT_") and bits & getattr(self.S, n)]
        self._fault = {"phase": phase, "faults": sorted(names), "t_s": t_s}
        return True

    def _tick(self, op: dict | None = None, controls: list | None = None) -> None:
        """One control period. The plant's current low state goes to g1_fsm after ``op``
        (operator fields); its answer goes to the plant after ``controls`` ((action, impulse,
        seed) tuples, applied before the plant advances); then the next state is awaited."""
        if op is not None:
            self._operator(**op)
        seq = self.state.seq
        self.lc_fsm.publish("G1_LOW_STATE", self.state.encode())
        cmd = self._take("cmd", lambda m: m.seq == seq, TICK_TIMEOUT_S)
        self.status = self._take("status", lambda m: m.last_low_state_seq == seq, TICK_TIMEOUT_S)
        self._forward(cmd, controls or [])

    def _to_passive(self) -> None:
        """Ticks until g1_fsm is in PASSIVE (FAST: leave first; others: request PASSIVE)."""
        self._tick({})  # fresh status (g1_fsm may have faulted on a stale state while we were idle)
        for k in range(int(10.0 / self.policy_dt)):
            s = self.status.state
            if s == self.S.PASSIVE:
                return
            if s == self.S.FAST:
                self._tick({"fast": self.T["op"].FAST_LEAVE} if k % 10 == 0 else {})
            else:
                self._tick({"request": self.S.PASSIVE} if k % 5 == 0 else {})
        raise CppBackendError(f"cpp backend: g1_fsm did not reach PASSIVE (state {self.status.state})")

    def _hold(self, seconds: float, request: int = 0, pushes=()) -> None:
        """Ticks for ``seconds`` with a zero set point: ``request`` sent on the first tick,
        ``pushes`` (t_s from now) sent to the plant at their ticks."""
        pushes = list(pushes)
        n = int(round(seconds / self.policy_dt))
        for k in range(n):
            t = k * self.policy_dt
            ctl = []
            while pushes and pushes[0].t_s <= t + 1e-9:
                ctl.append((self.push_action, pushes.pop(0).impulse_w, 0))
            self._tick({"request": request} if (request and k == 0) else {}, ctl)

    def _prepare(self, s: Scenario) -> bool:
        """From whatever state to the tick before POLICY (see the module docstring). False if
        g1_fsm faulted on a stale state meanwhile (the trial must start over)."""
        if s.pose is None and s.start not in self.reset_action:
            raise CppBackendError(f"cpp backend: start pose {s.start!r} has no g1_sim reset "
                                  f"(g1_sim resets: {', '.join(self.reset_action)})")
        self._to_passive()
        if s.start == "stand":
            self._hold(float(self.bundle["stand"]["duration_s"]) + STAND_EXTRA_S, request=self.S.STAND)
            if self.status.state != self.S.STAND:
                if self._faulted("stand"):
                    return False
                raise CppBackendError(f"cpp backend: g1_fsm refused STAND (state {self.status.state}, "
                                      f"reason {self.status.last_refused_reason})")
            self._tick({}, [self._plant_control(s), self._reset_control(s)])
            self._hold(s.settle_s - self.policy_dt)
        else:
            self._tick({}, [self._plant_control(s), self._reset_control(s)])
            self._hold(s.settle_s - self.policy_dt, pushes=[type(p)(p.t_s - self.policy_dt, p.impulse_w) for p in s.settle_pushes])
        return not self._faulted("settle")

    def run(self, scenario: Scenario, on_step=None) -> Rollout:
        """One trial, started over (up to MAX_ATTEMPTS in all) if g1_fsm faulted at any point."""
        faults = []
        for attempt in range(MAX_ATTEMPTS):
            self._fault = None
            r = self._run_once(scenario, on_step)
            if r is not None:
                return r
            self.retries += 1
            fault = dict(self._fault or {"phase": "?", "faults": [], "t_s": None})
            self.reruns.append({"trial": scenario.name, "attempt": attempt + 1, **fault})
            faults.append(f"{fault['phase']}: {'|'.join(fault['faults'])}")
        raise CppBackendError(f"cpp backend: {scenario.name}: g1_fsm faulted in all {MAX_ATTEMPTS} attempts "
                              f"({'; '.join(faults)}); a stale state in --sync means no low state for "
                              f"{deploy.FSM_SYNC_WALL_LIMIT_US / 1e6:g} s of wall clock: is the machine overloaded?")

    def _run_once(self, s: Scenario, on_step=None) -> Rollout | None:
        if not self._prepare(s):
            return None
        n = int(round(s.duration_s / self.policy_dt))
        rec = {k: [] for k in ("t", "pos", "quat", "vel", "gyro", "contact", "foot", "cmd", "req", "mode", "fsm", "support",
                               "q", "dq", "tau", "nonfoot")}
        pushes = list(s.pushes)
        events = []
        fast_sent = False
        started = False
        k = 0
        guard = 0
        while k < n:
            t = k * self.policy_dt
            vx, vy, wz, fast = s.command_at(t)
            op = {"vx": vx, "vy": vy, "wz": wz}
            if not started:
                op["request"] = self.S.POLICY
            elif fast and not self.status.fast_mode and not fast_sent and self.status.state == self.S.POLICY:
                op["fast"] = self.T["op"].FAST_ENTER
                fast_sent = True
                events.append((t, "fast mode on"))
            elif not fast and self.status.fast_mode and fast_sent:
                op["fast"] = self.T["op"].FAST_LEAVE
                fast_sent = False
                events.append((t, "fast mode off"))
            truth, state = self.truth, self.state
            ctl = []
            if started:
                while pushes and pushes[0].t_s <= t + 1e-9:
                    p = pushes.pop(0)
                    ctl.append((self.push_action, p.impulse_w, 0))
                    events.append((t, f"push {np.linalg.norm(p.impulse_w):.0f} N s"))
            self._operator(**op)
            seq = state.seq
            self.lc_fsm.publish("G1_LOW_STATE", state.encode())
            cmd = self._take("cmd", lambda m: m.seq == seq, TICK_TIMEOUT_S)
            st = self._take("status", lambda m: m.last_low_state_seq == seq, TICK_TIMEOUT_S)
            self.status = st
            if not started:
                guard += 1
                if self._faulted("policy request"):
                    self._forward(cmd, [])
                    return None
                if st.state not in (self.S.POLICY, self.S.FAST):
                    if guard > 10:
                        raise CppBackendError(f"cpp backend: g1_fsm refused POLICY (state {st.state}, "
                                              f"reason {st.last_refused_reason})")
                    self._forward(cmd, [])
                    continue
                started = True
                # The POLICY request of this tick is consumed; nothing more to send now.
            if self._faulted("trial", t):
                self._forward(cmd, [])
                return None
            rec["t"].append(t)
            rec["pos"].append(truth.base_pos_w)
            rec["quat"].append(truth.base_quat_wxyz)
            rec["vel"].append(truth.base_lin_vel_w)
            rec["gyro"].append(truth.base_ang_vel_b)
            rec["contact"].append(list(truth.foot_contact))
            rec["support"].append(list(truth.support_substeps))
            rec["q"].append(truth.joint_pos)
            rec["dq"].append(truth.joint_vel)
            rec["tau"].append(truth.joint_tau)
            rec["nonfoot"].append(truth.nonfoot_force_max_n)
            rec["foot"].append(self._feet(truth, state))
            rec["cmd"].append([st.cmd_vx, st.cmd_vy, st.cmd_wz])
            rec["req"].append([vx, vy, wz])
            rec["mode"].append(MODE_FAST if st.fast_mode else MODE_NORMAL)
            rec["fsm"].append(st.state)
            self._forward(cmd, ctl)
            if on_step is not None:
                on_step(None, {"t_s": t, "cmd": np.array(rec["cmd"][-1]), "mode": rec["mode"][-1],
                               "fsm_state": st.state, "truth": truth, "state": state})
            k += 1
        return Rollout(
            name=s.name, t_s=np.asarray(rec["t"], dtype=np.float64), base_pos_w=np.asarray(rec["pos"]),
            base_quat_wxyz=np.asarray(rec["quat"]), base_lin_vel_w=np.asarray(rec["vel"]),
            base_ang_vel_b=np.asarray(rec["gyro"]), foot_contact=np.asarray(rec["contact"], dtype=bool),
            foot_pos_w=np.asarray(rec["foot"]).reshape(-1, 2, 3), cmd=np.asarray(rec["cmd"], dtype=np.float64),
            cmd_requested=np.asarray(rec["req"], dtype=np.float64), mode=np.asarray(rec["mode"]),
            fsm_state=np.asarray(rec["fsm"]), events=events,
            support_substeps=np.asarray(rec["support"], dtype=np.int64).reshape(-1, 4),
            joint_pos=np.asarray(rec["q"], dtype=np.float64).reshape(-1, g1.NUM_JOINTS),
            joint_vel=np.asarray(rec["dq"], dtype=np.float64).reshape(-1, g1.NUM_JOINTS),
            joint_tau=np.asarray(rec["tau"], dtype=np.float64).reshape(-1, g1.NUM_JOINTS),
            nonfoot_force_max_n=np.asarray(rec["nonfoot"], dtype=np.float64))

    def _forward(self, cmd, controls) -> None:
        """Sends the scenario controls, then g1_fsm's command to the plant; waits for the next state."""
        seq = cmd.seq
        for c in controls:
            self._control(*c)
        self.lc_sim.publish("G1_LOW_CMD", cmd.encode())
        self.truth = self._take("truth", lambda m: m.seq > seq, TICK_TIMEOUT_S)
        self.state = self._take("state", lambda m: m.seq == self.truth.seq, TICK_TIMEOUT_S)
        self.tick_count += 1

    def _feet(self, truth, state) -> np.ndarray:
        """Left, right foot site positions (m, world) by forward kinematics. Shape: (2, 3)."""
        d = self.fk_data
        d.qpos[0:3] = truth.base_pos_w
        d.qpos[3:7] = truth.base_quat_wxyz
        d.qpos[self.fk_qadr] = state.q
        mujoco.mj_kinematics(self.fk_model, d)
        return np.stack([d.site_xpos[i].copy() for i in self.fk_sites])
