// Plain types shared by the g1_fsm core, its states and its I/O (no LCM, no MuJoCo).
//
// Joint arrays named *_motor are in MOTOR order (the LCM array slot, Unitree's order);
// arrays in the policy's action order are in the bundle's joint_names order. SI units.
// Times are int64 microseconds.
#pragma once

#include <array>
#include <cstdint>
#include <string>

#include "bundle.h"

namespace g1::fsm {

inline constexpr int kNumJoints = common::kNumJoints;
using MotorArray = std::array<float, kNumJoints>;

// Values equal the fsm_status_t / operator_t constants.
enum class FsmState : int8_t { kPassive = 1, kStand = 2, kPolicy = 3, kFast = 4, kDamp = 5 };
inline constexpr int kNumStates = 5;
inline constexpr FsmState kAllStates[kNumStates] = {FsmState::kPassive, FsmState::kStand,
                                                    FsmState::kPolicy, FsmState::kFast,
                                                    FsmState::kDamp};
const char* StateName(FsmState s);

// Fault bits (fsm_status_t FAULT_*), latched until DAMP -> PASSIVE.
enum FaultBit : int32_t {
  kFaultStaleState = 1,
  kFaultNanState = 2,
  kFaultNanAction = 4,
  kFaultPolicyError = 8,
  kFaultEstop = 16,
  kFaultNotUpright = 32,
  kFaultFrozenState = 64,        // low states keep arriving, but none with a new seq
  kFaultOperatorOverflow = 128,  // an operator input found the queue full
};

// The names of the set fault bits, "A|B"; "none" for 0, "BITn" for a bit without a name.
std::string FaultNames(int32_t bits);

// Why a request was refused (fsm_status_t REFUSED_*).
enum class RefuseReason : int8_t { kNone = 0, kNotAllowed = 1, kNoState = 2 };

// The five-field joint command of one tick, motor order (low_cmd_t without header).
struct JointCommand {
  MotorArray q_des{};   // rad
  MotorArray dq_des{};  // rad/s
  MotorArray kp{};      // N m / rad
  MotorArray kd{};      // N m s / rad
  MotorArray tau_ff{};  // N m
};

// Forward, lateral and yaw-rate command: m/s, m/s, rad/s, body frame.
struct Velocity {
  float vx = 0.0f;
  float vy = 0.0f;
  float wz = 0.0f;
};

}  // namespace g1::fsm
