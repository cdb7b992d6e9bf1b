// Shared helpers of the g1_fsm core tests: a hand-made bundle with distinct per-joint values
// and a non-identity motor_index, a scripted policy, and a harness that owns the fake clock.
#pragma once

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <memory>
#include <stdexcept>

#include "fsm.h"

namespace g1::fsm::testing {

inline constexpr int64_t kPeriodUs = 20000;  // 50 Hz
inline constexpr int64_t kStateUs = 2000;    // the robot's 500 Hz

// motor_index[i] = (i * 7) % 29: a permutation that maps no joint to its own slot except 0.
inline common::Bundle MakeBundle() {
  common::Bundle b;
  b.schema_version = 1;
  b.name = "test";
  b.timing.policy_dt_s = 0.02;
  b.timing.sim_dt_s = 0.005;
  b.timing.decimation = 4;
  for (int i = 0; i < kNumJoints; ++i) {
    b.joint_names[i] = common::kMotorJointNames[(i * 7) % 29];
    b.motor_index[i] = (i * 7) % 29;
    b.joints.kp[i] = 20.0 + i;
    b.joints.kd[i] = 1.0 + 0.125 * i;
    b.joints.effort_limit[i] = 50.0;
    b.joints.default_pos[i] = 0.01 * (i + 1);
    b.joints.action_scale[i] = 0.25;
    b.joints.action_offset[i] = 0.01 * (i + 1);
    b.joints.pos_lower[i] = -1.0 - 0.01 * i;
    b.joints.pos_upper[i] = 1.0 + 0.01 * i;
    b.stand.kp[i] = 100.0 + i;
    b.stand.kd[i] = 3.0 + 0.25 * i;
    b.damping.kd[i] = 0.5 + 0.0625 * i;
  }
  b.stand.duration_s = 2.0;
  b.commands.normal = {{-0.5, 1.0}, {-0.3, 0.3}, {-1.0, 1.0}};
  b.commands.fast = {{-1.5, 3.0}, {-0.5, 0.5}, {-1.5, 1.5}};
  return b;
}

// A policy with a known output: `actions` (settable by the test), or NaN, or a throw.
struct ScriptedPolicyState {
  std::array<float, kNumJoints> actions{};
  bool emit_nan = false;
  bool throw_error = false;     // Step throws std::runtime_error
  bool throw_non_std = false;   // Step throws an int (not a std::exception)
  bool throw_on_reset = false;  // Reset (entering POLICY) throws std::runtime_error
  int resets = 0;
  int steps = 0;
  float last_cmd[3] = {0, 0, 0};
};

class ScriptedPolicy : public Policy {
 public:
  explicit ScriptedPolicy(std::shared_ptr<ScriptedPolicyState> s) : s_(std::move(s)) {}
  void Reset() override {
    ++s_->resets;
    if (s_->throw_on_reset) throw std::runtime_error("scripted reset failure");
  }
  void Step(const policy::RobotState& /*state*/, const float cmd[3], float* out) override {
    ++s_->steps;
    for (int k = 0; k < 3; ++k) s_->last_cmd[k] = cmd[k];
    if (s_->throw_error) throw std::runtime_error("scripted failure");
    if (s_->throw_non_std) throw 42;
    for (int i = 0; i < kNumJoints; ++i) out[i] = s_->emit_nan && i == 3 ? NAN : s_->actions[i];
  }

 private:
  std::shared_ptr<ScriptedPolicyState> s_;
};

// A standing robot: q = 0.02 * (m + 1) - 0.1 in motor slot m, upright IMU.
inline LowState StandingState(int64_t seq) {
  LowState s;
  s.seq = seq;
  for (int m = 0; m < kNumJoints; ++m) {
    s.robot.q[m] = 0.02f * static_cast<float>(m + 1) - 0.1f;
    s.robot.dq[m] = 0.0f;
  }
  s.robot.imu_quat_wxyz[0] = 1.0f;
  return s;
}

// The options the tests' hand-derived numbers are worked out for: stale limit 50 ms, rate limits
// 1.0 m/s^2, 0.5 m/s^2, 1.0 rad/s^2. Set here, not taken from the generated deploy defaults, so
// the tests check the mechanism whatever the shipped defaults are.
inline FsmOptions TestOptions() {
  FsmOptions o;
  o.stale_limit_us = 50000;
  o.rate_limit = RateLimit{1.0f, 0.5f, 1.0f};
  return o;
}

// Drives an Fsm with a fake clock: each Tick() first feeds the 10 low states of one period
// (unless the robot is silent), then ticks at the period boundary.
class Harness {
 public:
  explicit Harness(FsmOptions options = TestOptions(), common::Bundle bundle = MakeBundle())
      : bundle_(std::move(bundle)),
        policy_(std::make_shared<ScriptedPolicyState>()),
        fsm_(bundle_, std::make_unique<ScriptedPolicy>(policy_), options) {}

  // Advances one period; returns whether a command was produced.
  bool Tick() {
    for (int k = 0; k < kPeriodUs / kStateUs; ++k) {
      now_us_ += kStateUs;
      if (robot_alive_) fsm_.OnLowState(Next(), now_us_);
    }
    return fsm_.Tick(now_us_, now_us_, &cmd_);
  }
  void Ticks(int n) {
    for (int i = 0; i < n; ++i) Tick();
  }
  void Send(const OperatorInput& in) { fsm_.OnOperator(in); }
  void Request(StateRequest r) {
    OperatorInput in;
    in.request = r;
    Send(in);
    Tick();
  }
  void Fast(FastRequest f) {
    OperatorInput in;
    in.fast = f;
    Send(in);
    Tick();
  }
  void SetVelocity(float vx, float vy, float wz) {
    OperatorInput in;
    in.velocity_update = VelocityUpdate::kSet;
    in.velocity = {vx, vy, wz};
    Send(in);
  }
  void Estop() {
    OperatorInput in;
    in.estop = true;
    Send(in);
    Tick();
  }
  // PASSIVE -> ... -> target through allowed requests (FAST at vx = 2.0 m/s reached).
  void DriveTo(FsmState target) {
    Tick();
    switch (target) {
      case FsmState::kPassive: break;
      case FsmState::kStand: Request(StateRequest::kStand); break;
      case FsmState::kPolicy: Request(StateRequest::kPolicy); break;
      case FsmState::kFast:
        Request(StateRequest::kPolicy);
        Fast(FastRequest::kEnter);
        SetVelocity(2.0f, 0.0f, 0.0f);
        Ticks(110);
        break;
      case FsmState::kDamp: Estop(); break;
    }
    ASSERT_EQ(fsm_.state(), target);
  }

  LowState Next() {
    LowState s = StandingState(++seq_);
    if (tilted_) {
      // 90 deg about body y: gravity lies along body x, projected z = 0.
      s.robot.imu_quat_wxyz[0] = std::sqrt(0.5f);
      s.robot.imu_quat_wxyz[2] = std::sqrt(0.5f);
    }
    return s;
  }

  common::Bundle bundle_;
  std::shared_ptr<ScriptedPolicyState> policy_;
  Fsm fsm_;
  JointCommand cmd_;
  int64_t now_us_ = 1000000;
  int64_t seq_ = 0;
  bool robot_alive_ = true;
  bool tilted_ = false;
};

}  // namespace g1::fsm::testing
