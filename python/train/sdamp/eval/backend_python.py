"""Python backend: the bundle's ONNX policy (onnxruntime) in a plain MuJoCo loop on the
project's model (assets/g1/scene.xml), with the bundle's timing, gains and observation.

Per policy step (bundle timing.policy_dt_s): read the low state from the model's sensors
(imu_quat, imu_gyro, joint q and dq), build the observation, run the policy, then for each of
``timing.decimation`` physics substeps apply tau = clip(kp (q_des - q) - kd dq, +-effort) to the
motor actuators (the plant's PD, as g1_sim does) and mj_step. q_des = clip(action_offset +
action_scale * clip(a, +-action_clip), pos_lower, pos_upper).

Commands: the operator's set point (already ramped by the scenario below g1_fsm's rate limit)
clamped to the active mode's range of the bundle.
Before the policy starts, as the cpp backend does through g1_fsm: a standing start holds the
default pose with the bundle's stand gains for Scenario.settle_s; a fallen start lies limp
(kp 0, kd of the bundle's damping, like PASSIVE) for Scenario.settle_s with its settle pushes.
Start poses are g1_sim's (sdamp.envs.startpose), or a pose of the start-pose bank; a standing
start of a bundle whose default_pos is not the keyframe's starts in that pose
(sdamp.eval.standing_start), as the cpp backend does.

Plant conditions (``Scenario.plant``, sdamp.eval.conditions): before each trial the model's body
parameters are reset to the nominal model's and, when randomized, set as training sets them
(``sdamp.envs.sim.set_body_params``); the PD's kp and kd are scaled and the effort limits
multiplied by the motor strength at every substep; the low state is the sensor sample
``round(latency_s / sim_dt_s)`` substeps old plus Gaussian noise on q, dq and the gyro, as
g1_sim's RANDOMIZE does.
"""

from __future__ import annotations

import copy
from collections import deque
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np

from sdamp import ASSETS_DIR
from sdamp.envs.sim import set_body_params
from sdamp.envs.startpose import set_pose, set_start_pose
from sdamp.eval import fsm_states
from sdamp.eval.conditions import NOMINAL, PlantConditions
from sdamp.eval.policy import LowState, ObservationBuilder, OnnxPolicy
from sdamp.eval.rollout import MODE_FAST, MODE_NORMAL, Rollout
from sdamp.eval.standing_start import standing_start_pose
from sdamp.eval.suites import Scenario
from sdamp.robot import g1


