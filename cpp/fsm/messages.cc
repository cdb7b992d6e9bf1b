#include "messages.h"

#include <algorithm>

namespace g1::fsm {

// LCM's decode returns the bytes it read or -1: a negative size would "match" an error.
bool DecodeLowState(const void* data, int size, LowState* out) {
  g1lcm::low_state_t msg{};
  if (size <= 0 || msg.decode(data, 0, size) != size) return false;
  out->utime = msg.utime;
  out->seq = msg.seq;
  out->tick = msg.tick;
  std::copy(msg.q, msg.q + kNumJoints, out->robot.q);
  std::copy(msg.dq, msg.dq + kNumJoints, out->robot.dq);
  std::copy(msg.imu_quat_wxyz, msg.imu_quat_wxyz + 4, out->robot.imu_quat_wxyz);
  std::copy(msg.imu_gyro_b, msg.imu_gyro_b + 3, out->robot.imu_gyro_b);
  out->other_fields_finite = AllFinite(msg.tau_est, kNumJoints) && AllFinite(msg.imu_acc_b, 3);
  return true;
}

bool DecodeOperator(const void* data, int size, OperatorInput* out) {
  g1lcm::operator_t msg{};
  if (size <= 0 || msg.decode(data, 0, size) != size) return false;
  return OperatorFromFields(msg.request_state, msg.fast_mode, msg.vx, msg.vy, msg.wz,
                            msg.estop != 0, out);
}

void FillLowCmd(const JointCommand& cmd, int64_t utime, int64_t seq, g1lcm::low_cmd_t* msg) {
  msg->utime = utime;
  msg->seq = seq;
  std::copy(cmd.q_des.begin(), cmd.q_des.end(), msg->q_des);
  std::copy(cmd.dq_des.begin(), cmd.dq_des.end(), msg->dq_des);
  std::copy(cmd.kp.begin(), cmd.kp.end(), msg->kp);
  std::copy(cmd.kd.begin(), cmd.kd.end(), msg->kd);
  std::copy(cmd.tau_ff.begin(), cmd.tau_ff.end(), msg->tau_ff);
}

void FillStatus(const FsmStatus& s, const TickTiming& t, const DropCounts& drops, bool sync,
                int64_t utime, g1lcm::fsm_status_t* msg) {
  msg->utime = utime;
  msg->seq = s.tick;
  msg->state = static_cast<int8_t>(s.state);
  msg->fast_mode = s.fast_mode;
  msg->fast_exit_ramp = s.fast_exit_ramp;
  msg->sync_mode = sync;
  msg->fault_bits = s.fault_bits;
  msg->last_low_state_seq = s.last_low_state_seq;
  msg->low_state_age_us = s.low_state_age_us;
  msg->last_refused_state = s.last_refused_state;
  msg->last_refused_from = s.last_refused_from;
  msg->last_refused_reason = static_cast<int8_t>(s.last_refused_reason);
  msg->refused_requests = s.refused_requests;
  msg->dropped_low_state = drops.low_state;
  msg->dropped_operator = drops.op;
  msg->dropped_messages = drops.low_state + drops.op;
  msg->nonfinite_low_states = s.nonfinite_low_states;
  msg->cmd_vx = s.cmd.vx;
  msg->cmd_vy = s.cmd.vy;
  msg->cmd_wz = s.cmd.wz;
  msg->period_us = t.period_us;
  msg->latency_us = t.latency_us;
  msg->jitter_us = t.jitter_us;
  msg->latency_max_us = t.latency_max_us;
  msg->jitter_max_us = t.jitter_max_us;
  msg->overruns = t.overruns;
  msg->operator_overflow = s.operator_overflow;
  msg->operator_coalesced = s.operator_coalesced;
  msg->repeated_low_states = s.repeated_low_states;
  msg->backward_low_states = s.backward_low_states;
}

}  // namespace g1::fsm
