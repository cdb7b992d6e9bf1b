"""Robot facts of the Unitree G1 29-DoF: the one place they are typed.

Everything else reads them from here (Python) or from the compiled MJCF and the exported policy
bundle (C++). Joint arrays are in ``JOINT_NAMES`` order, which is the LAFAN1-G1 dataset column
order and Unitree's motor order (motor index i drives JOINT_NAMES[i]); it is also the order of
the hinge joints in the generated MJCF.

Gains (decision): derived from the reflected rotor inertia as mjlab does, a second-order joint
with natural frequency 10 Hz and damping ratio 2: kp = armature * w^2, kd = 2 * zeta * armature * w.
Why: it makes every joint equally fast relative to its own motor, needs no hand tuning per joint,
and is the set mjlab/BeyondMimic deploy on the real G1. The action scale follows mjlab too:
0.25 * effort / kp (a unit action asks for a quarter of the peak torque at zero velocity).
The stand state uses stiffer gains (STAND_KP/STAND_KD): 2.5x KP on every joint, and 8x KP on the
ankles. Why the ankles: a pure joint-PD stand is an inverted pendulum on the ankle springs and only
holds if their summed stiffness exceeds m g h = 33.3 kg * 9.81 * ~0.7 m ~ 226 N m/rad. With KP the
ankles give 2 * 28.5 = 57 N m/rad and the robot falls forward in ~1.5 s (so does 2.5x, 143 N m/rad);
8x gives 2 * 228 N m/rad and it stands (measured in the generated MJCF, tests/python/test_g1_model.py).
STAND_KD = KD * sqrt(2.5) on every joint; with the PD computed explicitly every 0.005 s substep,
kd * dt / armature = 1.99 for the wrists and ankles, at the edge of the explicit limit 2 (the link
inertia on top of the armature keeps it below), so do not raise STAND_KD further.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

ROBOT_NAME = "g1_29dof"
"""Robot id: the MJCF model name and the policy bundle's ``robot`` field."""

NUM_JOINTS = 29

JOINT_NAMES: tuple[str, ...] = (
    "left_hip_pitch_joint", "left_hip_roll_joint", "left_hip_yaw_joint", "left_knee_joint",
    "left_ankle_pitch_joint", "left_ankle_roll_joint",
    "right_hip_pitch_joint", "right_hip_roll_joint", "right_hip_yaw_joint", "right_knee_joint",
    "right_ankle_pitch_joint", "right_ankle_roll_joint",
    "waist_yaw_joint", "waist_roll_joint", "waist_pitch_joint",
    "left_shoulder_pitch_joint", "left_shoulder_roll_joint", "left_shoulder_yaw_joint",
    "left_elbow_joint", "left_wrist_roll_joint", "left_wrist_pitch_joint", "left_wrist_yaw_joint",
    "right_shoulder_pitch_joint", "right_shoulder_roll_joint", "right_shoulder_yaw_joint",
    "right_elbow_joint", "right_wrist_roll_joint", "right_wrist_pitch_joint", "right_wrist_yaw_joint",
)
assert len(JOINT_NAMES) == NUM_JOINTS


@dataclass(frozen=True)
class MotorCfg:
    """One motor type: reflected rotor inertia (armature, kg m^2), peak torque (N m), max speed (rad/s)."""

    name: str
    armature: float
    effort: float
    velocity: float


MOTORS: dict[str, MotorCfg] = {
    "N7520-14.3": MotorCfg("N7520-14.3", 0.010178, 88.0, 32.0),
    "N7520-22.5": MotorCfg("N7520-22.5", 0.025102, 139.0, 20.0),
    "2xN5020": MotorCfg("2xN5020", 0.007219, 50.0, 37.0),  # ankle and waist linkages
    "N5020-16": MotorCfg("N5020-16", 0.003610, 25.0, 37.0),
    "W4010-25": MotorCfg("W4010-25", 0.00425, 5.0, 22.0),
}


