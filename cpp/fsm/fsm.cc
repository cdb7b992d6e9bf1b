#include "fsm.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <string>

#include "quat.h"

namespace g1::fsm {

namespace {

bool IsPolicyState(FsmState s) { return s == FsmState::kPolicy || s == FsmState::kFast; }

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
  robot_ = s.robot;
  last_seq_ = s.seq;
  last_rx_wall_us_ = rx_wall_us;
  have_state_ = true;
}

void Fsm::OnOperator(const OperatorInput& input) {
  if (input.estop) estop_pending_ = true;
  if (queue_len_ >= kQueueSize) {
    ++status_.operator_overflow;
    return;
  }
  queue_[queue_len_++] = input;
}

bool Fsm::HaveFreshState(int64_t wall_us) const {
  return have_state_ && !nonfinite_pending_ && wall_us - last_rx_wall_us_ <= options_.stale_limit_us;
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
    return;
  }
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
  if (have_state_ && wall_us - last_rx_wall_us_ > options_.stale_limit_us) faults |= kFaultStaleState;
  if (nonfinite_pending_) {
    faults |= kFaultNanState;
    nonfinite_pending_ = false;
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
  if (faults) RaiseFault(faults, ctx);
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

void Fsm::UpdateStatus(int64_t wall_us) {
  status_.state = state();
  status_.fast_mode = state() == FsmState::kFast;
  status_.fast_exit_ramp = status_.fast_mode && fast_state_.exiting();
  status_.last_low_state_seq = have_state_ ? last_seq_ : -1;
  status_.low_state_age_us = have_state_ ? wall_us - last_rx_wall_us_ : -1;
  status_.cmd = shaper_.command();
}

}  // namespace g1::fsm
