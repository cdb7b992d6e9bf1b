#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "messages.h"

namespace g1::fsm {
namespace {

template <typename T>
std::vector<uint8_t> Encode(const T& msg) {
  std::vector<uint8_t> buf(static_cast<size_t>(msg.getEncodedSize()));
  msg.encode(buf.data(), 0, static_cast<int>(buf.size()));
  return buf;
}

g1lcm::low_state_t MakeLowState() {
  g1lcm::low_state_t m{};
  m.utime = 123;
  m.seq = 42;
  for (int i = 0; i < 29; ++i) {
    m.q[i] = 0.5f * i;
    m.dq[i] = -0.25f * i;
  }
  m.imu_quat_wxyz[0] = 1.0f;
  m.imu_gyro_b[2] = 0.75f;
  return m;
}

TEST(Messages, LowStateRoundTrips) {
  const std::vector<uint8_t> buf = Encode(MakeLowState());
  LowState s;
  ASSERT_TRUE(DecodeLowState(buf.data(), static_cast<int>(buf.size()), &s));
  EXPECT_EQ(s.seq, 42);
  EXPECT_EQ(s.robot.q[28], 14.0f);
  EXPECT_EQ(s.robot.dq[4], -1.0f);
  EXPECT_EQ(s.robot.imu_gyro_b[2], 0.75f);
  EXPECT_TRUE(s.other_fields_finite);
}

TEST(Messages, WrongTypeTruncatedTrailingAndGarbageLowStatesAreRejected) {
  std::vector<uint8_t> buf = Encode(MakeLowState());
  LowState s;
  EXPECT_FALSE(DecodeLowState(buf.data(), static_cast<int>(buf.size()) - 1, &s));
  std::vector<uint8_t> longer = buf;
  longer.push_back(0);
  EXPECT_FALSE(DecodeLowState(longer.data(), static_cast<int>(longer.size()), &s));
  g1lcm::operator_t op{};
  const std::vector<uint8_t> other = Encode(op);
  EXPECT_FALSE(DecodeLowState(other.data(), static_cast<int>(other.size()), &s));
  const std::string garbage = "not an lcm message at all";
  EXPECT_FALSE(DecodeLowState(garbage.data(), static_cast<int>(garbage.size()), &s));
  EXPECT_FALSE(DecodeLowState(garbage.data(), 0, &s));
  // LCM's decode returns -1 on error: a size of -1 (a length that does not fit an int) must
  // not read as "decoded exactly -1 bytes".
  EXPECT_FALSE(DecodeLowState(buf.data(), -1, &s));
  OperatorInput in;
  EXPECT_FALSE(DecodeOperator(buf.data(), -1, &in));
}

TEST(Messages, AnEstopIsTakenEvenWhenTheOtherFieldsAreBad) {
  g1lcm::operator_t op{};
  op.request_state = 9;  // out of range
  op.fast_mode = 7;      // out of range
  op.vx = NAN;
  op.estop = 1;
  std::vector<uint8_t> buf = Encode(op);
  OperatorInput in;
  ASSERT_TRUE(DecodeOperator(buf.data(), static_cast<int>(buf.size()), &in));
  EXPECT_TRUE(in.estop);
  EXPECT_EQ(in.request, StateRequest::kNone);
  EXPECT_EQ(in.velocity_update, VelocityUpdate::kNone);
  op.estop = 0;
  op.request_state = 5;  // STATE_DAMP asks for the same
  buf = Encode(op);
  ASSERT_TRUE(DecodeOperator(buf.data(), static_cast<int>(buf.size()), &in));
  EXPECT_TRUE(in.estop);
  op.request_state = 9;  // no e-stop: the bad fields drop the message
  buf = Encode(op);
  EXPECT_FALSE(DecodeOperator(buf.data(), static_cast<int>(buf.size()), &in));
}

TEST(Messages, OperatorWithABadFieldIsRejectedWhole) {
  g1lcm::operator_t op{};
  op.request_state = 3;
  op.fast_mode = -1;
  op.vx = 0.5f;
  std::vector<uint8_t> buf = Encode(op);
  OperatorInput in;
  ASSERT_TRUE(DecodeOperator(buf.data(), static_cast<int>(buf.size()), &in));
  EXPECT_EQ(in.request, StateRequest::kPolicy);
  EXPECT_EQ(in.velocity.vx, 0.5f);
  op.request_state = 7;
  buf = Encode(op);
  EXPECT_FALSE(DecodeOperator(buf.data(), static_cast<int>(buf.size()), &in));
  const std::vector<uint8_t> state = Encode(MakeLowState());
  EXPECT_FALSE(DecodeOperator(state.data(), static_cast<int>(state.size()), &in));
}

TEST(Messages, LowCmdCarriesTheFiveFieldsInMotorOrder) {
  JointCommand c;
  for (int m = 0; m < kNumJoints; ++m) {
    c.q_des[m] = 0.1f * m;
    c.kp[m] = 10.0f + m;
    c.kd[m] = 1.0f + m;
    c.dq_des[m] = -0.5f * m;
    c.tau_ff[m] = 2.0f * m;
  }
  g1lcm::low_cmd_t msg{};
  FillLowCmd(c, 77, 5, &msg);
  EXPECT_EQ(msg.utime, 77);
  EXPECT_EQ(msg.seq, 5);
  EXPECT_EQ(msg.q_des[20], c.q_des[20]);
  EXPECT_EQ(msg.kp[3], 13.0f);
  EXPECT_EQ(msg.kd[28], 29.0f);
  EXPECT_EQ(msg.dq_des[2], -1.0f);
  EXPECT_EQ(msg.tau_ff[1], 2.0f);
}

}  // namespace
}  // namespace g1::fsm

namespace g1::fsm {
namespace {

// Bounded random mutation of valid encodings (flips, truncation, extension): the decoders
// never crash, and whatever they accept is exactly one message with in-range fields.
TEST(Messages, RandomlyMutatedMessagesNeverCrashTheDecoders) {
  std::mt19937 rng(1234);
  g1lcm::operator_t op{};
  op.request_state = 2;
  op.fast_mode = 1;
  const std::vector<std::vector<uint8_t>> seeds = {Encode(MakeLowState()), Encode(op)};
  int accepted_state = 0;
  int accepted_op = 0;
  for (int iter = 0; iter < 20000; ++iter) {
    std::vector<uint8_t> buf = seeds[iter % 2];
    const int flips = static_cast<int>(rng() % 4);
    for (int k = 0; k < flips; ++k) buf[rng() % buf.size()] ^= static_cast<uint8_t>(1u << (rng() % 8));
    switch (rng() % 4) {
      case 0: buf.resize(rng() % (buf.size() + 1)); break;
      case 1: buf.push_back(static_cast<uint8_t>(rng())); break;
      default: break;
    }
    LowState s;
    OperatorInput in;
    if (DecodeLowState(buf.data(), static_cast<int>(buf.size()), &s)) ++accepted_state;
    if (DecodeOperator(buf.data(), static_cast<int>(buf.size()), &in)) {
      ++accepted_op;
      EXPECT_TRUE(std::isfinite(in.velocity.vx) && std::isfinite(in.velocity.vy) &&
                  std::isfinite(in.velocity.wz));
    }
  }
  // Unmutated, unresized copies of each seed (about a quarter of each half) decode.
  EXPECT_GT(accepted_state, 0);
  EXPECT_GT(accepted_op, 0);
  EXPECT_LT(accepted_state, 10000);
  EXPECT_LT(accepted_op, 10000);
}

}  // namespace
}  // namespace g1::fsm