class PythonBackend:
    """Runs scenarios with onnxruntime in MuJoCo. ``run`` is deterministic given the scenario."""

    name = "python"

    def __init__(self, bundle_dir: str | Path, bundle: dict, model_path: str | Path | None = None):
        self.bundle = bundle
        self.model = mujoco.MjModel.from_xml_path(str(model_path or ASSETS_DIR / "scene.xml"))
        self.model.opt.timestep = float(bundle["timing"]["sim_dt_s"])
        self.decimation = int(bundle["timing"]["decimation"])
        self.policy_dt = float(bundle["timing"]["policy_dt_s"])
        if abs(self.decimation * self.model.opt.timestep - self.policy_dt) > 1e-9:
            raise ValueError("bundle.json: timing.decimation * timing.sim_dt_s != timing.policy_dt_s")
        self.nominal = copy.copy(self.model)
        self.data = mujoco.MjData(self.model)
        m = self.model
        names = bundle["joint_names"]

        def jid(n: str, kind) -> int:
            i = mujoco.mj_name2id(m, kind, n)
            if i < 0:
                raise ValueError(f"{model_path or 'assets/g1/scene.xml'}: no {kind.name.lower()} named {n!r}")
            return i

        # Low-state arrays are in motor order (g1.JOINT_NAMES); policy arrays in bundle order.
        self.qadr = np.array([m.jnt_qposadr[jid(n, mujoco.mjtObj.mjOBJ_JOINT)] for n in g1.JOINT_NAMES])
        self.dadr = np.array([m.jnt_dofadr[jid(n, mujoco.mjtObj.mjOBJ_JOINT)] for n in g1.JOINT_NAMES])
        self.act_policy = np.array([jid(n, mujoco.mjtObj.mjOBJ_ACTUATOR) for n in names])
        self.qadr_policy = np.array([m.jnt_qposadr[jid(n, mujoco.mjtObj.mjOBJ_JOINT)] for n in names])
        self.dadr_policy = np.array([m.jnt_dofadr[jid(n, mujoco.mjtObj.mjOBJ_JOINT)] for n in names])
        self.jrange_policy = np.array([m.jnt_range[jid(n, mujoco.mjtObj.mjOBJ_JOINT)] for n in names])

        def sadr(n: str) -> int:
            return int(m.sensor_adr[jid(n, mujoco.mjtObj.mjOBJ_SENSOR)])

        self.s_quat, self.s_gyro = sadr("imu_quat"), sadr("imu_gyro")
        self.s_touch = [sadr("left_foot_touch"), sadr("right_foot_touch")]
        self.foot_sites = [jid("left_foot", mujoco.mjtObj.mjOBJ_SITE), jid("right_foot", mujoco.mjtObj.mjOBJ_SITE)]
        self.pelvis = jid(g1.BASE_BODY, mujoco.mjtObj.mjOBJ_BODY)
        self.key_stand = jid("stand", mujoco.mjtObj.mjOBJ_KEY)
        self.stand_pose = standing_start_pose(m, bundle)
        """None: standing starts from the keyframe; else the bundle's default pose on the floor."""
        j = bundle["joints"]
        self.kp = np.asarray(j["kp"], dtype=np.float64)
        self.kd = np.asarray(j["kd"], dtype=np.float64)
        self.effort = np.asarray(j["effort_limit"], dtype=np.float64)
        self.scale = np.asarray(j["action_scale"], dtype=np.float64)
        self.offset = np.asarray(j["action_offset"], dtype=np.float64)
        self.lower = np.asarray(j["pos_lower"], dtype=np.float64)
        self.upper = np.asarray(j["pos_upper"], dtype=np.float64)
        self.damp_kd = np.asarray(bundle["damping"]["kd"], dtype=np.float64)
        self.stand_kp = np.asarray(bundle["stand"]["kp"], dtype=np.float64)
        self.stand_kd = np.asarray(bundle["stand"]["kd"], dtype=np.float64)
        self.default_pos = np.asarray(j["default_pos"], dtype=np.float64)
        self.action_clip = bundle.get("action_clip")
        self.obs = ObservationBuilder(bundle)
        self.policy = OnnxPolicy(bundle_dir, bundle)
        # policy order -> motor order, for the recorded torques
        self.motor_of_policy = np.array([g1.JOINT_NAMES.index(n) for n in names])
        self.tau = np.zeros(g1.NUM_JOINTS)
        feet = {jid(n, mujoco.mjtObj.mjOBJ_BODY) for n in g1.FEET_BODIES}
        self.nonfoot_body = np.array([b not in feet and b != 0 for b in range(m.nbody)])
        self.plant: PlantConditions | None = None
        self._set_plant(NOMINAL)

    def _set_plant(self, pc: PlantConditions) -> None:
        """The trial's plant: body parameters from the nominal model (randomized when drawn), the
        PD scales, the sensor latency and noise."""
        m, nom = self.model, self.nominal
        if self.plant is None or not (pc.nominal and self.plant.nominal):
            if pc.nominal:
                for f in ("geom_friction", "body_mass", "body_inertia", "body_ipos", "actuator_ctrlrange"):
                    getattr(m, f)[:] = getattr(nom, f)
            else:
                set_body_params(m, nom, pc.friction if pc.friction is not None else float(nom.geom_friction[0, 0]),
                                np.ones(m.nbody) if pc.body_mass_scale is None else np.asarray(pc.body_mass_scale),
                                pc.base_mass_add_kg, np.asarray(pc.base_com_offset_m))
                # the motors' own torque limit moves with the strength, or MuJoCo would clamp at the nominal one
                m.actuator_ctrlrange[:] = nom.actuator_ctrlrange * pc.motor_strength
            mujoco.mj_setConst(m, self.data)
        self.plant = pc
        self.kp_scale, self.kd_scale = pc.kp_scale, pc.kd_scale
        self.effort_now = self.effort * pc.motor_strength
        self.latency_steps = int(round(pc.latency_s / m.opt.timestep))
        self.noise = np.array([pc.noise_q, pc.noise_dq, pc.noise_gyro])
        self.noise_rng = np.random.default_rng(pc.noise_seed)

    def _sample(self) -> tuple:
        d = self.data
        return (d.qpos[self.qadr].copy(), d.qvel[self.dadr].copy(), d.sensordata[self.s_quat:self.s_quat + 4].copy(),
                d.sensordata[self.s_gyro:self.s_gyro + 3].copy())

    def _nonfoot_force(self) -> float:
        """Largest normal force of a floor contact on a robot body other than the feet, N."""
        m, d = self.model, self.data
        if d.ncon == 0:
            return 0.0
        b = m.geom_bodyid[d.contact.geom]  # (ncon, 2) bodies of each contact
        hit = ((b[:, 0] == 0) & self.nonfoot_body[b[:, 1]]) | ((b[:, 1] == 0) & self.nonfoot_body[b[:, 0]])
        out = 0.0
        f6 = np.zeros(6)
        for c in np.flatnonzero(hit):
            mujoco.mj_contactForce(m, d, int(c), f6)
            out = max(out, float(f6[0]))
        return out

    def low_state(self) -> LowState:
        """The sensors as g1_sim publishes them (motor order): the sample ``latency_steps``
        substeps old, plus the trial's Gaussian noise on q, dq and the gyro."""
        q, dq, quat, gyro = self._history[0]
        if self.noise.any():
            r = self.noise_rng
            q = q + r.normal(0.0, self.noise[0], q.shape)
            dq = dq + r.normal(0.0, self.noise[1], dq.shape)
            gyro = gyro + r.normal(0.0, self.noise[2], gyro.shape)
        return LowState(q=q, dq=dq, imu_quat_wxyz=quat, imu_gyro_b=gyro)

    def _pd_step(self, q_des: np.ndarray, kp: np.ndarray, kd: np.ndarray, force_w: np.ndarray | None = None) -> None:
        d = self.data
        q = d.qpos[self.qadr_policy]
        dq = d.qvel[self.dadr_policy]
        self.tau = np.clip(self.kp_scale * kp * (q_des - q) - self.kd_scale * kd * dq, -self.effort_now, self.effort_now)
        d.ctrl[self.act_policy] = self.tau
        if force_w is not None:
            d.xfrc_applied[self.pelvis, :3] = force_w
        mujoco.mj_step(self.model, d)
        if force_w is not None:
            d.xfrc_applied[self.pelvis, :3] = 0.0
        self._history.append(self._sample())
        self.nonfoot_max = max(self.nonfoot_max, self._nonfoot_force())

    def reset(self, scenario: Scenario) -> None:
        """Start pose, then the pre-policy phase (stand hold or limp settle with pushes)."""
        m, d = self.model, self.data
        self._set_plant(scenario.plant)
        if scenario.pose is not None:
            p = scenario.pose
            set_pose(m, d, p.base_pos_w, p.base_quat_wxyz, p.joint_pos)
        elif scenario.start == "stand" and self.stand_pose is not None:
            set_pose(m, d, *self.stand_pose)  # a foreign bundle's default_pos (sdamp.eval.standing_start)
        else:
            set_start_pose(m, d, scenario.start, scenario.seed, self.key_stand)
        self._history = deque([self._sample()], maxlen=self.latency_steps + 1)
        self.nonfoot_max = 0.0
        n = int(round(scenario.settle_s / m.opt.timestep))
        pushes = list(scenario.settle_pushes)
        zeros = np.zeros(g1.NUM_JOINTS)
        for k in range(n):
            force = None
            if pushes and pushes[0].t_s <= k * m.opt.timestep + 1e-9:
                force = np.asarray(pushes.pop(0).impulse_w) / m.opt.timestep
            if scenario.start == "stand":
                self._pd_step(self.default_pos, self.stand_kp, self.stand_kd, force)
            else:
                self._pd_step(d.qpos[self.qadr_policy].copy(), zeros, self.damp_kd, force)
        mujoco.mj_forward(m, d)
        self.nonfoot_max = 0.0  # the first sample's window starts at the policy's start

    def run(self, scenario: Scenario, on_step: Callable[[mujoco.MjData, dict], None] | None = None) -> Rollout:
        """One trial from the start pose to ``scenario.duration_s`` of policy time.

        Args:
            scenario: the trial.
            on_step: called after each policy step with the data and {t_s, cmd, mode, fsm_state}
                (render.py draws frames from it).
        """
        self.reset(scenario)
        self.obs.reset()
        d = self.data
        n = int(round(scenario.duration_s / self.policy_dt))
        rec = {k: [] for k in ("t", "pos", "quat", "vel", "gyro", "contact", "foot", "cmd", "req", "mode", "fsm", "support",
                               "q", "dq", "tau", "nonfoot")}
        support = np.zeros(4, dtype=np.int64)  # physics steps since the last sample; of them left, right, both in contact
        last_action = np.zeros(g1.NUM_JOINTS)
        pushes = list(scenario.pushes)
        events = []
        prev_fast = None
        ranges = self.bundle["commands"]
        for k in range(n):
            t = k * self.policy_dt
            vx, vy, wz, fast = scenario.command_at(t)
            r = ranges["fast" if fast else "normal"]
            cmd = np.array([np.clip(vx, *r["vx"]), np.clip(vy, *r["vy"]), np.clip(wz, *r["wz"])])
            if prev_fast is not None and fast != prev_fast:
                events.append((t, "fast mode on" if fast else "fast mode off"))
            prev_fast = fast
            rec["t"].append(t)
            rec["pos"].append(d.qpos[0:3].copy())
            rec["quat"].append(d.qpos[3:7].copy())
            rec["vel"].append(d.qvel[0:3].copy())
            rec["gyro"].append(d.qvel[3:6].copy())
            rec["contact"].append([d.sensordata[a] > 0.0 for a in self.s_touch])
            rec["support"].append(support.copy())
            support[:] = 0
            rec["q"].append(d.qpos[self.qadr].copy())
            rec["dq"].append(d.qvel[self.dadr].copy())
            tau = np.empty(g1.NUM_JOINTS)
            tau[self.motor_of_policy] = self.tau
            rec["tau"].append(tau)
            rec["nonfoot"].append(self.nonfoot_max)
            self.nonfoot_max = 0.0
            rec["foot"].append(np.stack([d.site_xpos[s].copy() for s in self.foot_sites]))
            rec["cmd"].append(cmd)
            rec["req"].append([vx, vy, wz])
            rec["mode"].append(MODE_FAST if fast else MODE_NORMAL)
            rec["fsm"].append(fsm_states.FAST if fast else fsm_states.POLICY)
            obs = self.obs(self.low_state(), cmd, last_action)
            a = np.asarray(self.policy(obs), dtype=np.float64)
            last_action = a
            if self.action_clip is not None:
                a = np.clip(a, -self.action_clip, self.action_clip)
            q_des = np.clip(self.offset + self.scale * a, self.lower, self.upper)
            force = None
            if pushes and pushes[0].t_s <= t + 1e-9:
                p = pushes.pop(0)
                force = np.asarray(p.impulse_w) / self.model.opt.timestep
                events.append((t, f"push {np.linalg.norm(p.impulse_w):.0f} N s"))
            for s in range(self.decimation):
                self._pd_step(q_des, self.kp, self.kd, force if s == 0 else None)
                left, right = (d.sensordata[a] > 0.0 for a in self.s_touch)
                support += (1, left, right, left and right)
            if on_step is not None:
                on_step(d, {"t_s": t + self.policy_dt, "cmd": cmd, "mode": rec["mode"][-1], "fsm_state": rec["fsm"][-1]})
        return Rollout(
            name=scenario.name, t_s=np.asarray(rec["t"]), base_pos_w=np.asarray(rec["pos"]),
            base_quat_wxyz=np.asarray(rec["quat"]), base_lin_vel_w=np.asarray(rec["vel"]),
            base_ang_vel_b=np.asarray(rec["gyro"]), foot_contact=np.asarray(rec["contact"], dtype=bool),
            foot_pos_w=np.asarray(rec["foot"]).reshape(-1, 2, 3), cmd=np.asarray(rec["cmd"]),
            cmd_requested=np.asarray(rec["req"]), mode=np.asarray(rec["mode"]), fsm_state=np.asarray(rec["fsm"]),
            events=events, support_substeps=np.asarray(rec["support"]).reshape(-1, 4),
            joint_pos=np.asarray(rec["q"]).reshape(-1, g1.NUM_JOINTS), joint_vel=np.asarray(rec["dq"]).reshape(-1, g1.NUM_JOINTS),
            joint_tau=np.asarray(rec["tau"]).reshape(-1, g1.NUM_JOINTS), nonfoot_force_max_n=np.asarray(rec["nonfoot"], dtype=np.float64))
