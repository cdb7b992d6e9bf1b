#include "dds_plant.h"

#include <cmath>
#include <cstring>

#include "bridge_core.h"

namespace g1::sim {

void FillLowState(const Sample& m, uint32_t tick, uint8_t mode_machine, bool motors_limp,
                  const uint8_t (&remote)[bridge::kRemoteBytes], bridge::LowState* out) {
  std::memset(out, 0, sizeof(*out));
  out->mode_pr = bridge::kModePrPitchRoll;
  out->mode_machine = mode_machine;
  out->tick = tick;
  bridge::ImuState& imu = out->imu_state;
  for (int k = 0; k < 4; ++k) imu.quaternion[k] = static_cast<float>(m.imu_quat_wxyz[k]);
  for (int k = 0; k < 3; ++k) {
    imu.gyroscope[k] = static_cast<float>(m.imu_gyro_b[k]);
    imu.accelerometer[k] = static_cast<float>(m.imu_acc_b[k]);
  }
  const double w = m.imu_quat_wxyz[0], x = m.imu_quat_wxyz[1], y = m.imu_quat_wxyz[2], z = m.imu_quat_wxyz[3];
  imu.rpy[0] = static_cast<float>(std::atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y)));
  imu.rpy[1] = static_cast<float>(std::asin(std::fmax(-1.0, std::fmin(1.0, 2.0 * (w * y - z * x)))));
  imu.rpy[2] = static_cast<float>(std::atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)));
  for (int i = 0; i < kNumMotors; ++i) {
    bridge::MotorState& s = out->motor_state[i];
    s.mode = motors_limp ? 0 : bridge::kMotorEnabled;
    s.q = static_cast<float>(m.q[i]);
    s.dq = static_cast<float>(m.dq[i]);
    s.tau_est = static_cast<float>(m.tau[i]);
  }
  std::memcpy(out->wireless_remote, remote, bridge::kRemoteBytes);
  out->crc = bridge::LowStateCrc(*out);
}

CmdCheck CheckLowCmd(const bridge::LowCmd& c, uint8_t mode_machine, DdsCommand* out) {
  if (c.crc != bridge::LowCmdCrc(c)) return CmdCheck::kBadCrc;
  if (c.mode_machine != mode_machine) return CmdCheck::kBadModeMachine;
  if (c.mode_pr != bridge::kModePrPitchRoll) return CmdCheck::kBadModePr;
  *out = DdsCommand{};
  for (int i = 0; i < kNumMotors; ++i) {
    const bridge::MotorCmd& s = c.motor_cmd[i];
    if (s.mode == 0) continue;  // disabled: free
    out->cmd.q_des[i] = s.q;
    out->cmd.dq_des[i] = s.dq;
    out->cmd.kp[i] = s.kp;
    out->cmd.kd[i] = s.kd;
    out->cmd.tau_ff[i] = s.tau;
  }
  out->echo = c.reserve[1] == bridge::kEchoTickMarker;
  out->echo_tick = c.reserve[0];
  return CmdCheck::kOk;
}

}  // namespace g1::sim
