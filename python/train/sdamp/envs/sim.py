"""Batched MuJoCo physics for N G1 robots: one compiled model, per-robot model copies for domain
randomization, stepped by ``mujoco.rollout`` on a persistent pool of worker threads.

Decision (measured, see docs/env.md): ``mujoco.rollout`` rather than a Python thread pool over N
``MjData``. Both release the GIL; rollout loops over robots in C++, takes the whole batch as one
state array (N, nstate) and one control array (N, decimation, nu), and returns the states of every
substep as one array, so no per-robot Python code runs in the step path.

PD (decision): MuJoCo-native. Every motor of the MJCF is turned into a PD actuator in the training
model: force = kp * ctrl - kp * q - kd * dq (gain ``kp``, affine bias ``[0, -kp, -kd]``), clamped to
``forcerange = +-effort`` (times the motor-strength factor), ``ctrl = q_des`` clamped to the joint
range. This is exactly ``tau = clip(kp (q_des - q) - kd dq, +-effort)`` evaluated every physics
substep inside mj_step, with the MJCF's integrator (Euler: the kd term is explicit; stability at
the arm gains is checked in tests/python/test_env_physics.py from the joint-space inertia).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from sdamp.robot import g1

FREE_JOINT = "floating_base_joint"
FULLPHYSICS = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
CTRL = mujoco.mjtState.mjSTATE_CTRL.value
CTRL_XFRC = CTRL | mujoco.mjtState.mjSTATE_XFRC_APPLIED.value
"""Control spec with body wrenches: per substep ctrl (nu) then xfrc_applied (nbody x [force, torque], world frame)."""


class ModelLayoutError(ValueError):
    """The scene MJCF lacks something the env needs; the message names it."""


def _id(model: mujoco.MjModel, objtype, name: str, what: str) -> int:
    i = mujoco.mj_name2id(model, objtype, name)
    if i < 0:
        raise ModelLayoutError(f"{what} {name!r} is not in the model")
    return i


@dataclass(frozen=True)
class Layout:
    """Indices into MuJoCo arrays, resolved by name once.

    Attributes:
        qpos_adr, dof_adr: (29,) qpos / qvel index of each joint in g1.JOINT_NAMES order.
        actuator_ids: (29,) actuator of each joint (actuators are named like their joints).
        state_qpos, state_qvel: slices of the FULLPHYSICS state vector holding qpos and qvel.
        imu_site_rot_b: (3, 3) rotation of the IMU site in the pelvis frame.
        touch_adr: (2,) sensordata index of the left/right foot touch sensors.
        joint_range: (29, 2) joint limits, rad.
        stand_qpos: (nq,) the ``stand`` keyframe.
    """

    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    actuator_ids: np.ndarray
    state_qpos: slice
    state_qvel: slice
    nstate: int
    imu_site_rot_b: np.ndarray
    touch_adr: np.ndarray
    joint_range: np.ndarray
    stand_qpos: np.ndarray


def _state_slices(model: mujoco.MjModel) -> tuple[slice, slice, int]:
    st = mujoco.mjtState
    t = mujoco.mj_stateSize(model, st.mjSTATE_TIME.value)
    return slice(t, t + model.nq), slice(t + model.nq, t + model.nq + model.nv), mujoco.mj_stateSize(model, FULLPHYSICS)


def load_training_model(scene_path: str | Path) -> tuple[mujoco.MjModel, Layout]:
    """Compile the scene for training: visual-only geoms and unused meshes dropped, motors turned
    into PD actuators with the gains of ``g1.KP``/``g1.KD`` and limits ``+-g1.EFFORT_LIMIT``.

    Returns: the model and its Layout. Raises ModelLayoutError naming a missing joint, actuator,
    site, sensor or keyframe.
    """
    spec = mujoco.MjSpec.from_file(str(scene_path))
    for geom in list(spec.geoms):
        if geom.contype == 0 and geom.conaffinity == 0:
            spec.delete(geom)
    used = {g.meshname for g in spec.geoms if g.type == mujoco.mjtGeom.mjGEOM_MESH}
    for mesh in list(spec.meshes):
        if mesh.name not in used:
            spec.delete(mesh)
    model = spec.compile()

    fid = _id(model, mujoco.mjtObj.mjOBJ_JOINT, FREE_JOINT, "free joint")
    if model.jnt_type[fid] != mujoco.mjtJoint.mjJNT_FREE or model.jnt_qposadr[fid] != 0:
        raise ModelLayoutError(f"joint {FREE_JOINT!r} must be the free joint at qpos[0:7]")
    jids = [_id(model, mujoco.mjtObj.mjOBJ_JOINT, n, "joint") for n in g1.JOINT_NAMES]
    aids = [_id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n, "actuator") for n in g1.JOINT_NAMES]
    for n, j, a in zip(g1.JOINT_NAMES, jids, aids):
        if model.actuator_trnid[a, 0] != j or model.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT:
            raise ModelLayoutError(f"actuator {n!r} does not drive joint {n!r}")
        if model.actuator_gear[a, 0] != 1.0:
            raise ModelLayoutError(f"actuator {n!r}: gear {model.actuator_gear[a, 0]} != 1")
    jids = np.array(jids)
    aids = np.array(aids)
    joint_range = model.jnt_range[jids].copy()

    model.actuator_gaintype[aids] = mujoco.mjtGain.mjGAIN_FIXED
    model.actuator_biastype[aids] = mujoco.mjtBias.mjBIAS_AFFINE
    model.actuator_gainprm[aids] = 0.0
    model.actuator_biasprm[aids] = 0.0
    model.actuator_gainprm[aids, 0] = g1.KP
    model.actuator_biasprm[aids, 1] = -g1.KP
    model.actuator_biasprm[aids, 2] = -g1.KD
    model.actuator_ctrllimited[aids] = 1
    model.actuator_ctrlrange[aids] = joint_range
    model.actuator_forcelimited[aids] = 1
    model.actuator_forcerange[aids, 0] = -g1.EFFORT_LIMIT
    model.actuator_forcerange[aids, 1] = g1.EFFORT_LIMIT

    site = _id(model, mujoco.mjtObj.mjOBJ_SITE, g1.IMU_SITE, "site")
    if model.site_bodyid[site] != model.jnt_bodyid[fid]:
        raise ModelLayoutError(f"site {g1.IMU_SITE!r} is not on the free-joint body")
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, model.site_quat[site])
    touch = []
    for n in ("left_foot_touch", "right_foot_touch"):
        s = _id(model, mujoco.mjtObj.mjOBJ_SENSOR, n, "sensor")
        touch.append(model.sensor_adr[s])
    key = _id(model, mujoco.mjtObj.mjOBJ_KEY, "stand", "keyframe")
    sq, sv, ns = _state_slices(model)
    layout = Layout(
        qpos_adr=model.jnt_qposadr[jids].copy(), dof_adr=model.jnt_dofadr[jids].copy(), actuator_ids=aids,
        state_qpos=sq, state_qvel=sv, nstate=ns, imu_site_rot_b=rot.reshape(3, 3),
        touch_adr=np.array(touch), joint_range=joint_range, stand_qpos=model.key_qpos[key].copy(),
    )
    return model, layout


@dataclass(frozen=True)
class RobotParams:
    """Per-robot physical parameters drawn by domain randomization. Shapes: (N,) or (N, 29).

    kp, kd (N m/rad, N m s/rad) and effort (N m) are what each robot's actuators use."""

    friction: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    effort: np.ndarray
    base_mass_add_kg: np.ndarray
    base_com_offset_m: np.ndarray


