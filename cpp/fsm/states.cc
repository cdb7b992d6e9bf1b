#include "states.h"

#include <algorithm>
#include <cmath>

namespace g1::fsm {

MotorParams::MotorParams(const common::Bundle& b) {
  for (int i = 0; i < kNumJoints; ++i) {
    const int m = b.motor_index[i];
    motor_index[i] = m;
    policy_kp[m] = static_cast<float>(b.joints.kp[i]);
    policy_kd[m] = static_cast<float>(b.joints.kd[i]);
    stand_kp[m] = static_cast<float>(b.stand.kp[i]);
    stand_kd[m] = static_cast<float>(b.stand.kd[i]);
    damping_kd[m] = static_cast<float>(b.damping.kd[i]);
    default_pos[m] = static_cast<float>(b.joints.default_pos[i]);
    pos_lower[m] = static_cast<float>(b.joints.pos_lower[i]);
    pos_upper[m] = static_cast<float>(b.joints.pos_upper[i]);
    action_scale[i] = static_cast<float>(b.joints.action_scale[i]);
    action_offset[i] = static_cast<float>(b.joints.action_offset[i]);
  }
  has_action_clip = b.action_clip.has_value();
  action_clip = has_action_clip ? static_cast<float>(*b.action_clip) : 0.0f;
  stand_duration_s = b.stand.duration_s;
  normal = b.commands.normal;
  fast = b.commands.fast;
}

void PolicyActionToCommand(const MotorParams& p, const float* actions, JointCommand* cmd) {
  for (int i = 0; i < kNumJoints; ++i) {
    float a = actions[i];
    if (p.has_action_clip) a = std::clamp(a, -p.action_clip, p.action_clip);
    const int m = p.motor_index[i];
    cmd->q_des[m] = std::clamp(p.action_offset[i] + p.action_scale[i] * a, p.pos_lower[m],
                               p.pos_upper[m]);
  }
  cmd->kp = p.policy_kp;
  cmd->kd = p.policy_kd;
  cmd->dq_des.fill(0.0f);
  cmd->tau_ff.fill(0.0f);
}

void DampingCommand(const MotorParams& p, const MotorArray& q_motor, JointCommand* cmd) {
  for (int m = 0; m < kNumJoints; ++m) {
    cmd->q_des[m] = std::clamp(q_motor[m], p.pos_lower[m], p.pos_upper[m]);
  }
  cmd->kp.fill(0.0f);
  cmd->kd = p.damping_kd;
  cmd->dq_des.fill(0.0f);
  cmd->tau_ff.fill(0.0f);
}

namespace {

MotorArray MeasuredQ(const ControlContext& ctx) {
  MotorArray q{};
  std::copy(ctx.robot->q, ctx.robot->q + kNumJoints, q.begin());
  return q;
}

}  // namespace

void DampingState::OnEnter(ControlContext& ctx, FsmState /*from*/) { ctx.shaper->Reset(); }

void DampingState::Run(ControlContext& ctx, JointCommand* cmd) {
  DampingCommand(*ctx.params, MeasuredQ(ctx), cmd);
}

void StandState::OnEnter(ControlContext& ctx, FsmState /*from*/) {
  ctx.shaper->Reset();
  q_start_ = MeasuredQ(ctx);
  t_enter_us_ = ctx.now_us;
}

double StandState::Alpha(int64_t now_us, double duration_s) const {
  if (duration_s <= 0.0) return 1.0;
  return std::clamp(static_cast<double>(now_us - t_enter_us_) * 1e-6 / duration_s, 0.0, 1.0);
}

void StandState::Run(ControlContext& ctx, JointCommand* cmd) {
  const MotorParams& p = *ctx.params;
  const float a = static_cast<float>(Alpha(ctx.now_us, p.stand_duration_s));
  for (int m = 0; m < kNumJoints; ++m) {
    const float q = a >= 1.0f ? p.default_pos[m] : (1.0f - a) * q_start_[m] + a * p.default_pos[m];
    cmd->q_des[m] = std::clamp(q, p.pos_lower[m], p.pos_upper[m]);
  }
  cmd->kp = p.stand_kp;
  cmd->kd = p.stand_kd;
  cmd->dq_des.fill(0.0f);
  cmd->tau_ff.fill(0.0f);
}

void PolicyState::OnEnter(ControlContext& ctx, FsmState from) {
  exiting_ = false;
  if (from != FsmState::kPolicy && from != FsmState::kFast) {
    ctx.policy->Reset();
    ctx.shaper->ResetCommand();
  }
}

void PolicyState::OnExit(ControlContext& /*ctx*/) { exiting_ = false; }

void PolicyState::Run(ControlContext& ctx, JointCommand* cmd) {
  const MotorParams& p = *ctx.params;
  const common::CommandRanges& range = (fast_ && !exiting_) ? p.fast : p.normal;
  const Velocity& v = ctx.shaper->Update(range, ctx.dt_s);
  const float cmd3[3] = {v.vx, v.vy, v.wz};
  try {
    ctx.policy->Step(*ctx.robot, cmd3, actions_.data());
  } catch (const std::exception&) {
    ctx.fault_bits |= kFaultPolicyError;
    return;
  }
  for (float a : actions_) {
    if (!std::isfinite(a)) {
      ctx.fault_bits |= kFaultNanAction;
      return;
    }
  }
  PolicyActionToCommand(p, actions_.data(), cmd);
  if (fast_ && exiting_ && InRanges(v, p.normal)) ctx.fast_ramp_done = true;
}

}  // namespace g1::fsm
