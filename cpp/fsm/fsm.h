// The g1_fsm core: states, the transition table, safety checks. No LCM, no threads, no clock
// of its own: the caller passes times in, so tests drive it with a fake clock.
//
// Use, once per control tick (50 Hz, bundle timing.policy_dt_s):
//   OnLowState() for each decoded low state, OnOperator() for each operator input (keyboard
//   or G1_OPERATOR, queued in arrival order), then Tick(), then publish the command.
// Tick order: operator inputs through the transition table -> safety check (stale state,
// non-finite state, upright timeout, e-stop) -> the state's Run() -> safety post-check (a
// fault raised by Run moves to DAMP and DAMP's command is sent in the same tick; q_des is
// always within the joint limits). Faults and e-stops act after the operator inputs, so a tick
// that sees one always ends in DAMP: a request queued in the same tick cannot leave DAMP before
// one damping command and one status with the fault bit have gone out. An exception thrown
// inside a tick (the policy's or any other) is caught there: DAMP, FAULT_POLICY_ERROR.
#pragma once

#include <array>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "bundle.h"
#include "command_shaper.h"
#include "fsm_types.h"
#include "g1_deploy_defaults.h"
#include "operator_input.h"
#include "policy.h"
#include "states.h"
#include "transition_table.h"

namespace g1::fsm {

struct FsmOptions {
  int64_t stale_limit_us = common::kFsmStaleLimitUs;  // no low state for longer -> DAMP
  // Optional: in POLICY / FAST, not upright again within this many seconds -> DAMP.
  std::optional<double> upright_timeout_s;
  float upright_gz = -0.8f;         // upright: projected gravity z <= this (tilt <= 36.9 deg)
  RateLimit rate_limit;
};

// Everything the core reports each tick (the LCM layer adds timing and drop counts).
struct FsmStatus {
  int64_t tick = 0;
  FsmState state = FsmState::kPassive;
  bool fast_mode = false;
  bool fast_exit_ramp = false;
  int32_t fault_bits = 0;
  int64_t last_low_state_seq = -1;
  int64_t low_state_age_us = -1;
  int8_t last_refused_state = 0;
  int8_t last_refused_from = 0;
  RefuseReason last_refused_reason = RefuseReason::kNone;
  int64_t refused_requests = 0;
  int64_t nonfinite_low_states = 0;
  int64_t operator_overflow = 0;
  Velocity cmd;
};

// A decoded low state, motor order.
struct LowState {
  int64_t seq = 0;
  policy::RobotState robot{};
  bool other_fields_finite = true;  // tau_est, imu_acc_b (not used by the policy, still checked)
};

// True when none of the n values is NaN or infinite.
bool AllFinite(const float* v, int n);
bool IsFinite(const policy::RobotState& s);
bool IsFinite(const JointCommand& c);

class Fsm {
 public:
  // Throws nothing after construction; the bundle must be validated (LoadBundle).
  Fsm(const common::Bundle& bundle, std::unique_ptr<Policy> policy, FsmOptions options);

  // A low state received at wall-clock time rx_wall_us. A non-finite one is counted and
  // rejected (the newest finite state is kept) and faults at the next tick.
  void OnLowState(const LowState& state, int64_t rx_wall_us);
  // Queued until the next Tick(); an e-stop is never lost, even if the queue is full.
  void OnOperator(const OperatorInput& input);

  // One control tick. control_us: the control clock (STAND interpolation, rate limits,
  // upright timer); wall_us: the watchdog clock (equal in wall-clock mode; in --sync the
  // control clock advances one period per low state). Writes *cmd and returns true when a
  // command must be published; false before the first finite low state (nothing to act on).
  // Never throws: an exception inside the tick damps (see the tick order above).
  bool Tick(int64_t control_us, int64_t wall_us, JointCommand* cmd);

  FsmState state() const { return current_->id(); }
  const FsmStatus& status() const { return status_; }
  const MotorParams& params() const { return params_; }
  const CommandShaper& shaper() const { return shaper_; }
  double StandAlpha(int64_t control_us) const;

  // Called on every transition and refusal with a one-line description (start-up allocation
  // is fine here: these are rare events, not the 50 Hz path). Optional.
  void SetEventLog(std::function<void(const std::string&)> log) { log_ = std::move(log); }

 private:
  bool RunTick(int64_t control_us, int64_t wall_us, JointCommand* cmd);
  bool DampAfterException(const char* what, int64_t wall_us, JointCommand* cmd);
  void UpdateStatus(int64_t wall_us);
  void Fire(Event e, ControlContext& ctx);
  void ApplyInput(const OperatorInput& in, ControlContext& ctx);
  void Refuse(Event e, RefuseReason reason);
  void RaiseFault(int32_t bits, ControlContext& ctx);
  bool HaveFreshState(int64_t wall_us) const;
  State* StateFor(FsmState s);
  const common::CommandRanges& ActiveRange() const;

  MotorParams params_;
  std::unique_ptr<Policy> policy_;
  FsmOptions options_;
  CommandShaper shaper_;
  int64_t period_us_;

  DampingState passive_{FsmState::kPassive};
  StandState stand_;
  PolicyState policy_state_{false};
  PolicyState fast_state_{true};
  DampingState damp_{FsmState::kDamp};
  State* current_ = &passive_;

  bool have_state_ = false;
  policy::RobotState robot_{};
  int64_t last_seq_ = -1;
  int64_t last_rx_wall_us_ = 0;
  bool nonfinite_pending_ = false;
  bool estop_pending_ = false;

  static constexpr int kQueueSize = 64;
  std::array<OperatorInput, kQueueSize> queue_{};
  int queue_len_ = 0;

  bool ticked_ = false;
  int64_t last_control_us_ = 0;
  int64_t last_upright_us_ = 0;
  int64_t wall_now_us_ = 0;
  FsmStatus status_;
  std::function<void(const std::string&)> log_;
};

}  // namespace g1::fsm
