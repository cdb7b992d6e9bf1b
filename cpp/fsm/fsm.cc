#include "fsm.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <string>
#include <utility>

#include "quat.h"

namespace g1::fsm {

namespace {

bool IsPolicyState(FsmState s) { return s == FsmState::kPolicy || s == FsmState::kFast; }

// Only a velocity update: no request, no fast-mode change, no e-stop.
bool IsSetPointOnly(const OperatorInput& in) {
  return !in.estop && in.request == StateRequest::kNone && in.fast == FastRequest::kNoChange;
}

bool SameRequest(const OperatorInput& a, const OperatorInput& b) {
  return a.estop == b.estop && a.request == b.request && a.fast == b.fast;
}

// into's velocity update followed by in's, as one update. Exact for kSet / kZero and for kAdd
// onto no update; kAdd onto kSet / kAdd sums the steps (the range clamp then applies once).
void MergeVelocity(OperatorInput& into, const OperatorInput& in) {
  switch (in.velocity_update) {
    case VelocityUpdate::kNone: return;
    case VelocityUpdate::kSet:
    case VelocityUpdate::kZero:
      into.velocity_update = in.velocity_update;
      into.velocity = in.velocity;
      return;
    case VelocityUpdate::kAdd:
      switch (into.velocity_update) {
        case VelocityUpdate::kNone:
          into.velocity_update = VelocityUpdate::kAdd;
          into.velocity = in.velocity;
          return;
        case VelocityUpdate::kZero:
          into.velocity_update = VelocityUpdate::kSet;
          into.velocity = in.velocity;
          return;
        case VelocityUpdate::kSet:
        case VelocityUpdate::kAdd:
          into.velocity.vx += in.velocity.vx;
          into.velocity.vy += in.velocity.vy;
          into.velocity.wz += in.velocity.wz;
          return;
      }
  }
}

}  // namespace

bool AllFinite(const float* v, int n) {
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(v[i])) return false;
  }
  return true;
}

bool IsFinite(const policy::RobotState& s) {
  return AllFinite(s.q, kNumJoints) && AllFinite(s.dq, kNumJoints) &&
         AllFinite(s.imu_quat_wxyz, 4) && AllFinite(s.imu_gyro_b, 3);
}

bool IsFinite(const JointCommand& c) {
  return AllFinite(c.q_des.data(), kNumJoints) && AllFinite(c.dq_des.data(), kNumJoints) &&
         AllFinite(c.kp.data(), kNumJoints) && AllFinite(c.kd.data(), kNumJoints) &&
         AllFinite(c.tau_ff.data(), kNumJoints);
}

Fsm::Fsm(const common::Bundle& bundle, std::unique_ptr<Policy> policy, FsmOptions options)
    : params_(bundle),
      policy_(std::move(policy)),
      options_(options),
      shaper_(options.rate_limit),
      period_us_(static_cast<int64_t>(std::llround(bundle.timing.policy_dt_s * 1e6))) {}

void Fsm::OnLowState(const LowState& s, int64_t rx_wall_us) {
  if (!IsFinite(s.robot) || !s.other_fields_finite) {
    ++status_.nonfinite_low_states;
    nonfinite_pending_ = true;
    return;
  }
  last_any_rx_wall_us_ = rx_wall_us;
  bool restart = false;
  if (have_state_ && s.seq == last_seq_) {
    ++status_.repeated_low_states;
    return;
  }
  if (have_state_ && s.seq < last_seq_) {
    ++status_.backward_low_states;
    if (state() != FsmState::kDamp) return;
    restart = true;
  }
  if (options_.plant_clock && have_state_ && !restart && s.utime - last_utime_ > options_.stale_limit_us) {
    plant_gap_pending_ = true;
    plant_gap_us_ = s.utime - last_utime_;
  }
  if (restart) have_tick_ = false;
  if (s.tick != 0 && (!have_tick_ || s.tick != last_tick_)) {
    have_tick_ = true;
    last_tick_ = s.tick;
    tick_change_wall_us_ = rx_wall_us;
  }
  robot_ = s.robot;
  last_seq_ = s.seq;
  last_utime_ = s.utime;
  last_rx_wall_us_ = rx_wall_us;
  have_state_ = true;
}

