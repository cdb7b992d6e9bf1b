// The wire format of the G1's DDS types: sizes and offsets of the idlc-generated structs equal
// the robot's packed layout (LowCmd_ 1004 bytes, LowState_ 2092), and the CRC equals the vectors
// of ../shared/robots/g1_29dof/LOWLEVEL_DDS.md and a catalogue CRC (docs/robot.md).
#include <cstddef>
#include <cstring>

#include <gtest/gtest.h>

#include "hg_wire.h"

namespace g1::bridge {
namespace {

TEST(HgWire, GeneratedTypesHaveTheRobotsSizes) {
  EXPECT_EQ(sizeof(MotorCmd), 28u);
  EXPECT_EQ(sizeof(LowCmd), 1004u);
  EXPECT_EQ(sizeof(ImuState), 56u);
  EXPECT_EQ(sizeof(MotorState), 56u);
  EXPECT_EQ(sizeof(LowState), 2092u);
  EXPECT_EQ(kLowCmdBytes, sizeof(LowCmd));
  EXPECT_EQ(kLowStateBytes, sizeof(LowState));
}

TEST(HgWire, GeneratedTypesHaveTheRobotsOffsets) {
  // Natural C alignment of the IDL field lists (hand-derived: octet, octet, 2 pad, ...).
  EXPECT_EQ(offsetof(LowCmd, mode_pr), 0u);
  EXPECT_EQ(offsetof(LowCmd, mode_machine), 1u);
  EXPECT_EQ(offsetof(LowCmd, motor_cmd), 4u);
  EXPECT_EQ(offsetof(LowCmd, reserve), 4u + 35u * 28u);
  EXPECT_EQ(offsetof(LowCmd, crc), 1000u);
  EXPECT_EQ(offsetof(MotorCmd, q), 4u);
  EXPECT_EQ(offsetof(MotorCmd, dq), 8u);
  EXPECT_EQ(offsetof(MotorCmd, tau), 12u);
  EXPECT_EQ(offsetof(MotorCmd, kp), 16u);
  EXPECT_EQ(offsetof(MotorCmd, kd), 20u);
  EXPECT_EQ(offsetof(MotorCmd, reserve), 24u);
  EXPECT_EQ(offsetof(LowState, mode_pr), 8u);
  EXPECT_EQ(offsetof(LowState, mode_machine), 9u);
  EXPECT_EQ(offsetof(LowState, tick), 12u);
  EXPECT_EQ(offsetof(LowState, imu_state), 16u);
  EXPECT_EQ(offsetof(ImuState, temperature), 52u);
  EXPECT_EQ(offsetof(LowState, motor_state), 72u);
  EXPECT_EQ(offsetof(MotorState, q), 4u);
  EXPECT_EQ(offsetof(MotorState, tau_est), 16u);
  EXPECT_EQ(offsetof(MotorState, temperature), 20u);
  EXPECT_EQ(offsetof(MotorState, vol), 24u);
  EXPECT_EQ(offsetof(MotorState, sensor), 28u);
  EXPECT_EQ(offsetof(MotorState, motorstate), 36u);
  EXPECT_EQ(offsetof(MotorState, reserve), 40u);
  EXPECT_EQ(offsetof(LowState, wireless_remote), 72u + 35u * 56u);
  EXPECT_EQ(offsetof(LowState, reserve), 2072u);
  EXPECT_EQ(offsetof(LowState, crc), 2088u);
}

TEST(HgWire, PackedImageIsTheZeroPaddedStruct) {
  LowCmd c;
  std::memset(&c, 0, sizeof(c));
  c.mode_machine = 7;
  for (int i = 0; i < kNumSlots; ++i) {
    c.motor_cmd[i].mode = static_cast<uint8_t>(i);
    c.motor_cmd[i].q = 0.25f * i;
    c.motor_cmd[i].kd = -1.5f;
    c.motor_cmd[i].reserve = 1000u + i;
  }
  c.reserve[3] = 0xABCDEF01u;
  c.crc = 0x12345678u;
  const auto img = PackLowCmd(c);
  EXPECT_EQ(std::memcmp(img.data(), &c, sizeof(c)), 0);

  LowState s;
  std::memset(&s, 0, sizeof(s));
  s.version[1] = 3;
  s.mode_machine = 5;
  s.tick = 123456;
  s.imu_state.quaternion[2] = 0.5f;
  s.imu_state.temperature = -4;
  for (int i = 0; i < kNumSlots; ++i) {
    s.motor_state[i].q = 0.1f * i;
    s.motor_state[i].temperature[1] = static_cast<int16_t>(i);
    s.motor_state[i].reserve[3] = 9u;
  }
  s.wireless_remote[39] = 0xEE;
  s.crc = 1;
  const auto simg = PackLowState(s);
  EXPECT_EQ(std::memcmp(simg.data(), &s, sizeof(s)), 0);
}

TEST(HgWire, PaddingInMemoryDoesNotChangeTheCrc) {
  LowCmd a;
  std::memset(&a, 0, sizeof(a));
  a.mode_machine = 5;
  LowCmd b;
  std::memset(&b, 0xCD, sizeof(b));  // garbage in the padding bytes
  b.mode_pr = 0;
  b.mode_machine = 5;
  for (auto& m : b.motor_cmd) m = MotorCmd{};
  std::memset(b.reserve, 0, sizeof(b.reserve));
  EXPECT_EQ(LowCmdCrc(a), LowCmdCrc(b));
}

TEST(HgWire, CrcIsCrc32Mpeg2OverBigEndianWords) {
  // CRC-32/MPEG-2 (poly 0x04C11DB7, init 0xFFFFFFFF, no reflection, no final XOR) of the ASCII
  // bytes "12345678", from a byte-wise implementation checked against the catalogue value
  // crc("123456789") = 0x0376E6E7; the robot feeds each 32-bit word MSB first.
  const uint32_t words[2] = {0x31323334u, 0x35363738u};
  EXPECT_EQ(Crc32Words(words, 2), 0x49E3C2FBu);
  EXPECT_EQ(Crc32Words(words, 0), 0xFFFFFFFFu);
}

TEST(HgWire, CrcMatchesTheFactsFileVectors) {
  LowCmd c;
  std::memset(&c, 0, sizeof(c));
  EXPECT_EQ(LowCmdCrc(c), 0xFE172F9Fu);  // all zero
  c.mode_machine = 5;
  for (auto& m : c.motor_cmd) m.mode = 1;
  EXPECT_EQ(LowCmdCrc(c), 0x77176F39u);
  for (int i = 0; i < 29; ++i) {
    c.motor_cmd[i].q = static_cast<float>(i) * 0.1f;
    c.motor_cmd[i].kp = 40.0f;
    c.motor_cmd[i].kd = 1.0f;
  }
  EXPECT_EQ(LowCmdCrc(c), 0x1A00F964u);
  // The SDK's way, crc32_core over (sizeof >> 2) - 1 words of the (zero-padded) struct.
  uint32_t words[kLowCmdBytes / 4];
  std::memcpy(words, &c, sizeof(c));
  EXPECT_EQ(Crc32Words(words, sizeof(LowCmd) / 4 - 1), 0x1A00F964u);
}

TEST(HgWire, CrcFieldIsExcludedAndEveryOtherByteCounts) {
  LowState s;
  std::memset(&s, 0, sizeof(s));
  const uint32_t base = LowStateCrc(s);
  s.crc = 0xFFFFFFFFu;
  EXPECT_EQ(LowStateCrc(s), base);
  s.crc = 0;
  s.wireless_remote[2] = 1;  // a button bit
  EXPECT_NE(LowStateCrc(s), base);
  s.wireless_remote[2] = 0;
  s.tick = 1;
  EXPECT_NE(LowStateCrc(s), base);
}

}  // namespace
}  // namespace g1::bridge
