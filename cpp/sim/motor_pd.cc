#include "motor_pd.h"

#include <algorithm>
#include <cmath>

namespace g1::sim {

void ComputeMotorTorque(const MotorCommand& cmd, const double* q, const double* dq,
                        const double* tau_min, const double* tau_max, double* tau) {
  for (int i = 0; i < kNumMotors; ++i) {
    const double raw =
        cmd.tau_ff[i] + cmd.kp[i] * (cmd.q_des[i] - q[i]) + cmd.kd[i] * (cmd.dq_des[i] - dq[i]);
    tau[i] = std::clamp(raw, tau_min[i], tau_max[i]);
  }
}

bool IsFinite(const MotorCommand& cmd) {
  for (int i = 0; i < kNumMotors; ++i) {
    if (!std::isfinite(cmd.q_des[i]) || !std::isfinite(cmd.dq_des[i]) ||
        !std::isfinite(cmd.kp[i]) || !std::isfinite(cmd.kd[i]) || !std::isfinite(cmd.tau_ff[i])) {
      return false;
    }
  }
  return true;
}

}  // namespace g1::sim