void Fsm::OnOperator(const OperatorInput& input) {
  if (input.estop) estop_pending_ = true;
  if (queue_len_ > 0 && IsSetPointOnly(input)) {
    OperatorInput& last = queue_[queue_len_ - 1];
    const bool exact = input.velocity_update != VelocityUpdate::kAdd ||
                       last.velocity_update == VelocityUpdate::kNone;
    if (exact || queue_len_ >= kQueueSize) {
      MergeVelocity(last, input);
      ++status_.operator_coalesced;
      return;
    }
  }
  if (queue_len_ < kQueueSize) {
    queue_[queue_len_++] = input;
    return;
  }
  OperatorInput& last = queue_[kQueueSize - 1];
  if (SameRequest(last, input)) {
    MergeVelocity(last, input);
    ++status_.operator_coalesced;
    return;
  }
  ++status_.operator_overflow;
  ++overflow_pending_;
}

int64_t Fsm::StaleLimitUs() const {
  return options_.plant_clock ? options_.sync_wall_limit_us : options_.stale_limit_us;
}

bool Fsm::TickStuck(int64_t wall_us) const {
  return have_tick_ && wall_us - tick_change_wall_us_ > StaleLimitUs();
}

bool Fsm::HaveFreshState(int64_t wall_us) const {
  return have_state_ && !nonfinite_pending_ && !plant_gap_pending_ && !TickStuck(wall_us) &&
         wall_us - last_rx_wall_us_ <= StaleLimitUs();
}

State* Fsm::StateFor(FsmState s) {
  switch (s) {
    case FsmState::kPassive: return &passive_;
    case FsmState::kStand: return &stand_;
    case FsmState::kPolicy: return &policy_state_;
    case FsmState::kFast: return &fast_state_;
    case FsmState::kDamp: return &damp_;
  }
  return &damp_;
}

const common::CommandRanges& Fsm::ActiveRange() const {
  return (state() == FsmState::kFast && !fast_state_.exiting()) ? params_.fast : params_.normal;
}

double Fsm::StandAlpha(int64_t control_us) const {
  return stand_.Alpha(control_us, params_.stand_duration_s);
}

void Fsm::Refuse(Event e, RefuseReason reason) {
  status_.last_refused_state = static_cast<int8_t>(RequestedState(e));
  status_.last_refused_from = static_cast<int8_t>(state());
  status_.last_refused_reason = reason;
  ++status_.refused_requests;
  if (log_) {
    log_(std::string("refused ") + EventName(e) + " in " + StateName(state()) +
         (reason == RefuseReason::kNoState ? " (no fresh low state)" : " (not allowed)"));
  }
}

void Fsm::Fire(Event e, ControlContext& ctx) {
  const Transition& t = LookupTransition(state(), e);
  if (t.outcome == Outcome::kRefused) {
    Refuse(e, RefuseReason::kNotAllowed);
    return;
  }
  if (t.guard == Guard::kFreshState && !HaveFreshState(wall_now_us_)) {
    Refuse(e, RefuseReason::kNoState);
    return;
  }
  switch (t.outcome) {
    case Outcome::kNoChange:
    case Outcome::kRefused:
      return;
    case Outcome::kStartFastExit:
      if (!fast_state_.exiting() && log_) log_("FAST: exit ramp started");
      fast_state_.StartExit();
      return;
    case Outcome::kCancelFastExit:
      if (fast_state_.exiting() && log_) log_("FAST: exit ramp cancelled");
      fast_state_.CancelExit();
      return;
    case Outcome::kTransition: {
      const FsmState from = state();
      current_->OnExit(ctx);
      if (from == FsmState::kDamp) status_.fault_bits = 0;
      current_ = StateFor(t.to);
      current_->OnEnter(ctx, from);
      if (IsPolicyState(t.to) && !IsPolicyState(from)) last_upright_us_ = ctx.now_us;
      if (log_) log_(std::string(StateName(from)) + " -> " + StateName(t.to) + " (" + EventName(e) + ")");
      return;
    }
  }
}

