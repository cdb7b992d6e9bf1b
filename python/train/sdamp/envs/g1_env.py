"""The unified G1 training environment for rsl-rl-lib 5.5.1's ``VecEnv``: walking, running,
falling and getting up in one batched MuJoCo simulation (docs/env.md).

Step path (all batched numpy over the N robots, no per-robot Python loop):
actions -> PD targets per substep (with the optional 0..decimation substep latency) -> pushes ->
``mujoco.rollout`` of ``decimation`` substeps on the worker threads -> forward kinematics of the
key bodies -> rewards -> terminations -> resets of ended robots -> observations.
"""

from __future__ import annotations

import mujoco
import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from sdamp.config.env_cfg import EnvCfg
from sdamp.envs import resets as R
from sdamp.envs.assist import GetUpAssist
from sdamp.envs.cfg_check import check_env_cfg
from sdamp.envs.commands import CommandManager
from sdamp.envs.fall_curriculum import FALLEN_KINDS, UPRIGHT_KINDS, FallCurriculum
from sdamp.envs.kinematics import BatchedFK
from sdamp.envs.observations import LowState, ObservationBuilder, clock_advance
from sdamp.envs.rewards import RewardInputs, RewardManager, is_fallen
from sdamp.envs.sim import BatchedPhysics, load_training_model, make_robot_models, randomize_params, set_robot_params
from sdamp.motions.dataset import RECOVERY_CLIP, RUN_CLIP, WALK_CLIP
from sdamp.motions.features import GRAVITY_Z_INDEX, KEY_BODIES, amp_features
from sdamp.motions.quat import projected_gravity, quat_mul, quat_rotate_inverse
from sdamp.robot import g1
from sdamp.robot.gate import gate_signal as _gate_signal
from sdamp.robot.standing import CriteriaCfg, seconds_to_stand, standing, tilt_of_gravity_z

GATE_BINS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.2, 2.0)
"""Edges of the |g_z + 1| histogram written to extras["log"] (last bin closed)."""

PRIVILEGED_TERMS = (("base_lin_vel_b", 3), ("base_height", 1), ("foot_contact", 2), ("friction", 1), ("push_vel_xy", 2))
"""Critic-only terms after the noise-free policy frames: pelvis velocity (pelvis frame, m/s),
pelvis height (m), feet in contact (touch > 1 N, 0/1), floor friction of the robot, the last push's
velocity change (world xy, m/s) decaying with a 1 s time constant."""


