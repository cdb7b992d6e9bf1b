// Motor PD of the G1 plant: what each joint's driver does every physics substep.
// Pure functions, no MuJoCo, no LCM. Units: rad, rad/s, N m, N m/rad, N m s/rad.
#pragma once

#include <array>

namespace g1::sim {

// Motor count = length of every joint array of the LCM messages (cpp/msgs/low_*_t.lcm).
inline constexpr int kNumMotors = 29;

// Five-field joint command in motor order (low_cmd_t without utime/seq).
struct MotorCommand {
  std::array<double, kNumMotors> q_des{};   // rad
  std::array<double, kNumMotors> dq_des{};  // rad/s
  std::array<double, kNumMotors> kp{};      // N m / rad
  std::array<double, kNumMotors> kd{};      // N m s / rad
  std::array<double, kNumMotors> tau_ff{};  // N m
};

// tau[i] = clamp(tau_ff + kp (q_des - q) + kd (dq_des - dq), tau_min[i], tau_max[i]).
// q, dq, tau_min, tau_max, tau: kNumMotors entries each, motor order. tau may not alias inputs.
void ComputeMotorTorque(const MotorCommand& cmd, const double* q, const double* dq,
                        const double* tau_min, const double* tau_max, double* tau);

// True when every field of every motor is a finite number (no NaN, no Inf).
bool IsFinite(const MotorCommand& cmd);

}  // namespace g1::sim