void Fsm::RaiseFault(int32_t bits, ControlContext& ctx) {
  status_.fault_bits |= bits;
  Fire(Event::kFault, ctx);
}

void Fsm::ApplyInput(const OperatorInput& in, ControlContext& ctx) {
  if (in.estop) {
    status_.fault_bits |= kFaultEstop;
    Fire(Event::kEstop, ctx);
  }
  // An e-stop's own request fields are empty; a set point merged into it still applies.
  switch (in.request) {
    case StateRequest::kNone: break;
    case StateRequest::kPassive: Fire(Event::kRequestPassive, ctx); break;
    case StateRequest::kStand: Fire(Event::kRequestStand, ctx); break;
    case StateRequest::kPolicy: Fire(Event::kRequestPolicy, ctx); break;
  }
  switch (in.fast) {
    case FastRequest::kNoChange: break;
    case FastRequest::kEnter: Fire(Event::kRequestFastEnter, ctx); break;
    case FastRequest::kLeave: Fire(Event::kRequestFastLeave, ctx); break;
    case FastRequest::kToggle:
      Fire(state() == FsmState::kFast && !fast_state_.exiting() ? Event::kRequestFastLeave
                                                                 : Event::kRequestFastEnter,
           ctx);
      break;
  }
  switch (in.velocity_update) {
    case VelocityUpdate::kNone: break;
    case VelocityUpdate::kSet: shaper_.SetTarget(in.velocity); break;
    case VelocityUpdate::kAdd: shaper_.AddTarget(in.velocity, ActiveRange()); break;
    case VelocityUpdate::kZero: shaper_.ZeroTarget(); break;
  }
}

bool Fsm::Tick(int64_t control_us, int64_t wall_us, JointCommand* cmd) {
  try {
    return RunTick(control_us, wall_us, cmd);
  } catch (const std::exception& e) {
    return DampAfterException(e.what(), wall_us, cmd);
  } catch (...) {
    return DampAfterException("unknown exception", wall_us, cmd);
  }
}

bool Fsm::DampAfterException(const char* what, int64_t wall_us, JointCommand* cmd) {
  status_.fault_bits |= kFaultPolicyError;
  queue_len_ = 0;
  estop_pending_ = false;
  overflow_pending_ = 0;
  if (current_ != &damp_) {
    shaper_.Reset();
    current_ = &damp_;
  }
  bool publish = false;
  if (have_state_) {
    MotorArray q{};
    std::copy(robot_.q, robot_.q + kNumJoints, q.begin());
    DampingCommand(params_, q, cmd);
    publish = true;
  }
  UpdateStatus(wall_us);
  try {
    if (log_) log_(std::string("exception in the tick (") + what + "): DAMP");
  } catch (...) {
  }
  return publish;
}