class G1Env(VecEnv):
    """N G1 robots on flat ground (``EnvCfg``).

    Attributes (rsl-rl VecEnv): num_envs, num_actions (29), max_episode_length (policy steps),
    episode_length_buf (N,) int64, device, cfg. Also ``step_dt`` (policy dt, s) and
    ``task_reward_dt_scaled`` (False: rewards are per step, not multiplied by dt).

    Args:
        cfg: the configuration (validated here).
        motion_library: a ``sdamp.motions.library.MotionLibrary`` for reference-state init; built
            on demand (from ``cfg.resets.motion_dir``) when None and RSI fractions are > 0.
    """

    task_reward_dt_scaled = False

    def __init__(self, cfg: EnvCfg | None = None, motion_library=None):
        self.cfg = cfg = check_env_cfg(cfg or EnvCfg())
        sc = cfg.sim
        self.num_envs = n = sc.num_envs
        self.num_actions = g1.NUM_JOINTS
        self.device = torch.device(sc.device)
        self.decimation = sc.decimation
        self.sim_dt = sc.sim_dt_s
        self.step_dt = sc.policy_dt_s
        self.max_episode_length = int(round(sc.episode_length_s / self.step_dt))
        self.episode_length_buf = torch.zeros(n, dtype=torch.long, device=self.device)
        self._gait_phase = np.zeros(n)
        """(N,) gait clock phase of the current step (``gait_phase``)."""
        self.rng = np.random.default_rng(sc.seed)

        model, lay = load_training_model(sc.scene_path)
        model.opt.timestep = sc.sim_dt_s
        self.model, self.layout = model, lay
        dr = cfg.domain_rand
        self.params, mass_scale = randomize_params(model, dr, n, self.rng)
        model_dr = dr.friction or dr.link_mass or dr.base_com or dr.kp_kd or dr.motor_strength
        models = make_robot_models(model, lay, self.params, mass_scale) if model_dr else model
        self._robot_models = models if model_dr else None
        self.physics = BatchedPhysics(models, n, sc.num_threads)
        self.scene_digest = R.scene_sha256(sc.scene_path)

        self._fk = BatchedFK(model, (g1.BASE_BODY,) + KEY_BODIES + (g1.HEAD_BODY,))
        head = model.body(g1.HEAD_BODY).id
        geoms = [gi for gi in range(model.ngeom) if model.geom_bodyid[gi] == head]
        self._head_point_b = model.geom_pos[geoms[0]].copy() if geoms else np.zeros(3)
        stand = lay.stand_qpos[None]
        _, head_h, feet_z, _ = self._kin(stand)
        self.feet_height_stand = feet_z[0]
        """World height of the foot bodies (FEET_BODIES) in the standing pose, m."""
        self.body_weight = float(model.body_mass.sum() * -model.opt.gravity[2])
        """The nominal robot's weight m g (N), before mass randomization."""
        self.base_height_target = float(stand[0, 2])
        self.head_height_target = float(head_h[0])

        self.obs_builder = ObservationBuilder(cfg.policy_terms(), cfg.observations.history_length, n)
        self.critic_builder = ObservationBuilder(cfg.policy_terms(), cfg.observations.critic_history_length, n)
        self.commands_mgr = CommandManager(cfg.commands, n, self.step_dt, self.rng)
        self.fall_curriculum = FallCurriculum(cfg.fall_curriculum, cfg.resets, cfg.terminations.long_down_s)
        self.start_kind = np.zeros(n, dtype=np.int64)
        """Reset kind of each robot's episode: 0 standing, 1 locomotion clip, 2 recovery clip, 3 fallen cache."""
        self.reward_mgr = RewardManager(cfg.rewards)
        self.assist = GetUpAssist(cfg.assist, self.body_weight)
        self._torso_id = model.body(g1.TORSO_BODY).id
        self._xfrc = np.zeros((n, model.nbody, 6)) if cfg.assist.enabled else None
        self.since_fallen_s = np.full(n, 1e3)
        """Time (s) since each robot was last fallen (0 while fallen; large for a robot not fallen yet)."""
        self.stand_time_s = np.zeros(n)
        """Time (s) each robot has stood without a break (the evaluation's ``standing`` test)."""
        self.stood = np.zeros(n, dtype=bool)
        """Whether each robot has stood for ``assist.stand_hold_s`` in this episode."""
        self._stand_criteria = CriteriaCfg()

        self.state = np.zeros((n, lay.nstate))
        self._ctrl = np.zeros((n, self.decimation, model.nu))
        self._out_state = np.empty((n, self.decimation, lay.nstate))
        self._out_sensor = np.empty((n, self.decimation, model.nsensordata))
        self.actions = np.zeros((n, g1.NUM_JOINTS))
        self.last_actions = np.zeros((n, g1.NUM_JOINTS))
        self.q_des = np.tile(g1.DEFAULT_JOINT_POS, (n, 1))
        self.latency_substeps = np.zeros(n, dtype=np.int64)
        self.gyro_bias = np.zeros((n, 3))
        self.tilt_bias_quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        self.push_time_left_s = np.zeros(n)
        self.push_vel = np.zeros((n, 2))
        self.push_age_s = np.full(n, 1e3)
        self.fallen = np.zeros(n, dtype=bool)
        self.fallen_time_s = np.zeros(n)
        self.feet_air_time = np.zeros((n, 2))
        """Time (s) each foot has been off the ground (0 while touching), left/right."""
        self._contact_sub = np.zeros((n, self.decimation, 2))
        """Each foot touching (0/1), left/right, at every physics substep of the last step (the
        touch sensor of the state before each substep); its last row is the step's contact."""
        self._kp = self.params.kp[:, None, :]
        self._kd = self.params.kd[:, None, :]
        self._effort = self.params.effort[:, None, :]

        site_quat = np.array(model.site_quat[model.site(g1.IMU_SITE).id])
        self._imu_site_quat = None if np.allclose(site_quat, [1.0, 0.0, 0.0, 0.0]) else site_quat
        self._motion_library = motion_library
        self._fallen_cache = None
        self._start_frames_cache: dict[str, np.ndarray | None] = {}
        self._clip_contact_cache: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        all_ids = np.arange(n)
        self._reset(all_ids)
        self._observe(all_ids, first=True)
        self.since_fallen_s[:] = np.where(self.fallen, 0.0, 1e3)

    def _kin(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Key bodies relative to the pelvis in the pelvis frame (n, K, 3) m, the height of the
        head point (centre of the head capsule) (n,) m, the world height of the two foot bodies
        (n, 2) m, and the world z component of the head link's z axis (n,) (the head link is fixed
        to the torso: 1 with the torso upright, 0 lying), of qpos rows (n, nq)."""
        pos, rot = self._fk(qpos)
        r_pel, p_pel = rot[:, 0], pos[:, 0]
        key_b = np.einsum("nji,nkj->nki", r_pel, pos[:, 1:1 + len(KEY_BODIES)] - p_pel[:, None])
        head_w = pos[:, -1] + np.einsum("nij,j->ni", rot[:, -1], self._head_point_b)
        return key_b, head_w[:, 2], pos[:, 1:1 + len(g1.FEET_BODIES), 2], rot[:, -1, 2, 2]

    def _measure(self, ids: np.ndarray) -> dict:
        """Noise-free quantities of the current state of robots ``ids`` (all batched)."""
        st = self.state[ids]
        qpos = st[:, self.layout.state_qpos]
        qvel = st[:, self.layout.state_qvel]
        key_b, head_h, feet_z, torso_up_z = self._kin(qpos)
        quat = qpos[:, 3:7] / np.linalg.norm(qpos[:, 3:7], axis=1, keepdims=True)
        return {
            "qpos": qpos, "qvel": qvel, "quat": quat, "key_b": key_b, "head_height": head_h, "feet_z": feet_z,
            "torso_up_z": torso_up_z,
            "base_height": qpos[:, 2].copy(),
            "gravity_b": projected_gravity(quat),
            "lin_vel_b": quat_rotate_inverse(quat, qvel[:, 0:3]),
            "ang_vel_b": qvel[:, 3:6],
            "joint_pos": qpos[:, self.layout.qpos_adr], "joint_vel": qvel[:, self.layout.dof_adr],
        }

    def _low_state(self, m: dict, ids: np.ndarray, biased: bool) -> LowState:
        """What the robot's low state would report (IMU frame = site frame in the pelvis)."""
        quat, gyro = m["quat"], m["ang_vel_b"]
        if self._imu_site_quat is not None:
            gyro = gyro @ self.layout.imu_site_rot_b
            quat = quat_mul(quat, np.broadcast_to(self._imu_site_quat, quat.shape))
        if biased:
            quat = quat_mul(quat, self.tilt_bias_quat[ids])
            gyro = gyro + self.gyro_bias[ids]
        return LowState(quat, gyro, m["joint_pos"], m["joint_vel"],
                        self.commands_mgr.commands[ids].astype(np.float64), self.actions[ids],
                        self.gait_phase()[ids])

    def gait_phase(self, ahead: int = 0) -> np.ndarray:
        """(N,) phase of the gait clock in [0, 1): now (``ahead`` 0) or after this policy step
        under the current commands (``ahead`` 1; ``clock_advance``); 0 at a reset (g1_fsm starts
        its clock at 0 when it enters POLICY). With a fixed period it is frac(episode time / period)."""
        if ahead not in (0, 1):
            raise ValueError(f"gait_phase: ahead {ahead} is not 0 or 1")
        if ahead == 0:
            return self._gait_phase.copy()
        o = self.cfg.observations
        return clock_advance(self._gait_phase, self.commands_mgr.commands, self.step_dt, o.gait_period_s,
                             o.gait_period_fast_s, o.gait_period_speeds_mps)

    def _fallen_states(self) -> dict:
        if self._fallen_cache is None:
            rc = self.cfg.resets
            states = R.load_fallen_states(rc.fallen_cache_path, self.scene_digest, self.model.nq, self.model.nv,
                                          rc.fallen_cache_flat_fraction)
            if states is None:
                gen = R.generate_fallen_states(self.model, self.layout, rc.fallen_cache_generate_count,
                                               np.random.default_rng(self.cfg.sim.seed + 1),
                                               flat_fraction=rc.fallen_cache_flat_fraction, nthread=self.cfg.sim.num_threads)
                R.save_fallen_states(rc.fallen_cache_path, gen, self.scene_digest)
                states = {"qpos": gen["qpos"], "qvel": gen["qvel"], "flat": gen["flat"]}
            self._fallen_cache = states
        return self._fallen_cache

    def _library(self):
        if self._motion_library is None:
            from sdamp.motions.library import MotionLibrary

            rc = self.cfg.resets
            self._motion_library = MotionLibrary(rc.motion_dir, cache=rc.motion_cache_path)
        return self._motion_library

    def recovery_clip_to_stand(self) -> tuple[np.ndarray, np.ndarray]:
        """(fallen (M,) bool by the rewards' definition, seconds to stand (M,)) of each frame of
        the recovery clip; standing is the evaluation's test (``sdamp.robot.standing.seconds_to_stand``)."""
        c, rw = self._library()[RECOVERY_CLIP], self.cfg.rewards
        quat = c.qpos[:, 3:7] / np.linalg.norm(c.qpos[:, 3:7], axis=1, keepdims=True)
        fallen = is_fallen(projected_gravity(quat), c.qpos[:, 2], rw.fallen_gate_threshold, rw.fallen_height_m)
        return fallen, seconds_to_stand(c.qpos[:, 2], tilt_of_gravity_z(projected_gravity(quat)[:, 2]), c.rate_hz)

    def clip_floor_lift(self, name: str) -> np.ndarray:
        """(M,) m: how far each frame of clip ``name`` must be raised so that no collision geom of
        the training model is inside the floor (0 where none is); cached per clip. Reference-state
        starts add it to ``resets.clip_height_offset_m``, and the expert features of the
        discriminators are raised by it too (``sdamp.amp.glue.lifted_expert_features``). Why: the
        retargeted recovery clip puts the robot up to 116 mm into the floor (78 % of its fallen
        frames more than 5 mm), and MuJoCo pushes such a start out with a kick."""
        return self._clip_contacts(name)[0]

    def clip_self_penetration(self, name: str) -> np.ndarray:
        """(M,) m: the deepest overlap of two of the robot's own collision geoms in each frame of
        clip ``name`` (0 where none overlap); cached per clip. It does not depend on the lift."""
        return self._clip_contacts(name)[1]

    def _clip_contacts(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        if name not in self._clip_contact_cache:
            c, model = self._library()[name], self.model
            data = mujoco.MjData(model)
            floor = model.geom_bodyid == 0
            lift, pen = np.zeros(c.num_frames), np.zeros(c.num_frames)
            for f in range(c.num_frames):
                data.qpos[:] = c.qpos[f]
                mujoco.mj_kinematics(model, data)
                mujoco.mj_collision(model, data)
                con = data.contact[:data.ncon]
                on_floor = floor[con.geom1] | floor[con.geom2]
                if on_floor.any():
                    lift[f] = max(0.0, -float(con.dist[on_floor].min()))
                if (~on_floor).any():
                    pen[f] = max(0.0, -float(con.dist[~on_floor].min()))
            self._clip_contact_cache[name] = (lift, pen)
        return self._clip_contact_cache[name]

    def clip_start_ok(self, name: str) -> np.ndarray:
        """(M,) bool: frames of clip ``name`` that pass ``resets.rsi_max_self_penetration_m``."""
        limit = self.cfg.resets.rsi_max_self_penetration_m
        if limit is None:
            return np.ones(self._library()[name].num_frames, dtype=bool)
        return self.clip_self_penetration(name) <= limit

    def _start_frames(self, name: str) -> np.ndarray | None:
        """Frames of clip ``name`` that reference-state starts draw from (None: all). Every clip:
        ``clip_start_ok``; the recovery clip also only its fallen frames within
        ``resets.rsi_recovery_window_s`` of the clip standing."""
        if name not in self._start_frames_cache:
            rc = self.cfg.resets
            ok = None if rc.rsi_max_self_penetration_m is None else self.clip_start_ok(name)
            if name == RECOVERY_CLIP and rc.rsi_recovery_window_s is not None:
                fallen, to_stand = self.recovery_clip_to_stand()
                ok = (fallen & (to_stand <= rc.rsi_recovery_window_s)) & (True if ok is None else ok)
            frames = None if ok is None else np.flatnonzero(ok)
            if frames is not None and not frames.size:
                raise ValueError(f"resets.rsi_recovery_window_s {rc.rsi_recovery_window_s} s and "
                                 f"resets.rsi_max_self_penetration_m {rc.rsi_max_self_penetration_m} m "
                                 f"leave no start frame of {name}")
            self._start_frames_cache[name] = frames
        return self._start_frames_cache[name]

    def _initial_states(self, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """qpos (n, nq), qvel (n, nv) for robots ``ids`` (their new commands already drawn)."""
        rc, rng, lay = self.cfg.resets, self.rng, self.layout
        k = len(ids)
        kind = rng.choice(4, size=k, p=self.fall_curriculum.reset_fractions())
        self.start_kind[ids] = kind
        qpos = np.tile(lay.stand_qpos, (k, 1))
        qvel = np.zeros((k, self.model.nv))
        j = lay.qpos_adr
        sel = kind == 0
        if sel.any():
            noise = rng.uniform(-rc.joint_pos_noise_rad, rc.joint_pos_noise_rad, (int(sel.sum()), len(j)))
            qpos[np.ix_(sel, j)] = np.clip(qpos[np.ix_(sel, j)] + noise, lay.joint_range[:, 0], lay.joint_range[:, 1])
        vx = self.commands_mgr.commands[ids, 0]
        for code, clip_of in ((1, lambda s: np.where(vx[s] > rc.rsi_run_above_mps, 1, 0)), (2, None)):
            sel = np.flatnonzero(kind == code)
            if not len(sel):
                continue
            which = clip_of(sel) if clip_of is not None else np.full(len(sel), 2)
            for c, name in enumerate((WALK_CLIP, RUN_CLIP, RECOVERY_CLIP)):
                rows = sel[which == c]
                if len(rows):
                    b = self._library().sample_states(name, len(rows), rng, frames=self._start_frames(name))
                    qpos[rows], qvel[rows] = b.qpos, b.qvel
                    qpos[rows, 2] += rc.clip_height_offset_m + self.clip_floor_lift(name)[b.frame]
        sel = np.flatnonzero(kind == 3)
        if len(sel):
            cache = self._fallen_states()
            pick = rng.integers(0, cache["qpos"].shape[0], size=len(sel))
            qpos[sel], qvel[sel] = cache["qpos"][pick], cache["qvel"][pick]
        qpos[:, 0:2] = 0.0
        qpos, qvel = R.rotate_heading(qpos, qvel, rng.uniform(-np.pi, np.pi, size=k))
        return qpos, qvel

    def _redraw_params(self, ids: np.ndarray) -> None:
        """New friction, masses, COM, gains and motor strength for robots ``ids`` (the construction
        draw's distribution), written into their model copies and into ``self.params``."""
        new, mass_scale = randomize_params(self.model, self.cfg.domain_rand, len(ids), self.rng)
        for j, i in enumerate(ids):
            for name in ("friction", "kp", "kd", "effort", "base_mass_add_kg", "base_com_offset_m"):
                getattr(self.params, name)[i] = getattr(new, name)[j]
            set_robot_params(self._robot_models[i], self.model, self.layout, self.params, int(i), mass_scale[j])

    def _reset(self, ids: np.ndarray) -> None:
        """New episode for robots ``ids``: command, initial state, latency, IMU bias, push timer."""
        if not len(ids):
            return
        dr, rng = self.cfg.domain_rand, self.rng
        if dr.redraw_per_episode and self._robot_models is not None:
            self._redraw_params(ids)
        self.commands_mgr.resample(ids)
        qpos, qvel = self._initial_states(ids)
        self.state[ids] = 0.0
        self.state[np.ix_(ids, np.arange(self.layout.state_qpos.start, self.layout.state_qpos.stop))] = qpos
        self.state[np.ix_(ids, np.arange(self.layout.state_qvel.start, self.layout.state_qvel.stop))] = qvel
        self.actions[ids] = 0.0
        self.last_actions[ids] = 0.0
        self.q_des[ids] = g1.DEFAULT_JOINT_POS
        k = len(ids)
        lo, hi = dr.action_latency_substeps
        self.latency_substeps[ids] = rng.integers(lo, hi + 1, size=k) if dr.action_latency else 0
        if dr.imu_bias:
            self.gyro_bias[ids] = rng.uniform(-dr.gyro_bias_rad_s, dr.gyro_bias_rad_s, (k, 3))
            axis = np.concatenate([rng.normal(size=(k, 2)), np.zeros((k, 1))], axis=1)
            axis /= np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), 1e-9)
            ang = rng.uniform(0.0, dr.gravity_tilt_bias_rad, size=(k, 1))
            self.tilt_bias_quat[ids] = np.concatenate([np.cos(ang / 2), axis * np.sin(ang / 2)], axis=1)
        self.push_time_left_s[ids] = rng.uniform(*dr.push_interval_s, size=k)
        self.push_vel[ids] = 0.0
        self.push_age_s[ids] = 1e3
        self.fallen_time_s[ids] = 0.0
        self.stand_time_s[ids] = 0.0
        self.stood[ids] = False
        self.feet_air_time[ids] = 0.0
        self._contact_sub[ids] = 0.0
        ep = self.episode_length_buf.cpu().numpy().copy()
        ep[ids] = 0
        self.episode_length_buf = torch.as_tensor(ep, device=self.device)
        self._gait_phase[ids] = 0.0

    def _observe(self, ids: np.ndarray, first: bool = False, m: dict | None = None,
                 fallen: np.ndarray | None = None) -> None:
        """Recompute the cached observation rows of robots ``ids`` from their current state.
        ``first``: those rows start a new history (every slot = the current frame). ``m`` and
        ``fallen``: the step's measurements and fallen mask of ``ids`` when already computed."""
        m = self._measure(ids) if m is None else m
        noise_rng = self.rng if self.cfg.observations.add_noise else None
        pol = self.obs_builder.frame(self._low_state(m, ids, biased=True), noise_rng)
        cri = self.critic_builder.frame(self._low_state(m, ids, biased=False))
        if fallen is None:
            fallen = is_fallen(m["gravity_b"], m["base_height"], self.cfg.rewards.fallen_gate_threshold,
                               self.cfg.rewards.fallen_height_m)
        priv = np.concatenate([
            m["lin_vel_b"], m["base_height"][:, None], self._contact_sub[ids, -1], self.params.friction[ids, None],
            self.push_vel[ids] * np.exp(-self.push_age_s[ids])[:, None],
        ], axis=1)
        amp = amp_features(m["qpos"], m["qvel"], m["key_b"])
        if first:
            self._pol_frame = np.zeros((self.num_envs, self.obs_builder.frame_dim))
            self._cri_frame = np.zeros((self.num_envs, self.critic_builder.frame_dim))
            self._priv = np.zeros((self.num_envs, priv.shape[1]))
            self._amp = np.zeros((self.num_envs, amp.shape[1]))
            self._gravity_z = np.zeros(self.num_envs)
            self._torso_up_z = np.zeros(self.num_envs)
        self._pol_frame[ids] = pol
        self._cri_frame[ids] = cri
        self._priv[ids] = priv
        self._amp[ids] = amp
        self._gravity_z[ids] = m["gravity_b"][:, 2]
        self._torso_up_z[ids] = m["torso_up_z"]
        self.fallen[ids] = fallen
        if first:
            self._push_history(ids)

    def _push_history(self, reset_ids: np.ndarray) -> None:
        self._policy_obs = self.obs_builder.push(self._pol_frame, reset_ids)
        self._critic_hist = self.critic_builder.push(self._cri_frame, reset_ids)

    def get_observations(self) -> TensorDict:
        """TensorDict with groups ``policy`` (N, 384), ``critic`` (N, 96*H_c + 9) and ``amp`` (N, F)."""
        n = self.num_envs
        critic = np.concatenate([self._critic_hist, self._priv], axis=1)
        return TensorDict({
            "policy": torch.from_numpy(self._policy_obs.astype(np.float32)),
            "critic": torch.from_numpy(critic.astype(np.float32)),
            "amp": torch.from_numpy(self._amp.astype(np.float32)),
        }, batch_size=[n], device="cpu").to(self.device)

    @property
    def commands(self) -> torch.Tensor:
        """(N, 3) float32 vx, vy (m/s, body frame), wz (rad/s) in force for the next step; on CPU
        this shares memory with the env's command buffer."""
        return torch.from_numpy(self.commands_mgr.commands).to(self.device)

    @property
    def gate_signal(self) -> torch.Tensor:
        """(N,) |g_z + 1| of the current (noise-free) state: the paper's gate signal."""
        return torch.from_numpy(_gate_signal(self._gravity_z)).float().to(self.device)

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        """One policy step (``decimation`` physics substeps). actions: (N, 29) raw policy output.

        Returns (observations, rewards (N,), dones (N,), extras) with extras["time_outs"] (N,)
        bool, extras["log"] (scalars), extras["amp_terminal"] (N, F) the true s_t+1 features of
        every robot (for ended robots the pre-reset state; other rows equal obs["amp"]) and
        extras["amp_terminal_ids"] (k,) the ended robots.
        """
        n, lay, dec = self.num_envs, self.layout, self.decimation
        a = actions.detach().to("cpu", torch.float64).numpy()
        if a.shape != (n, self.num_actions):
            raise ValueError(f"actions: shape {a.shape}, expected {(n, self.num_actions)}")
        clip = self.cfg.sim.action_clip
        a = np.clip(a, -clip, clip) if clip is not None else a.copy()
        self.last_actions[:] = self.actions
        self.actions[:] = a
        # PD target: q_des = default + scale * a; the previous target stays for latency_substeps.
        q_new = g1.DEFAULT_JOINT_POS + g1.ACTION_SCALE * a
        delayed = np.arange(dec)[None, :] < self.latency_substeps[:, None]
        self._ctrl[:, :, lay.actuator_ids] = np.where(delayed[..., None], self.q_des[:, None, :], q_new[:, None, :])
        self.q_des[:] = q_new
        self._apply_pushes()
        assist_fz = self._assist_force()

        start = self.state
        self.physics.step(start, self._ctrl, self._out_state, self._out_sensor, xfrc=self._xfrc)
        # A copy, never a view: with one robot out_state[:, -1] is already contiguous, and a view would
        # alias the next step's start with its output.
        self.state = self._out_state[:, -1].copy()
        foot_force = self._out_sensor[:, -1, lay.touch_adr]
        self._contact_sub = (self._out_sensor[:, :, lay.touch_adr] > 1.0).astype(np.float64)
        contact = self._contact_sub[:, -1]
        touching = contact > 0.5
        touchdown_air_time = np.where(touching & (self.feet_air_time > 0.0), self.feet_air_time + self.step_dt, 0.0)
        self.feet_air_time = np.where(touching, 0.0, self.feet_air_time + self.step_dt)

        all_ids = np.arange(n)
        m = self._measure(all_ids)
        before = np.concatenate([start[:, None, :], self._out_state[:, :-1]], axis=1)
        q_sub = before[:, :, lay.state_qpos][:, :, lay.qpos_adr]
        dq_sub = before[:, :, lay.state_qvel][:, :, lay.dof_adr]
        target = np.clip(self._ctrl[:, :, lay.actuator_ids], lay.joint_range[:, 0], lay.joint_range[:, 1])
        torque = np.clip(self._kp * (target - q_sub) - self._kd * dq_sub, -self._effort, self._effort)
        joint_acc = (m["joint_vel"] - dq_sub[:, -1]) / self.sim_dt

        rc = self.cfg.rewards
        was_fallen = self.fallen.copy()
        fallen = is_fallen(m["gravity_b"], m["base_height"], rc.fallen_gate_threshold, rc.fallen_height_m)
        rin = RewardInputs(
            commands=self.commands_mgr.commands.astype(np.float64), base_lin_vel_b=m["lin_vel_b"],
            base_ang_vel_b=m["ang_vel_b"], gravity_b=m["gravity_b"], base_height=m["base_height"],
            head_height=m["head_height"], joint_pos=m["joint_pos"], joint_vel=m["joint_vel"], joint_acc=joint_acc,
            action=self.actions, last_action=self.last_actions, torque=torque, joint_vel_sub=dq_sub,
            fallen=fallen, was_fallen=was_fallen, default_joint_pos=g1.DEFAULT_JOINT_POS,
            base_height_target=self.base_height_target, head_height_target=self.head_height_target,
            touchdown_air_time=touchdown_air_time,
            gait_phase=self.gait_phase(ahead=1),  # the state after this step (the counter moves below)
            contact=contact, foot_clearance=m["feet_z"] - self.feet_height_stand,
            foot_force=foot_force, body_weight=self.body_weight, torso_up_z=m["torso_up_z"],
            contact_sub=self._contact_sub,
        )
        reward, parts = self.reward_mgr.compute(rin)

        tc = self.cfg.terminations
        # MuJoCo resets a robot's data on NaN/huge qvel (mj_checkVel); its clock then restarts.
        bad = np.abs(self.state[:, 0] - (start[:, 0] + dec * self.sim_dt)) > 0.5 * self.sim_dt
        bad |= ~np.isfinite(self.state).all(axis=1)
        bad |= np.abs(m["joint_vel"]).max(axis=1) > tc.max_joint_vel_rad_s
        bad |= np.linalg.norm(m["qvel"][:, 0:3], axis=1) > tc.max_base_lin_vel_mps
        reward = np.where(bad, 0.0, reward)
        self.fallen_time_s = np.where(fallen, self.fallen_time_s + self.step_dt, 0.0)
        self.since_fallen_s = np.where(fallen, 0.0, self.since_fallen_s + self.step_dt)
        up = standing(m["base_height"], tilt_of_gravity_z(m["gravity_b"][:, 2]), self._stand_criteria)
        self.stand_time_s = np.where(up, self.stand_time_s + self.step_dt, 0.0)
        self.stood |= self.stand_time_s >= self.cfg.assist.stand_hold_s - 1e-9
        ep = self.episode_length_buf.cpu().numpy() + 1
        self.episode_length_buf = torch.as_tensor(ep, device=self.device)
        self._gait_phase = rin.gait_phase  # the clock moves with the command of this step
        time_out = ep >= self.max_episode_length
        long_down_s = self.fall_curriculum.long_down_s
        if long_down_s is not None:
            time_out |= self.fallen_time_s >= long_down_s
        time_out &= ~bad
        done = bad | time_out

        vx_err = np.abs(rin.commands[:, 0] - m["lin_vel_b"][:, 0])
        self.commands_mgr.step(vx_err, ~fallen)
        self.fall_curriculum.step(fallen & ~was_fallen, np.isin(self.start_kind, UPRIGHT_KINDS), self.step_dt)
        self.push_age_s += self.step_dt

        done_ids = np.flatnonzero(done)
        ended_len_s = ep[done_ids] * self.step_dt
        fallen_start = done_ids[np.isin(self.start_kind[done_ids], FALLEN_KINDS)]
        self.assist.step(self.stood[fallen_start])
        self._observe(all_ids, m=m, fallen=fallen)  # also sets self.fallen
        amp_terminal = self._amp.copy()
        if len(done_ids):
            self._reset(done_ids)
            self._observe(done_ids)
            self.since_fallen_s[done_ids] = np.where(self.fallen[done_ids], 0.0, 1e3)
        self._push_history(done_ids)

        extras = {
            "time_outs": torch.from_numpy(time_out).to(self.device),
            "amp_terminal": torch.from_numpy(amp_terminal.astype(np.float32)).to(self.device),
            "amp_terminal_ids": torch.from_numpy(done_ids).to(self.device),
            "log": self._log(parts, fallen, rin.commands, m, ended_len_s, assist_fz),
        }
        return (self.get_observations(), torch.from_numpy(reward.astype(np.float32)).to(self.device),
                torch.from_numpy(done).to(self.device), extras)

    def _assist_force(self) -> np.ndarray:
        """Set the torso's upward pull of this step in ``self._xfrc`` (``sdamp.envs.assist``) from
        the state at its start; returns the (N,) force, N (zeros when the assist is off)."""
        if self._xfrc is None:
            return np.zeros(self.num_envs)
        base_h = self.state[:, self.layout.state_qpos.start + 2]
        fz = self.assist.force_z(self.since_fallen_s, self._torso_up_z, base_h, self.base_height_target)
        self._xfrc[:, self._torso_id, 2] = fz
        return fz

    def _apply_pushes(self) -> None:
        dr = self.cfg.domain_rand
        if not dr.pushes:
            return
        self.push_time_left_s -= self.step_dt
        ids = np.flatnonzero(self.push_time_left_s <= 0.0)
        if not len(ids):
            return
        rng, k = self.rng, len(ids)
        vmax = np.where(rng.random(k) < dr.strong_push_fraction, dr.strong_push_vel_xy_mps, dr.push_vel_xy_mps)
        ang = rng.uniform(-np.pi, np.pi, size=k)
        mag = vmax * np.sqrt(rng.random(k))
        dv = np.stack([mag * np.cos(ang), mag * np.sin(ang)], axis=1)
        v0 = self.layout.state_qvel.start
        self.state[ids, v0:v0 + 2] += dv
        self.push_vel[ids] = dv
        self.push_age_s[ids] = 0.0
        self.push_time_left_s[ids] = rng.uniform(*dr.push_interval_s, size=k)

    def _log(self, parts: dict, fallen: np.ndarray, cmd: np.ndarray, m: dict, ended_len_s: np.ndarray,
             assist_fz: np.ndarray) -> dict:
        """Scalars for rsl-rl's logger (keys with '/' are written as they are)."""
        log = {f"Env/rew_{k}": float(v.mean()) for k, v in parts.items()}
        log["Env/fallen_frac"] = float(fallen.mean())
        gate = _gate_signal(m["gravity_b"][:, 2])
        hist, _ = np.histogram(np.clip(gate, 0.0, 2.0), bins=GATE_BINS)
        for lo, hi, c in zip(GATE_BINS[:-1], GATE_BINS[1:], hist):
            log[f"Env/gate_frac_{lo:.1f}_{hi:.1f}"] = float(c / len(gate))
        log["Env/gate_mean"] = float(gate.mean())
        up = ~fallen
        fast = self.commands_mgr.fast
        err_xy = np.linalg.norm(cmd[:, :2] - m["lin_vel_b"][:, :2], axis=1)
        err_wz = np.abs(cmd[:, 2] - m["ang_vel_b"][:, 2])
        for name, sel in (("normal", up & ~fast), ("fast", up & fast)):
            if sel.any():
                log[f"Env/track_err_xy_{name}"] = float(err_xy[sel].mean())
                log[f"Env/track_err_wz_{name}"] = float(err_wz[sel].mean())
        if len(ended_len_s):
            log["Env/episode_length_s"] = float(ended_len_s.mean())
        log["Env/curriculum_level"] = float(self.commands_mgr.level)
        fc = self.fall_curriculum
        log["Env/fall_curriculum_level"] = fc.level
        if not np.isnan(fc.fall_rate_ema):
            log["Env/falls_per_s_upright_starts"] = fc.fall_rate_ema
        log["Env/fast_command_frac"] = float(fast.mean())
        if not np.isnan(self.assist.success_ema):
            log["Env/fallen_starts_stood"] = self.assist.success_ema
        if self.cfg.assist.enabled:
            log["Env/assist_level"] = self.assist.level
            log["Env/assist_pulled_frac"] = float((assist_fz > 0.0).mean())
        return log

    def obs_term_specs(self) -> list[dict]:
        """The policy observation terms for bundle.json (docs/bundle.md), frame-major history;
        ``gait_phase`` carries its clock period ``period_s``."""
        o = self.cfg.observations
        clock = {"period_s": float(o.gait_period_s)}
        if o.gait_period_fast_s is not None:
            clock["period_fast_s"] = float(o.gait_period_fast_s)
            clock["period_speeds_mps"] = [float(v) for v in o.gait_period_speeds_mps]
        return self.obs_builder.specs({"gait_phase": clock})

    def bundle_info(self) -> dict:
        """What the exporter writes besides the network: timing, the observation (terms, layout,
        dim), command ranges for normal and fast mode, action clip, and the nominal PD gains,
        effort limits and joint limits read from the compiled training model (JOINT_NAMES order)."""
        lay, mdl = self.layout, self.model
        c = self.cfg.commands
        return {
            "timing": {"policy_dt_s": self.step_dt, "sim_dt_s": self.sim_dt, "decimation": self.decimation},
            "observation": {"history_layout": "frame_major", "terms": self.obs_term_specs(),
                            "dim": self.obs_builder.frame_dim * self.obs_builder.history_length},
            "commands": {mode: {ax: [float(v) for v in getattr(getattr(c, mode), ax)] for ax in ("vx", "vy", "wz")}
                         for mode in ("normal", "fast")},
            "action_clip": self.cfg.sim.action_clip,
            "joints": {
                "kp": mdl.actuator_gainprm[lay.actuator_ids, 0].tolist(),
                "kd": (-mdl.actuator_biasprm[lay.actuator_ids, 2]).tolist(),
                "effort_limit": mdl.actuator_forcerange[lay.actuator_ids, 1].tolist(),
                "default_pos": g1.DEFAULT_JOINT_POS.tolist(),
                "action_scale": g1.ACTION_SCALE.tolist(),
                "action_offset": g1.DEFAULT_JOINT_POS.tolist(),
                "pos_lower": lay.joint_range[:, 0].tolist(), "pos_upper": lay.joint_range[:, 1].tolist(),
            },
        }

    def state_dict(self) -> dict:
        """Env state worth keeping across a resume: the command and fall curricula, the get-up assist."""
        return {"commands": self.commands_mgr.state_dict(), "fall_curriculum": self.fall_curriculum.state_dict(),
                "assist": self.assist.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.commands_mgr.load_state_dict(state["commands"])
        if "fall_curriculum" in state:  # checkpoints from before the fall curriculum start at its initial level
            self.fall_curriculum.load_state_dict(state["fall_curriculum"])
        if "assist" in state:  # checkpoints from before the assist: its measurement restarts
            self.assist.load_state_dict(state["assist"])

    @property
    def gravity_z_index(self) -> int:
        """Index of g_z in the ``amp`` features."""
        return GRAVITY_Z_INDEX

    def close(self) -> None:
        self.physics.close()


def obs_layout(cfg: EnvCfg) -> dict[str, list[tuple[str, int]]]:
    """Named segments of the ``policy`` and ``critic`` observations of an env built from ``cfg``,
    in order: ``("h<k>/<term>", dim)`` for history frame k (oldest first) and, for the critic,
    the privileged terms. Two configs whose layouts share names can share network inputs
    (``sdamp.amp.widen``)."""
    from sdamp.envs.observations import OBS_TERMS

    def frames(h: int) -> list[tuple[str, int]]:
        return [(f"h{k}/{t.name}", OBS_TERMS[t.name].dim) for k in range(h) for t in cfg.policy_terms()]

    o = cfg.observations
    return {"policy": frames(o.history_length),
            "critic": frames(o.critic_history_length) + [(f"priv/{n}", d) for n, d in PRIVILEGED_TERMS]}