def _motor_of(joint: str) -> str:
    if any(k in joint for k in ("hip_pitch", "hip_yaw", "waist_yaw")):
        return "N7520-14.3"
    if any(k in joint for k in ("hip_roll", "knee")):
        return "N7520-22.5"
    if any(k in joint for k in ("ankle", "waist_roll", "waist_pitch")):
        return "2xN5020"
    if any(k in joint for k in ("shoulder", "elbow", "wrist_roll")):
        return "N5020-16"
    if any(k in joint for k in ("wrist_pitch", "wrist_yaw")):
        return "W4010-25"
    raise KeyError(f"no motor for joint {joint!r}")


JOINT_MOTOR: tuple[str, ...] = tuple(_motor_of(j) for j in JOINT_NAMES)

ARMATURE = np.array([MOTORS[m].armature for m in JOINT_MOTOR])       # kg m^2
EFFORT_LIMIT = np.array([MOTORS[m].effort for m in JOINT_MOTOR])     # N m
VELOCITY_LIMIT = np.array([MOTORS[m].velocity for m in JOINT_MOTOR]) # rad/s

# Passive joint properties written into the MJCF (per joint, SI units).
JOINT_DAMPING = np.full(NUM_JOINTS, 0.0)       # N m s / rad (the PD's kd provides damping)
JOINT_FRICTIONLOSS = np.full(NUM_JOINTS, 0.1)  # N m, dry friction of the gearbox

NATURAL_FREQ_HZ = 10.0
DAMPING_RATIO = 2.0
_OMEGA = 2.0 * math.pi * NATURAL_FREQ_HZ

KP = ARMATURE * _OMEGA**2                       # N m / rad
KD = 2.0 * DAMPING_RATIO * ARMATURE * _OMEGA    # N m s / rad
ACTION_SCALE = 0.25 * EFFORT_LIMIT / KP         # rad per unit action

STAND_STIFFNESS_FACTOR = 2.5
STAND_ANKLE_STIFFNESS_FACTOR = 8.0
_IS_ANKLE = np.array(["ankle" in j for j in JOINT_NAMES])
STAND_KP = KP * np.where(_IS_ANKLE, STAND_ANKLE_STIFFNESS_FACTOR, STAND_STIFFNESS_FACTOR)  # N m / rad
STAND_KD = KD * math.sqrt(STAND_STIFFNESS_FACTOR)  # N m s / rad, damping ratio 2 at 2.5x about the rotor
STAND_DURATION_S = 3.0
DAMPING_KD = KD.copy()                           # PASSIVE/DAMP: kp = 0, kd = the policy kd

_DEFAULT_POSE = {
    "hip_pitch": -0.312, "knee": 0.669, "ankle_pitch": -0.363,
    "shoulder_pitch": 0.2, "left_shoulder_roll": 0.2, "right_shoulder_roll": -0.2, "elbow": 0.6,
}


def _default_of(joint: str) -> float:
    for key in ("left_shoulder_roll", "right_shoulder_roll"):
        if joint.startswith(key):
            return _DEFAULT_POSE[key]
    for key, value in _DEFAULT_POSE.items():
        if key in joint and "shoulder_roll" not in key:
            return value
    return 0.0


DEFAULT_JOINT_POS = np.array([_default_of(j) for j in JOINT_NAMES])  # rad, knees bent
# The pelvis height of this pose standing on flat ground is computed, not typed: tools/make_g1_mjcf.py
# finds it from the feet and writes it into the MJCF keyframe "stand", which the env (reward and
# assist targets), g1_sim and the tests read.

# Bodies and sites the rest of the code finds by name.
BASE_BODY = "pelvis"
TORSO_BODY = "torso_link"
HEAD_BODY = "head_link"  # fixed to the torso in the URDF
IMU_SITE = "imu_in_pelvis"
FEET_BODIES = ("left_ankle_roll_link", "right_ankle_roll_link")
HAND_BODIES = ("left_wrist_yaw_link", "right_wrist_yaw_link")  # the last bodies of the arms
