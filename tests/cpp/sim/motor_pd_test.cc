#include "motor_pd.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

namespace g1::sim {
namespace {

TEST(MotorPd, TorqueEqualsFormulaAtRandomStatesClampIncluded) {
  std::mt19937_64 gen(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int clamped_hi = 0, clamped_lo = 0, inside = 0;
  for (int trial = 0; trial < 1000; ++trial) {
    MotorCommand c;
    double q[kNumMotors], dq[kNumMotors], lo[kNumMotors], hi[kNumMotors], tau[kNumMotors];
    for (int i = 0; i < kNumMotors; ++i) {
      c.q_des[i] = 2 * u(gen);
      c.dq_des[i] = 5 * u(gen);
      c.kp[i] = 100 * (u(gen) + 1);
      c.kd[i] = 5 * (u(gen) + 1);
      c.tau_ff[i] = 10 * u(gen);
      q[i] = 2 * u(gen);
      dq[i] = 5 * u(gen);
      hi[i] = 20 + 80 * (u(gen) + 1);
      lo[i] = -hi[i];
    }
    ComputeMotorTorque(c, q, dq, lo, hi, tau);
    for (int i = 0; i < kNumMotors; ++i) {
      const double raw = c.tau_ff[i] + c.kp[i] * (c.q_des[i] - q[i]) + c.kd[i] * (c.dq_des[i] - dq[i]);
      const double want = raw > hi[i] ? hi[i] : raw < lo[i] ? lo[i] : raw;
      ASSERT_DOUBLE_EQ(tau[i], want) << "trial " << trial << " motor " << i;
      clamped_hi += raw > hi[i];
      clamped_lo += raw < lo[i];
      inside += raw >= lo[i] && raw <= hi[i];
    }
  }
  EXPECT_GT(clamped_hi, 100);
  EXPECT_GT(clamped_lo, 100);
  EXPECT_GT(inside, 100);
}

TEST(MotorPd, HandDerivedTorque) {
  MotorCommand c;
  c.q_des[0] = 0.5;
  c.kp[0] = 40.0;
  c.dq_des[0] = 1.0;
  c.kd[0] = 2.0;
  c.tau_ff[0] = -3.0;
  double q[kNumMotors] = {0.25}, dq[kNumMotors] = {-1.0};
  double lo[kNumMotors], hi[kNumMotors], tau[kNumMotors];
  for (int i = 0; i < kNumMotors; ++i) lo[i] = -88.0, hi[i] = 88.0;
  ComputeMotorTorque(c, q, dq, lo, hi, tau);
  EXPECT_DOUBLE_EQ(tau[0], -3.0 + 40.0 * 0.25 + 2.0 * 2.0);  // 11 N m
  EXPECT_DOUBLE_EQ(tau[1], 0.0);
  hi[0] = 5.0;
  ComputeMotorTorque(c, q, dq, lo, hi, tau);
  EXPECT_DOUBLE_EQ(tau[0], 5.0);
}

TEST(MotorPd, IsFiniteRejectsNanAndInfInEveryField) {
  MotorCommand ok;
  EXPECT_TRUE(IsFinite(ok));
  for (int field = 0; field < 5; ++field) {
    for (double bad : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
      MotorCommand c;
      std::array<double, kNumMotors>* f[5] = {&c.q_des, &c.dq_des, &c.kp, &c.kd, &c.tau_ff};
      (*f[field])[17] = bad;
      EXPECT_FALSE(IsFinite(c)) << "field " << field;
    }
  }
}

}  // namespace
}  // namespace g1::sim
