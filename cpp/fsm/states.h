// The five states of g1_fsm, each with OnEnter / Run / OnExit. They are driven only by Fsm
// (fsm.h), which owns the transition table; a state never switches state itself, it raises
// a fault bit or reports that FAST's exit ramp is done in the ControlContext.
#pragma once

#include <array>

#include "bundle.h"
#include "command_shaper.h"
#include "fsm_types.h"
#include "observation_builder.h"
#include "policy.h"

namespace g1::fsm {

// Bundle values in the order the 50 Hz path uses them, prepared once at start-up.
struct MotorParams {
  explicit MotorParams(const common::Bundle& bundle);

  // Motor order.
  MotorArray policy_kp{}, policy_kd{};
  MotorArray stand_kp{}, stand_kd{};
  MotorArray damping_kd{};
  MotorArray default_pos{};          // rad
  MotorArray pos_lower{}, pos_upper{};  // rad
  // Action order (joint_names).
  std::array<int, kNumJoints> motor_index{};
  std::array<float, kNumJoints> action_scale{}, action_offset{};
  bool has_action_clip = false;
  float action_clip = 0.0f;
  double stand_duration_s = 0.0;
  common::CommandRanges normal, fast;
};

// Fills cmd with the policy's targets: q_des[motor_index[i]] = clamp(action_offset[i] +
// action_scale[i] * clip(action[i]), pos_lower, pos_upper), policy kp/kd, dq_des = tau_ff = 0.
void PolicyActionToCommand(const MotorParams& p, const float* actions, JointCommand* cmd);
// Damping: kp = 0, kd = damping.kd, q_des = q_motor clamped to the limits, dq_des = tau_ff = 0.
void DampingCommand(const MotorParams& p, const MotorArray& q_motor, JointCommand* cmd);

// What a state sees during one tick.
struct ControlContext {
  const MotorParams* params = nullptr;
  Policy* policy = nullptr;
  CommandShaper* shaper = nullptr;
  int64_t now_us = 0;         // control clock
  double dt_s = 0.0;          // control time since the previous tick
  const policy::RobotState* robot = nullptr;  // newest finite low state, motor order
  // Outputs of Run().
  int32_t fault_bits = 0;     // kFault* raised this tick
  bool fast_ramp_done = false;
};

class State {
 public:
  virtual ~State() = default;
  virtual FsmState id() const = 0;
  virtual void OnEnter(ControlContext& /*ctx*/, FsmState /*from*/) {}
  virtual void Run(ControlContext& ctx, JointCommand* cmd) = 0;
  virtual void OnExit(ControlContext& /*ctx*/) {}
};

// PASSIVE and DAMP: damping only. DAMP differs by its place in the transition table.
class DampingState : public State {
 public:
  explicit DampingState(FsmState id) : id_(id) {}
  FsmState id() const override { return id_; }
  void OnEnter(ControlContext& ctx, FsmState from) override;
  void Run(ControlContext& ctx, JointCommand* cmd) override;

 private:
  FsmState id_;
};

// STAND: linear interpolation from the pose measured at entry to default_pos over
// stand.duration_s, with the stand gains; then holds default_pos.
class StandState : public State {
 public:
  FsmState id() const override { return FsmState::kStand; }
  void OnEnter(ControlContext& ctx, FsmState from) override;
  void Run(ControlContext& ctx, JointCommand* cmd) override;
  // Interpolation fraction in [0, 1] at control time now_us.
  double Alpha(int64_t now_us, double duration_s) const;

 private:
  MotorArray q_start_{};
  int64_t t_enter_us_ = 0;
};

// POLICY (normal range) and FAST (fast range, exit ramp back into the normal range).
class PolicyState : public State {
 public:
  explicit PolicyState(bool fast) : fast_(fast) {}
  FsmState id() const override { return fast_ ? FsmState::kFast : FsmState::kPolicy; }
  void OnEnter(ControlContext& ctx, FsmState from) override;
  void Run(ControlContext& ctx, JointCommand* cmd) override;
  void OnExit(ControlContext& ctx) override;

  void StartExit() { exiting_ = true; }
  void CancelExit() { exiting_ = false; }
  bool exiting() const { return exiting_; }

 private:
  bool fast_;
  bool exiting_ = false;
  std::array<float, kNumJoints> actions_{};
};

}  // namespace g1::fsm
