// Both ends of the DDS path without sockets: g1_sim --dds's LowState_ through g1_bridge's
// mapping gives the plant's sample back (slots, w x y z, tick), and g1_fsm's command through
// g1_bridge's LowCmd_ gives the plant's motor command back; the plant's robot-like checks.
#include <cmath>
#include <cstring>

#include <gtest/gtest.h>

#include "bridge_core.h"
#include "dds_plant.h"

namespace g1 {
namespace {

sim::Sample DistinctSample() {
  sim::Sample m;
  for (int i = 0; i < sim::kNumMotors; ++i) {
    m.q[i] = 0.125 * i - 1.0;
    m.dq[i] = -0.25 * i;
    m.tau[i] = 0.5 * i;
  }
  const double h = std::sqrt(0.5);
  m.imu_quat_wxyz = {h, 0.0, 0.0, h};  // 90 deg yaw
  m.imu_gyro_b = {0.1, -0.2, 0.3};
  m.imu_acc_b = {0.0, 0.5, 9.75};
  return m;
}

TEST(DdsPlant, PlantStateThroughTheBridgeComesBackUnchanged) {
  const sim::Sample m = DistinctSample();
  uint8_t remote[bridge::kRemoteBytes] = {};
  remote[3] = 0x02;  // B
  bridge::LowState s;
  sim::FillLowState(m, 1234, 5, false, remote, &s);
  EXPECT_EQ(s.crc, bridge::LowStateCrc(s));
  EXPECT_EQ(s.tick, 1234u);
  EXPECT_EQ(s.mode_machine, 5);
  EXPECT_EQ(s.wireless_remote[3], 0x02);
  EXPECT_NEAR(s.imu_state.rpy[2], M_PI / 2, 1e-6);
  EXPECT_NEAR(s.imu_state.rpy[0], 0.0, 1e-6);
  for (int i = sim::kNumMotors; i < bridge::kNumSlots; ++i) EXPECT_EQ(s.motor_state[i].q, 0.0f);
  bridge::BridgeCore core(bridge::BridgeOptions{});
  g1lcm::low_state_t out{};
  ASSERT_TRUE(core.OnLowState(s, &out));
  for (int i = 0; i < sim::kNumMotors; ++i) {
    EXPECT_EQ(out.q[i], static_cast<float>(m.q[i]));
    EXPECT_EQ(out.dq[i], static_cast<float>(m.dq[i]));
    EXPECT_EQ(out.tau_est[i], static_cast<float>(m.tau[i]));
  }
  for (int k = 0; k < 4; ++k) EXPECT_EQ(out.imu_quat_wxyz[k], static_cast<float>(m.imu_quat_wxyz[k]));
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(out.imu_gyro_b[k], static_cast<float>(m.imu_gyro_b[k]));
    EXPECT_EQ(out.imu_acc_b[k], static_cast<float>(m.imu_acc_b[k]));
  }
  EXPECT_EQ(out.tick, 1234);
  EXPECT_EQ(out.utime, 1234000);
}

g1lcm::low_cmd_t DistinctCommand() {
  g1lcm::low_cmd_t c{};
  for (int i = 0; i < sim::kNumMotors; ++i) {
    c.q_des[i] = 0.01f * i;
    c.dq_des[i] = 0.02f * i;
    c.kp[i] = 10.0f + i;
    c.kd[i] = 0.5f + i;
    c.tau_ff[i] = -0.1f * i;
  }
  return c;
}

TEST(DdsPlant, FsmCommandThroughTheBridgeReachesTheMotorsUnchanged) {
  const g1lcm::low_cmd_t c = DistinctCommand();
  bridge::LowCmd dds;
  bridge::ToDdsCmd(c, 5, &dds);
  sim::DdsCommand got;
  ASSERT_EQ(sim::CheckLowCmd(dds, 5, &got), sim::CmdCheck::kOk);
  for (int i = 0; i < sim::kNumMotors; ++i) {
    EXPECT_EQ(got.cmd.q_des[i], c.q_des[i]);
    EXPECT_EQ(got.cmd.dq_des[i], c.dq_des[i]);
    EXPECT_EQ(got.cmd.kp[i], c.kp[i]);
    EXPECT_EQ(got.cmd.kd[i], c.kd[i]);
    EXPECT_EQ(got.cmd.tau_ff[i], c.tau_ff[i]);
  }
  EXPECT_FALSE(got.echo);
}

TEST(DdsPlant, PlantDropsWhatTheRobotDrops) {
  bridge::LowCmd dds;
  bridge::ToDdsCmd(DistinctCommand(), 5, &dds);
  sim::DdsCommand got;
  bridge::LowCmd bad = dds;
  bad.crc ^= 0x80000000u;
  EXPECT_EQ(sim::CheckLowCmd(bad, 5, &got), sim::CmdCheck::kBadCrc);
  EXPECT_EQ(sim::CheckLowCmd(dds, 6, &got), sim::CmdCheck::kBadModeMachine);
  bad = dds;
  bad.mode_pr = 1;
  bad.crc = bridge::LowCmdCrc(bad);
  EXPECT_EQ(sim::CheckLowCmd(bad, 5, &got), sim::CmdCheck::kBadModePr);
}

TEST(DdsPlant, DisabledSlotIsFree) {
  bridge::LowCmd dds;
  bridge::ToDdsCmd(DistinctCommand(), 5, &dds);
  dds.motor_cmd[7].mode = 0;
  dds.crc = bridge::LowCmdCrc(dds);
  sim::DdsCommand got;
  ASSERT_EQ(sim::CheckLowCmd(dds, 5, &got), sim::CmdCheck::kOk);
  EXPECT_EQ(got.cmd.kp[7], 0.0);
  EXPECT_EQ(got.cmd.kd[7], 0.0);
  EXPECT_EQ(got.cmd.tau_ff[7], 0.0);
  EXPECT_EQ(got.cmd.kp[8], 18.0);
}

}  // namespace
}  // namespace g1