def randomize_params(model: mujoco.MjModel, cfg, num_envs: int, rng: np.random.Generator) -> tuple[RobotParams, np.ndarray]:
    """Draw per-robot parameters (config ``DomainRandCfg``); switched-off items get nominal values.

    Returns: (params, link mass scale (N, nbody), 1 for the world body).
    """
    n = num_envs
    nominal_friction = float(model.geom_friction[0, 0])

    def u(flag, r, shape, default):
        return rng.uniform(r[0], r[1], size=shape) if flag else np.full(shape, default, dtype=np.float64)

    friction = u(cfg.friction, cfg.friction_range, (n,), nominal_friction)
    kp = g1.KP[None] * u(cfg.kp_kd, cfg.kp_scale_range, (n, 1), 1.0)
    kd = g1.KD[None] * u(cfg.kp_kd, cfg.kd_scale_range, (n, 1), 1.0)
    effort = g1.EFFORT_LIMIT[None] * u(cfg.motor_strength, cfg.motor_strength_range, (n, 1), 1.0)
    mass_add = u(cfg.link_mass, cfg.base_mass_add_kg, (n,), 0.0)
    mass_scale = u(cfg.link_mass, cfg.link_mass_scale_range, (n, model.nbody), 1.0)
    mass_scale[:, 0] = 1.0
    com = u(cfg.base_com, cfg.base_com_offset_m, (n, 3), 0.0)
    return RobotParams(friction, kp, kd, effort, mass_add, com), mass_scale


def set_body_params(m: mujoco.MjModel, nominal: mujoco.MjModel, friction: float, mass_scale: np.ndarray,
                    base_mass_add_kg: float, base_com_offset_m: np.ndarray) -> None:
    """Writes one robot's randomized body parameters into ``m`` from the ``nominal`` model's: the
    sliding friction of every geom = ``friction``; each body's mass and inertia x ``mass_scale``
    (Shape: (nbody,)); the pelvis then gains ``base_mass_add_kg`` (its inertia scaled in
    proportion) and its centre of mass moves by ``base_com_offset_m`` (body frame, m). g1_sim's
    RANDOMIZE control does the same (docs/sim.md). The caller runs mj_setConst."""
    base = mujoco.mj_name2id(nominal, mujoco.mjtObj.mjOBJ_BODY, g1.BASE_BODY)
    m.geom_friction[:, 0] = friction
    m.body_mass[:] = nominal.body_mass * mass_scale
    m.body_inertia[:] = nominal.body_inertia * mass_scale[:, None]
    base_scale = (nominal.body_mass[base] * mass_scale[base] + base_mass_add_kg) / max(m.body_mass[base], 1e-9)
    m.body_mass[base] *= base_scale
    m.body_inertia[base] *= base_scale
    m.body_ipos[base] = nominal.body_ipos[base] + base_com_offset_m


