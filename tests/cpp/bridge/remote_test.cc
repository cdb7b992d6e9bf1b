// The remote decoder on hand-made byte strings (the layout of unitree_sdk2's
// unitree_joystick.hpp): every button bit, the sticks, combo edges, the e-stop with garbage.
#include <cmath>
#include <cstring>
#include <limits>

#include <gtest/gtest.h>

#include "remote.h"

namespace g1::bridge {
namespace {

const ModeRanges kNormal{{-0.5f, 1.0f}, {-0.3f, 0.3f}, {-1.0f, 1.0f}};
const ModeRanges kFast{{-1.5f, 3.0f}, {-0.5f, 0.5f}, {-1.0f, 1.0f}};

void PutFloat(uint8_t (&b)[kRemoteBytes], int off, float v) { std::memcpy(b + off, &v, 4); }

TEST(Remote, EveryButtonBitDecodes) {
  // Bit order of xRockerBtnDataStruct / BtnUnion, byte 2 bit 0 first.
  const uint16_t order[16] = {kBtnR1, kBtnL1, kBtnStart, kBtnSelect, kBtnR2, kBtnL2, kBtnF1, kBtnF2,
                              kBtnA, kBtnB, kBtnX, kBtnY, kBtnUp, kBtnRight, kBtnDown, kBtnLeft};
  for (int bit = 0; bit < 16; ++bit) {
    uint8_t b[kRemoteBytes] = {};
    b[2 + bit / 8] = static_cast<uint8_t>(1u << (bit % 8));
    EXPECT_EQ(DecodeRemote(b).buttons, order[bit]) << "bit " << bit;
    EXPECT_EQ(order[bit], 1u << bit);
  }
}

TEST(Remote, SticksAreLittleEndianFloatsAtTheirOffsets) {
  uint8_t b[kRemoteBytes] = {};
  PutFloat(b, 4, 0.25f);   // lx
  PutFloat(b, 8, -0.5f);   // rx
  PutFloat(b, 12, 0.75f);  // ry
  PutFloat(b, 16, 1.0f);   // L2
  PutFloat(b, 20, -1.0f);  // ly
  const RemoteSample s = DecodeRemote(b);
  EXPECT_EQ(s.lx, 0.25f);
  EXPECT_EQ(s.rx, -0.5f);
  EXPECT_EQ(s.ry, 0.75f);
  EXPECT_EQ(s.l2, 1.0f);
  EXPECT_EQ(s.ly, -1.0f);
  uint8_t round[kRemoteBytes];
  EncodeRemote(s, round);
  EXPECT_EQ(std::memcmp(round, b, kRemoteBytes), 0);
}

RemoteSample Buttons(uint16_t b) {
  RemoteSample s;
  s.buttons = b;
  return s;
}

TEST(Remote, EachComboFiresOncePerPress) {
  struct Case {
    uint16_t combo;
    int8_t state;
    int8_t fast;
  };
  const Case cases[] = {{kComboPassive, 1, -1}, {kComboStand, 2, -1}, {kComboPolicy, 3, -1}, {kComboFast, 0, 1}};
  for (const Case& c : cases) {
    RemoteOperator op(kNormal, kFast);
    OperatorRequest r;
    uint32_t tick = 0;
    EXPECT_FALSE(op.Update(Buttons(0), tick, false, &r));
    // The modifier first, then the second button: one request at the moment both are held.
    const uint16_t first = c.combo & (kBtnL2 | kBtnR1);
    EXPECT_FALSE(op.Update(Buttons(first), tick += 2, false, &r));
    ASSERT_TRUE(op.Update(Buttons(c.combo), tick += 2, false, &r));
    EXPECT_EQ(r.request_state, c.state == 0 ? 0 : c.state);
    EXPECT_EQ(r.fast_mode, c.fast);
    EXPECT_FALSE(r.estop);
    for (int k = 0; k < 100; ++k) EXPECT_FALSE(op.Update(Buttons(c.combo), tick += 2, false, &r));
    EXPECT_FALSE(op.Update(Buttons(first), tick += 2, false, &r));
    EXPECT_TRUE(op.Update(Buttons(c.combo), tick += 2, false, &r));  // pressed again
    EXPECT_EQ(op.requests(), 2);
  }
}

TEST(Remote, FastComboTogglesOnTheFsmsMode) {
  RemoteOperator op(kNormal, kFast);
  OperatorRequest r;
  op.Update(Buttons(0), 0, true, &r);
  ASSERT_TRUE(op.Update(Buttons(kComboFast), 2, true, &r));
  EXPECT_EQ(r.fast_mode, 0);  // in FAST: leave
}

TEST(Remote, EstopActsWithGarbageAndRepeatsWhileHeld) {
  RemoteOperator op(kNormal, kFast);
  OperatorRequest r;
  op.Update(Buttons(0), 0, false, &r);
  RemoteSample s;
  s.buttons = 0xFFFF;  // every button, R1+A and R1+X included
  s.lx = std::numeric_limits<float>::quiet_NaN();
  s.ly = std::numeric_limits<float>::infinity();
  s.rx = 1e30f;
  ASSERT_TRUE(op.Update(s, 2, false, &r));
  EXPECT_TRUE(r.estop);
  EXPECT_EQ(r.request_state, 5);
  EXPECT_EQ(r.vx, 0.0f);
  EXPECT_EQ(r.vy, 0.0f);
  EXPECT_EQ(r.wz, 0.0f);
  EXPECT_FALSE(op.Update(s, 2 + kRemoteRepeatMs - 1, false, &r));
  ASSERT_TRUE(op.Update(s, 2 + kRemoteRepeatMs, false, &r));
  EXPECT_TRUE(r.estop);
  EXPECT_EQ(op.estops(), 1);
  // Raw bytes: garbage header and sticks, L2+B bits.
  uint8_t b[kRemoteBytes];
  std::memset(b, 0xFF, sizeof(b));
  b[2] = static_cast<uint8_t>(kBtnL2);
  b[3] = static_cast<uint8_t>(kBtnB >> 8);
  RemoteOperator op2(kNormal, kFast);
  ASSERT_TRUE(op2.Update(DecodeRemote(b), 7, false, &r));  // even as the very first sample
  EXPECT_TRUE(r.estop);
}

TEST(Remote, AComboHeldAtStartDoesNotFire) {
  RemoteOperator op(kNormal, kFast);
  OperatorRequest r;
  EXPECT_FALSE(op.Update(Buttons(kComboPolicy), 0, false, &r));
  EXPECT_FALSE(op.Update(Buttons(kComboPolicy), 20, false, &r));
  EXPECT_EQ(op.requests(), 0);
}

TEST(Remote, SticksScaleToTheActiveRangeDeadzoneAndClamp) {
  struct Case {
    float lx, ly, rx;
    bool fast;
    float vx, vy, wz;
  };
  const Case cases[] = {
      {0, 1, 0, false, 1.0f, 0, 0},     {0, -1, 0, false, -0.5f, 0, 0},  {0, 1, 0, true, 3.0f, 0, 0},
      {0, -1, 0, true, -1.5f, 0, 0},    {1, 0, 0, false, 0, -0.3f, 0},   {-1, 0, 0, false, 0, 0.3f, 0},
      {0, 0, 1, false, 0, 0, -1.0f},    {0, 0, -0.5f, false, 0, 0, 0.5f}, {0, 0.5f, 0, false, 0.5f, 0, 0},
      {0, 5.0f, 0, false, 1.0f, 0, 0},  {0, 0.09f, 0, false, 0, 0, 0},
  };
  for (const Case& c : cases) {
    RemoteOperator op(kNormal, kFast);
    OperatorRequest r;
    op.Update(Buttons(0), 0, c.fast, &r);
    RemoteSample s;
    s.lx = c.lx;
    s.ly = c.ly;
    s.rx = c.rx;
    const bool published = op.Update(s, 2, c.fast, &r);
    if (c.vx == 0 && c.vy == 0 && c.wz == 0) {
      EXPECT_FALSE(published);
      continue;
    }
    ASSERT_TRUE(published);
    EXPECT_FLOAT_EQ(r.vx, c.vx);
    EXPECT_FLOAT_EQ(r.vy, c.vy);
    EXPECT_FLOAT_EQ(r.wz, c.wz);
    EXPECT_EQ(r.request_state, 0);
    EXPECT_EQ(r.fast_mode, -1);
  }
}

TEST(Remote, DeflectedSticksRepeatAt50HzAndReleaseSendsOneZero) {
  RemoteOperator op(kNormal, kFast);
  OperatorRequest r;
  op.Update(Buttons(0), 0, false, &r);
  RemoteSample s;
  s.ly = 0.5f;
  int published = 0;
  for (uint32_t t = 2; t <= 100; t += 2) published += op.Update(s, t, false, &r) ? 1 : 0;
  EXPECT_EQ(published, 5);  // t = 2, 22, 42, 62, 82
  s.ly = 0.0f;
  ASSERT_TRUE(op.Update(s, 102, false, &r));
  EXPECT_EQ(r.vx, 0.0f);
  EXPECT_FALSE(op.Update(s, 200, false, &r));
  s.ly = std::numeric_limits<float>::quiet_NaN();  // a NaN stick reads as rest
  EXPECT_FALSE(op.Update(s, 300, false, &r));
}

}  // namespace
}  // namespace g1::bridge
