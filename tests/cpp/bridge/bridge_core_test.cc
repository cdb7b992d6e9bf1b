// g1_bridge's core on a driven clock: the motor order against Unitree's, the mapping both ways
// (slots, quaternion order, tick), CRC checks, nothing before the first state, the 50 ms rule
// and damping, --echo-tick.
#include <cctype>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include "bridge_core.h"

namespace g1::bridge {
namespace {

constexpr int64_t kT0 = 1000000000;  // us
using Send = BridgeCore::StateSend;

// unitree_sdk2 example/g1/low_level/g1_ankle_swing_example.cpp, enum G1JointIndex, 0..28.
const char* const kSdkJointIndex[29] = {
    "LeftHipPitch", "LeftHipRoll", "LeftHipYaw", "LeftKnee", "LeftAnklePitch", "LeftAnkleRoll",
    "RightHipPitch", "RightHipRoll", "RightHipYaw", "RightKnee", "RightAnklePitch", "RightAnkleRoll",
    "WaistYaw", "WaistRoll", "WaistPitch",
    "LeftShoulderPitch", "LeftShoulderRoll", "LeftShoulderYaw", "LeftElbow", "LeftWristRoll",
    "LeftWristPitch", "LeftWristYaw",
    "RightShoulderPitch", "RightShoulderRoll", "RightShoulderYaw", "RightElbow", "RightWristRoll",
    "RightWristPitch", "RightWristYaw"};

std::string SnakeJoint(const std::string& camel) {
  std::string out;
  for (char c : camel) {
    if (std::isupper(static_cast<unsigned char>(c)) && !out.empty()) out += '_';
    out += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  }
  return out + "_joint";
}

LowState ValidState(uint32_t tick, uint8_t mode_machine = 5) {
  LowState s;
  std::memset(&s, 0, sizeof(s));
  s.tick = tick;
  s.mode_machine = mode_machine;
  s.imu_state.quaternion[0] = 1.0f;
  s.crc = LowStateCrc(s);
  return s;
}

g1lcm::low_cmd_t Command(int64_t utime_us, int64_t seq, float kp = 40.0f) {
  g1lcm::low_cmd_t c{};
  c.utime = utime_us;
  c.seq = seq;
  for (int i = 0; i < kNumMotors; ++i) {
    c.q_des[i] = 0.01f * i;
    c.dq_des[i] = -0.02f * i;
    c.kp[i] = kp + i;
    c.kd[i] = 1.0f + 0.1f * i;
    c.tau_ff[i] = 0.5f * i;
  }
  return c;
}

BridgeOptions Options(bool echo = false) {
  BridgeOptions o;
  for (int i = 0; i < kNumMotors; ++i) o.default_damping_kd[i] = 2.0f + i;
  o.echo_tick = echo;
  return o;
}

TEST(BridgeCore, MotorTableIsUnitreesJointIndexOrder) {
  for (int i = 0; i < kNumMotors; ++i) {
    EXPECT_EQ(std::string(common::kMotorJointNames[i]), SnakeJoint(kSdkJointIndex[i])) << "slot " << i;
  }
}

TEST(BridgeCore, StateMapsSlotsImuWxyzAndTick) {
  LowState s = ValidState(0);
  for (int i = 0; i < kNumSlots; ++i) {
    s.motor_state[i].q = i < kNumMotors ? 0.5f + i : 99.0f;
    s.motor_state[i].dq = -1.0f * i;
    s.motor_state[i].tau_est = 2.0f * i;
  }
  const float quat[4] = {0.9f, 0.1f, -0.2f, 0.3f};  // w x y z on the robot
  std::memcpy(s.imu_state.quaternion, quat, sizeof(quat));
  s.imu_state.gyroscope[0] = 0.4f;
  s.imu_state.gyroscope[2] = -0.6f;
  s.imu_state.accelerometer[2] = 9.81f;
  s.tick = 4242;
  s.crc = LowStateCrc(s);
  BridgeCore core(Options());
  g1lcm::low_state_t m{};
  ASSERT_TRUE(core.OnLowState(s, &m));
  for (int i = 0; i < kNumMotors; ++i) {
    EXPECT_EQ(m.q[i], 0.5f + i);
    EXPECT_EQ(m.dq[i], -1.0f * i);
    EXPECT_EQ(m.tau_est[i], 2.0f * i);
  }
  for (int k = 0; k < 4; ++k) EXPECT_EQ(m.imu_quat_wxyz[k], quat[k]);
  EXPECT_EQ(m.imu_gyro_b[0], 0.4f);
  EXPECT_EQ(m.imu_gyro_b[2], -0.6f);
  EXPECT_EQ(m.imu_acc_b[2], 9.81f);
  EXPECT_EQ(m.tick, 4242);
  EXPECT_EQ(m.utime, 4242000);
  EXPECT_EQ(m.seq, 1);
  EXPECT_EQ(core.counters().mode_machine, 5);
}

TEST(BridgeCore, CommandMapsSlotsDisablesTheRestAndCarriesModeMachine) {
  BridgeCore core(Options());
  g1lcm::low_state_t m{};
  ASSERT_TRUE(core.OnLowState(ValidState(10, 17), &m));
  LowCmd out;
  const g1lcm::low_cmd_t c = Command(kT0, 1);
  ASSERT_TRUE(core.OnLowCmd(c, kT0 + 1000, &out));
  EXPECT_EQ(out.mode_pr, 0);
  EXPECT_EQ(out.mode_machine, 17);
  for (int i = 0; i < kNumMotors; ++i) {
    EXPECT_EQ(out.motor_cmd[i].mode, 1);
    EXPECT_EQ(out.motor_cmd[i].q, c.q_des[i]);
    EXPECT_EQ(out.motor_cmd[i].dq, c.dq_des[i]);
    EXPECT_EQ(out.motor_cmd[i].kp, c.kp[i]);
    EXPECT_EQ(out.motor_cmd[i].kd, c.kd[i]);
    EXPECT_EQ(out.motor_cmd[i].tau, c.tau_ff[i]);
  }
  for (int i = kNumMotors; i < kNumSlots; ++i) {
    EXPECT_EQ(out.motor_cmd[i].mode, 0);
    EXPECT_EQ(out.motor_cmd[i].kp, 0.0f);
    EXPECT_EQ(out.motor_cmd[i].kd, 0.0f);
    EXPECT_EQ(out.motor_cmd[i].tau, 0.0f);
  }
  for (uint32_t r : out.reserve) EXPECT_EQ(r, 0u);
  EXPECT_EQ(out.crc, LowCmdCrc(out));
  EXPECT_EQ(core.counters().cmds_out, 1);
}

TEST(BridgeCore, StateWithBadCrcIsDroppedAndCounted) {
  BridgeCore core(Options());
  LowState s = ValidState(3);
  s.crc ^= 1u;
  g1lcm::low_state_t m{};
  EXPECT_FALSE(core.OnLowState(s, &m));
  EXPECT_EQ(core.counters().states_crc_bad, 1);
  EXPECT_EQ(core.counters().states_out, 0);
  EXPECT_FALSE(core.have_state());
  LowCmd out;
  EXPECT_EQ(core.OnStateSend(kT0, &out), Send::kNone);  // still nothing before the first valid state
}

TEST(BridgeCore, NothingIsSentBeforeTheFirstValidState) {
  BridgeCore core(Options());
  LowCmd out;
  EXPECT_FALSE(core.OnLowCmd(Command(kT0, 1), kT0, &out));
  EXPECT_EQ(core.OnStateSend(kT0, &out), Send::kNone);
  EXPECT_EQ(core.counters().cmds_before_state, 1);
  g1lcm::low_state_t m{};
  ASSERT_TRUE(core.OnLowState(ValidState(1), &m));
  EXPECT_EQ(core.OnStateSend(kT0, &out), Send::kDamping);  // a state but no command yet
}

TEST(BridgeCore, CommandOlderThan50msIsNeverForwardedDampingInstead) {
  BridgeCore core(Options());
  g1lcm::low_state_t m{};
  ASSERT_TRUE(core.OnLowState(ValidState(1), &m));
  LowCmd out;
  EXPECT_FALSE(core.OnLowCmd(Command(kT0, 1), kT0 + 50001, &out));
  EXPECT_EQ(core.counters().cmds_stale, 1);
  EXPECT_FALSE(core.OnLowCmd(Command(kT0 + 60000, 2), kT0, &out));  // from the future: another clock
  EXPECT_EQ(core.counters().cmds_stale, 2);
  ASSERT_TRUE(core.OnLowCmd(Command(kT0, 3), kT0 + 50000, &out));  // exactly 50 ms: forwarded
  const LowCmd forwarded = out;
  // Re-sent with each state until 50 ms after its utime, then damping with the default kd.
  ASSERT_EQ(core.OnStateSend(kT0 + 50000, &out), Send::kResend);
  EXPECT_EQ(std::memcmp(&out, &forwarded, sizeof(out)), 0);
  ASSERT_EQ(core.OnStateSend(kT0 + 50001, &out), Send::kDamping);
  for (int i = 0; i < kNumMotors; ++i) {
    EXPECT_EQ(out.motor_cmd[i].mode, 1);
    EXPECT_EQ(out.motor_cmd[i].kp, 0.0f);
    EXPECT_EQ(out.motor_cmd[i].kd, 2.0f + i);
    EXPECT_EQ(out.motor_cmd[i].q, 0.0f);
    EXPECT_EQ(out.motor_cmd[i].tau, 0.0f);
  }
  EXPECT_EQ(out.motor_cmd[kNumMotors].mode, 0);
  EXPECT_EQ(out.crc, LowCmdCrc(out));
}

TEST(BridgeCore, DampingUsesTheKdOfTheLastDampingCommand) {
  BridgeCore core(Options());
  g1lcm::low_state_t m{};
  ASSERT_TRUE(core.OnLowState(ValidState(1), &m));
  LowCmd out;
  g1lcm::low_cmd_t damp = Command(kT0, 1, 0.0f);
  for (int i = 0; i < kNumMotors; ++i) {
    damp.kp[i] = 0.0f;
    damp.kd[i] = 7.0f;
  }
  ASSERT_TRUE(core.OnLowCmd(damp, kT0, &out));
  ASSERT_TRUE(core.OnLowCmd(Command(kT0 + 20000, 2), kT0 + 20000, &out));  // a stiff one after it
  ASSERT_EQ(core.OnStateSend(kT0 + 80000, &out), Send::kDamping);
  for (int i = 0; i < kNumMotors; ++i) EXPECT_EQ(out.motor_cmd[i].kd, 7.0f);
}

TEST(BridgeCore, NonFiniteCommandSendsDampingNotTheCommand) {
  BridgeCore core(Options());
  g1lcm::low_state_t m{};
  ASSERT_TRUE(core.OnLowState(ValidState(1), &m));
  g1lcm::low_cmd_t c = Command(kT0, 1);
  c.q_des[4] = std::numeric_limits<float>::quiet_NaN();
  LowCmd out;
  ASSERT_TRUE(core.OnLowCmd(c, kT0, &out));
  for (int i = 0; i < kNumMotors; ++i) EXPECT_EQ(out.motor_cmd[i].kp, 0.0f);
  EXPECT_EQ(core.counters().cmds_nonfinite, 1);
  EXPECT_EQ(core.counters().cmds_out, 0);
  EXPECT_EQ(core.OnStateSend(kT0 + 1, &out), Send::kDamping);  // and damping until a valid command
}

TEST(BridgeCore, RepeatedTickKeepsTheSeq) {
  BridgeCore core(Options());
  g1lcm::low_state_t m{};
  ASSERT_TRUE(core.OnLowState(ValidState(20), &m));
  EXPECT_EQ(m.seq, 1);
  ASSERT_TRUE(core.OnLowState(ValidState(20), &m));
  EXPECT_EQ(m.seq, 1);
  ASSERT_TRUE(core.OnLowState(ValidState(40), &m));
  EXPECT_EQ(m.seq, 2);
  EXPECT_EQ(core.counters().states_repeated, 1);
  EXPECT_EQ(core.counters().states_out, 3);
}

TEST(BridgeCore, EchoTickOnlyWhenAsked) {
  for (bool echo : {false, true}) {
    BridgeCore core(Options(echo));
    g1lcm::low_state_t m{};
    ASSERT_TRUE(core.OnLowState(ValidState(100), &m));
    ASSERT_TRUE(core.OnLowState(ValidState(120), &m));
    LowCmd out;
    ASSERT_TRUE(core.OnLowCmd(Command(kT0, 1), kT0, &out));  // answers the state of tick 100
    EXPECT_EQ(out.reserve[0], echo ? 100u : 0u);
    EXPECT_EQ(out.reserve[1], echo ? kEchoTickMarker : 0u);
    EXPECT_EQ(out.crc, LowCmdCrc(out));
  }
}

}  // namespace
}  // namespace g1::bridge

