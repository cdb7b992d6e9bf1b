// The g1_fsm core: states, the transition table, safety checks. No LCM, no threads, no clock
// of its own: the caller passes times in, so tests drive it with a fake clock.
//
// Use, once per control tick (50 Hz, bundle timing.policy_dt_s):
//   OnLowState() for each decoded low state, OnOperator() for each operator input (keyboard
//   or G1_OPERATOR, queued in arrival order), then Tick(), then publish the command.
// Tick order: operator inputs through the transition table -> safety check (stale or frozen
// state, non-finite state, operator overflow, upright timeout, e-stop) -> the state's Run() ->
// safety post-check (a
// fault raised by Run moves to DAMP and DAMP's command is sent in the same tick; q_des is
// always within the joint limits). Faults and e-stops act after the operator inputs, so a tick
// that sees one always ends in DAMP: a request queued in the same tick cannot leave DAMP before
// one damping command and one status with the fault bit have gone out. An exception thrown
// inside a tick (the policy's or any other) is caught there: DAMP, FAULT_POLICY_ERROR.
//
// Low states: only a state with a new seq (greater than the held one) is fresh. A repeat of the
// held seq proves the source is alive but not that it moves: no new seq for longer than the
// stale limit while repeats arrive is FAULT_FROZEN_STATE (nothing at all: FAULT_STALE_STATE). A
// seq below the held one is dropped and counted, except in DAMP, where it starts a new stream (a
// restarted source; leaving DAMP still needs a PASSIVE request and a fresh state). A source that
// fills `tick` (its own clock; 0 = none) must also advance it: new seqs with a tick that has not
// changed for longer than the stale limit are FAULT_FROZEN_STATE too (a bridge re-publishing a
// stuck driver's state under new seqs).
//
// Operator inputs: state requests, fast-mode requests and e-stops are queued in arrival order
// (common::kFsmOperatorQueueSize); a set point never takes a slot of its own after another
// input: it merges into the newest queued input, applied after that input's request, so the
// newest set point always wins and nothing it overtakes is lost. An input that finds the queue
// full (and is not a repeat of the newest queued request) is counted and damps at the next tick
// (FAULT_OPERATOR_OVERFLOW); an e-stop acts at the next tick whatever the queue holds.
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
  // --sync (one tick per low state): staleness in the plant's time. A new low state whose utime
  // is more than stale_limit_us after the previous new one -> DAMP (FAULT_STALE_STATE); on the
  // wall clock only sync_wall_limit_us without a new seq (a dead or frozen plant) damps.
  bool plant_clock = false;
  int64_t sync_wall_limit_us = common::kFsmSyncWallLimitUs;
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
  int64_t operator_overflow = 0;    // inputs that found the operator queue full
  int64_t operator_coalesced = 0;   // set points (and repeated requests) merged into a queued input
  int64_t repeated_low_states = 0;  // low states with the held seq (not fresh)
  int64_t backward_low_states = 0;  // low states whose seq went backwards (dropped outside DAMP)
  Velocity cmd;
};

// A decoded low state, motor order.
struct LowState {
  int64_t utime = 0;  // sender's clock, us (g1_sim lockstep / freerun: simulated time)
  int64_t seq = 0;
  int64_t tick = 0;   // the source's own ms clock (robot LowState_.tick via g1_bridge); 0: none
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
  // rejected (the newest finite state is kept) and faults at the next tick. Repeated and
  // backward seqs: see the top of this file.
  void OnLowState(const LowState& state, int64_t rx_wall_us);
  // Queued until the next Tick() (see the top of this file); an e-stop is never lost.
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
  // Wall-clock receive time of the newest fresh (new seq) low state; 0 before the first.
  int64_t last_fresh_state_wall_us() const { return last_rx_wall_us_; }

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

  int64_t StaleLimitUs() const;
  bool TickStuck(int64_t wall_us) const;
  void LogFault(int32_t bits, int64_t wall_us);

  bool have_state_ = false;
  policy::RobotState robot_{};
  int64_t last_seq_ = -1;
  int64_t last_utime_ = 0;
  int64_t last_rx_wall_us_ = 0;      // newest fresh state
  int64_t last_any_rx_wall_us_ = 0;  // newest finite state, fresh or repeated
  bool have_tick_ = false;           // a fresh state with a non-zero tick was seen
  int64_t last_tick_ = 0;
  int64_t tick_change_wall_us_ = 0;  // when the tick last changed
  bool nonfinite_pending_ = false;
  bool plant_gap_pending_ = false;   // plant_clock: a fresh state came too late in plant time
  int64_t plant_gap_us_ = 0;
  bool estop_pending_ = false;
  int64_t overflow_pending_ = 0;     // inputs refused by a full queue since the last tick
  int64_t backward_logged_ = 0;

  static constexpr int kQueueSize = common::kFsmOperatorQueueSize;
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
