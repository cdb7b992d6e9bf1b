#include "bridge_core.h"

#include <cmath>
#include <algorithm>
#include <cstring>
#include <limits>

namespace g1::bridge {
namespace {

template <typename T, size_t N>
bool Finite(const T (&a)[N]) {
  for (size_t i = 0; i < N; ++i) {
    if (!std::isfinite(a[i])) return false;
  }
  return true;
}

void DisableUnusedSlots(LowCmd* out) {
  for (int i = kNumMotors; i < kNumSlots; ++i) out->motor_cmd[i] = MotorCmd{};
}

}  // namespace

void ToLcmState(const LowState& s, int64_t seq, g1lcm::low_state_t* out) {
  out->utime = static_cast<int64_t>(s.tick) * 1000;
  out->seq = seq;
  for (int i = 0; i < kNumMotors; ++i) {
    out->q[i] = s.motor_state[i].q;
    out->dq[i] = s.motor_state[i].dq;
    out->tau_est[i] = s.motor_state[i].tau_est;
  }
  for (int k = 0; k < 4; ++k) out->imu_quat_wxyz[k] = s.imu_state.quaternion[k];  // w x y z
  for (int k = 0; k < 3; ++k) {
    out->imu_gyro_b[k] = s.imu_state.gyroscope[k];
    out->imu_acc_b[k] = s.imu_state.accelerometer[k];
  }
  out->tick = s.tick;
}

void ToDdsCmd(const g1lcm::low_cmd_t& c, uint8_t mode_machine, LowCmd* out) {
  std::memset(out, 0, sizeof(*out));
  out->mode_pr = kModePrPitchRoll;
  out->mode_machine = mode_machine;
  for (int i = 0; i < kNumMotors; ++i) {
    MotorCmd& m = out->motor_cmd[i];
    m.mode = kMotorEnabled;
    m.q = c.q_des[i];
    m.dq = c.dq_des[i];
    m.tau = c.tau_ff[i];
    m.kp = c.kp[i];
    m.kd = c.kd[i];
  }
  DisableUnusedSlots(out);
  out->crc = LowCmdCrc(*out);
}

void DampingCmd(const std::array<float, kNumMotors>& kd, uint8_t mode_machine, LowCmd* out) {
  std::memset(out, 0, sizeof(*out));
  out->mode_pr = kModePrPitchRoll;
  out->mode_machine = mode_machine;
  for (int i = 0; i < kNumMotors; ++i) {
    out->motor_cmd[i].mode = kMotorEnabled;
    out->motor_cmd[i].kd = kd[i];
  }
  DisableUnusedSlots(out);
  out->crc = LowCmdCrc(*out);
}

bool AllFinite(const g1lcm::low_cmd_t& c) {
  return Finite(c.q_des) && Finite(c.dq_des) && Finite(c.kp) && Finite(c.kd) && Finite(c.tau_ff);
}

std::pair<int, int> HottestMotor(const LowState& s) {
  std::pair<int, int> hottest{0, std::numeric_limits<int>::min()};
  for (int i = 0; i < kNumMotors; ++i) {
    const int t = std::max<int>(s.motor_state[i].temperature[0], s.motor_state[i].temperature[1]);
    if (t > hottest.second) hottest = {i, t};
  }
  return hottest;
}

BridgeCore::BridgeCore(const BridgeOptions& options)
    : options_(options), damping_kd_(options.default_damping_kd) {}

bool BridgeCore::OnLowState(const LowState& s, g1lcm::low_state_t* out) {
  ++counters_.states_in;
  if (s.crc != LowStateCrc(s)) {
    ++counters_.states_crc_bad;
    return false;
  }
  const bool repeat = have_state_ && s.tick == last_tick_;
  if (repeat) {
    ++counters_.states_repeated;
  } else {
    ++seq_;
  }
  have_state_ = true;
  last_tick_ = s.tick;
  mode_machine_ = s.mode_machine;
  counters_.mode_machine = s.mode_machine;
  counters_.last_tick = s.tick;
  ToLcmState(s, seq_, out);
  if (!repeat) {
    recent_[recent_count_ % kEchoRing] = {seq_, s.tick};
    ++recent_count_;
  }
  ++counters_.states_out;
  return true;
}

bool BridgeCore::OnLowCmd(const g1lcm::low_cmd_t& c, int64_t now_us, LowCmd* out) {
  ++counters_.cmds_in;
  if (!have_state_) {
    ++counters_.cmds_before_state;
    return false;
  }
  const int64_t age = now_us - c.utime;
  if (age > options_.stale_limit_us || age < -options_.stale_limit_us) {
    ++counters_.cmds_stale;
    return false;
  }
  if (!AllFinite(c)) {
    ++counters_.cmds_nonfinite;
    have_cmd_ = false;  // no fresh command: damping until the next valid one
    ++counters_.damping_out;
    DampingCmd(damping_kd_, mode_machine_, out);
    return true;
  }
  bool all_kp_zero = true;
  for (int i = 0; i < kNumMotors; ++i) all_kp_zero = all_kp_zero && c.kp[i] == 0.0f;
  if (all_kp_zero) {
    for (int i = 0; i < kNumMotors; ++i) damping_kd_[i] = c.kd[i];
  }
  ToDdsCmd(c, mode_machine_, out);
  if (options_.echo_tick) {
    for (int k = 0; k < std::min(recent_count_, kEchoRing); ++k) {
      if (recent_[k].first == c.seq) {
        out->reserve[0] = recent_[k].second;
        out->reserve[1] = kEchoTickMarker;
        out->crc = LowCmdCrc(*out);
        break;
      }
    }
  }
  have_cmd_ = true;
  last_cmd_utime_us_ = c.utime;
  last_cmd_ = *out;
  ++counters_.cmds_out;
  return true;
}

BridgeCore::StateSend BridgeCore::OnStateSend(int64_t now_us, LowCmd* out) {
  if (!have_state_) return StateSend::kNone;
  if (have_cmd_ && now_us - last_cmd_utime_us_ <= options_.stale_limit_us) {
    *out = last_cmd_;
    if (out->mode_machine != mode_machine_) {
      out->mode_machine = mode_machine_;
      out->crc = LowCmdCrc(*out);
    }
    ++counters_.cmds_resent;
    return StateSend::kResend;
  }
  ++counters_.damping_out;
  DampingCmd(damping_kd_, mode_machine_, out);
  return StateSend::kDamping;
}

}  // namespace g1::bridge