namespace g1::bridge {
namespace {

TEST(BridgeCore, ResentCommandCarriesTheLatestModeMachine) {
  BridgeCore core(Options());
  g1lcm::low_state_t m{};
  ASSERT_TRUE(core.OnLowState(ValidState(1, 5), &m));
  LowCmd out;
  ASSERT_TRUE(core.OnLowCmd(Command(kT0, 1), kT0, &out));
  ASSERT_TRUE(core.OnLowState(ValidState(2, 9), &m));
  ASSERT_EQ(core.OnStateSend(kT0 + 2000, &out), Send::kResend);
  EXPECT_EQ(out.mode_machine, 9);
  EXPECT_EQ(out.crc, LowCmdCrc(out));
  EXPECT_EQ(core.counters().cmds_resent, 1);
}

TEST(BridgeCore, HottestMotorIsTheHighestOfBothReadingsOverTheG1sMotors) {
  LowState s = ValidState(1);
  EXPECT_EQ(HottestMotor(s), std::make_pair(0, 0));  // all equal: slot 0
  s.motor_state[3].temperature[0] = 50;
  s.motor_state[3].temperature[1] = 20;
  s.motor_state[16].temperature[0] = 41;  // left shoulder roll: its second reading is the highest
  s.motor_state[16].temperature[1] = 55;
  s.motor_state[kNumMotors].temperature[0] = 90;  // slot 29: not a G1 motor, never counted
  EXPECT_EQ(HottestMotor(s), std::make_pair(16, 55));
  EXPECT_STREQ(common::kMotorJointNames[16], "left_shoulder_roll_joint");
}

}  // namespace
}  // namespace g1::bridge