bool Fsm::RunTick(int64_t control_us, int64_t wall_us, JointCommand* cmd) {
  const double max_dt_s = 2.0 * static_cast<double>(period_us_) * 1e-6;
  const double dt_s =
      ticked_ ? std::clamp(static_cast<double>(control_us - last_control_us_) * 1e-6, 0.0, max_dt_s)
              : 0.0;
  ticked_ = true;
  last_control_us_ = control_us;
  wall_now_us_ = wall_us;
  ++status_.tick;

  ControlContext ctx;
  ctx.params = &params_;
  ctx.policy = policy_.get();
  ctx.shaper = &shaper_;
  ctx.now_us = control_us;
  ctx.dt_s = dt_s;
  ctx.robot = &robot_;

  // Operator inputs first: the faults and the e-stop below have the last word in this tick.
  const int queued = queue_len_;
  queue_len_ = 0;
  for (int i = 0; i < queued; ++i) ApplyInput(queue_[i], ctx);

  int32_t faults = 0;
  if (have_state_ && wall_us - last_rx_wall_us_ > StaleLimitUs()) {
    // Finite states still arrive, but none with a new seq: a frozen source.
    faults |= wall_us - last_any_rx_wall_us_ <= StaleLimitUs() ? kFaultFrozenState : kFaultStaleState;
  } else if (have_state_ && TickStuck(wall_us)) {
    faults |= kFaultFrozenState;  // new seqs, but the source's own clock stands still
  }
  if (plant_gap_pending_) {
    faults |= kFaultStaleState;
    plant_gap_pending_ = false;
  }
  if (nonfinite_pending_) {
    faults |= kFaultNanState;
    nonfinite_pending_ = false;
  }
  if (overflow_pending_) {
    faults |= kFaultOperatorOverflow;
    if (log_) {
      log_("operator queue full (" + std::to_string(kQueueSize) + " inputs): " +
           std::to_string(overflow_pending_) + " input(s) refused this tick, " +
           std::to_string(status_.operator_overflow) + " in all");
    }
    overflow_pending_ = 0;
  }
  if (status_.backward_low_states > backward_logged_) {
    if (log_) {
      log_(std::to_string(status_.backward_low_states - backward_logged_) +
           " low state(s) with a seq below the held " + std::to_string(last_seq_) + " dropped");
    }
    backward_logged_ = status_.backward_low_states;
  }
  if (options_.upright_timeout_s && have_state_ && IsPolicyState(state())) {
    float g_b[3];
    common::ProjectedGravity(robot_.imu_quat_wxyz, g_b);
    if (g_b[2] <= options_.upright_gz) {
      last_upright_us_ = control_us;
    } else if (static_cast<double>(control_us - last_upright_us_) * 1e-6 > *options_.upright_timeout_s) {
      faults |= kFaultNotUpright;
    }
  }
  if (faults) {
    if ((faults & ~status_.fault_bits) && log_) LogFault(faults & ~status_.fault_bits, wall_us);
    RaiseFault(faults, ctx);
  }
  if (estop_pending_) {
    estop_pending_ = false;
    status_.fault_bits |= kFaultEstop;
    Fire(Event::kEstop, ctx);
  }

  bool publish = false;
  if (have_state_) {
    current_->Run(ctx, cmd);
    if (ctx.fault_bits) {
      const int32_t bits = ctx.fault_bits;
      ctx.fault_bits = 0;
      RaiseFault(bits, ctx);
      current_->Run(ctx, cmd);
    } else if (ctx.fast_ramp_done) {
      Fire(Event::kFastRampDone, ctx);
    }
    if (!IsFinite(*cmd)) {
      RaiseFault(kFaultNanAction, ctx);
      MotorArray q{};
      std::copy(robot_.q, robot_.q + kNumJoints, q.begin());
      DampingCommand(params_, q, cmd);
    }
    for (int m = 0; m < kNumJoints; ++m) {
      cmd->q_des[m] = std::clamp(cmd->q_des[m], params_.pos_lower[m], params_.pos_upper[m]);
    }
    publish = true;
  }
  UpdateStatus(wall_us);
  return publish;
}

void Fsm::LogFault(int32_t bits, int64_t wall_us) {
  std::string why = "fault " + FaultNames(bits);
  if (bits & (kFaultStaleState | kFaultFrozenState)) {
    why += ": newest low state seq " + std::to_string(last_seq_) + " received " +
           std::to_string((wall_us - last_rx_wall_us_) / 1000) + " ms ago (wall clock)";
    if (plant_gap_us_ > options_.stale_limit_us) {
      why += ", plant-time gap " + std::to_string(plant_gap_us_ / 1000) + " ms";
      plant_gap_us_ = 0;
    }
    if (bits & kFaultFrozenState) why += ", " + std::to_string(status_.repeated_low_states) + " repeats in all";
    if (have_tick_ && TickStuck(wall_us)) {
      why += ", tick " + std::to_string(last_tick_) + " unchanged for " +
             std::to_string((wall_us - tick_change_wall_us_) / 1000) + " ms";
    }
  }
  log_(why);
}

void Fsm::UpdateStatus(int64_t wall_us) {
  status_.state = state();
  status_.fast_mode = state() == FsmState::kFast;
  status_.fast_exit_ramp = status_.fast_mode && fast_state_.exiting();
  status_.last_low_state_seq = have_state_ ? last_seq_ : -1;
  status_.low_state_age_us = have_state_ ? wall_us - last_rx_wall_us_ : -1;
  status_.cmd = shaper_.command();
}

}  // namespace g1::fsm