def make_robot_models(model: mujoco.MjModel, layout: Layout, params: RobotParams, mass_scale: np.ndarray) -> list[mujoco.MjModel]:
    """One MjModel copy per robot holding its randomized friction (all geoms' sliding friction),
    link masses and inertias (scaled), pelvis mass and COM offset, and PD gains and limits.

    This is the only per-robot loop of the env; it runs once, at construction."""
    out = []
    for i in range(params.friction.shape[0]):
        m = copy.copy(model)
        set_robot_params(m, model, layout, params, i, mass_scale[i])
        out.append(m)
    return out


def set_robot_params(m: mujoco.MjModel, nominal: mujoco.MjModel, layout: Layout, params: RobotParams, i: int,
                     mass_scale: np.ndarray) -> None:
    """Writes robot ``i``'s parameters of ``params`` (body parameters by ``set_body_params``, PD
    gains and torque limits) into its model copy ``m`` and recomputes its constants (mj_setConst).
    Used at construction and, with ``domain_rand.redraw_per_episode``, at every reset."""
    aids = layout.actuator_ids
    set_body_params(m, nominal, params.friction[i], mass_scale, params.base_mass_add_kg[i], params.base_com_offset_m[i])
    m.actuator_gainprm[aids, 0] = params.kp[i]
    m.actuator_biasprm[aids, 1] = -params.kp[i]
    m.actuator_biasprm[aids, 2] = -params.kd[i]
    m.actuator_forcerange[aids, 0] = -params.effort[i]
    m.actuator_forcerange[aids, 1] = params.effort[i]
    mujoco.mj_setConst(m, mujoco.MjData(m))


class BatchedPhysics:
    """Steps N robots from a state array with piecewise-constant PD targets.

    Args:
        models: one model (no randomization) or a list of N models of the same size signature.
        nthread: worker threads (0 or 1: the calling thread).
    """

    def __init__(self, models: mujoco.MjModel | list[mujoco.MjModel], num_envs: int, nthread: int):
        self.models = models
        self.num_envs = num_envs
        m0 = models if isinstance(models, mujoco.MjModel) else models[0]
        self.nthread = nthread if nthread > 1 else 0
        self._pool = mj_rollout.Rollout(nthread=self.nthread)
        self._datas = [mujoco.MjData(m0) for _ in range(max(self.nthread, 1))]
        self._model_list = [models] * num_envs if isinstance(models, mujoco.MjModel) else list(models)
        self._warmstart = np.zeros((num_envs, m0.nv))
        self.nstate = mujoco.mj_stateSize(m0, FULLPHYSICS)
        self.nsensordata = m0.nsensordata

    def step(self, state: np.ndarray, ctrl: np.ndarray, out_state: np.ndarray, out_sensor: np.ndarray,
             xfrc: np.ndarray | None = None) -> None:
        """Roll every robot forward ``ctrl.shape[1]`` physics steps.

        Args:
            state: (N, nstate) FULLPHYSICS states at the start.
            ctrl: (N, nstep, nu) actuator controls (PD targets, rad) per substep, C-contiguous float64.
            out_state: (N, nstep, nstate) written: the state after each substep.
            out_sensor: (N, nstep, nsensordata) written: sensors of the state BEFORE each substep
                (MuJoCo computes sensors in mj_forward, before integration).
            xfrc: None, or (N, nbody, 6) wrenches (force, torque; world frame, at each body's centre
                of mass: MuJoCo's ``xfrc_applied``) held through every substep.
        The solver warm start is zero at the first substep of every call (so a robot's trajectory
        does not depend on which thread or batch slot ran it before): deterministic.
        """
        spec = CTRL
        if xfrc is not None:
            n, nstep = ctrl.shape[:2]
            ctrl = np.concatenate([ctrl, np.broadcast_to(xfrc.reshape(n, 1, -1), (n, nstep, xfrc[0].size))], axis=2)
            spec = CTRL_XFRC
        self._pool.rollout(
            self._model_list, self._datas, state, ctrl,
            control_spec=spec, skip_checks=True, nstep=ctrl.shape[1],
            initial_warmstart=self._warmstart, state=out_state, sensordata=out_sensor,
            chunk_size=max(1, self.num_envs // (max(self.nthread, 1) * 4)),
        )

    def close(self) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool = None
