#include <gtest/gtest.h>

#include <cmath>

#include "operator_input.h"

namespace g1::fsm {
namespace {

struct KeyCase {
  int key;
  StateRequest request;
  FastRequest fast;
  bool estop;
  VelocityUpdate update;
  Velocity velocity;
};

TEST(Keyboard, EveryDocumentedKeyMapsToItsOperatorInput) {
  const KeyCase cases[] = {
      {'1', StateRequest::kPassive, FastRequest::kNoChange, false, VelocityUpdate::kNone, {}},
      {'2', StateRequest::kStand, FastRequest::kNoChange, false, VelocityUpdate::kNone, {}},
      {'3', StateRequest::kPolicy, FastRequest::kNoChange, false, VelocityUpdate::kNone, {}},
      {'f', StateRequest::kNone, FastRequest::kToggle, false, VelocityUpdate::kNone, {}},
      {'w', StateRequest::kNone, FastRequest::kNoChange, false, VelocityUpdate::kAdd, {0.1f, 0, 0}},
      {kKeyUp, StateRequest::kNone, FastRequest::kNoChange, false, VelocityUpdate::kAdd, {0.1f, 0, 0}},
      {'s', StateRequest::kNone, FastRequest::kNoChange, false, VelocityUpdate::kAdd, {-0.1f, 0, 0}},
      {kKeyDown, StateRequest::kNone, FastRequest::kNoChange, false, VelocityUpdate::kAdd, {-0.1f, 0, 0}},
      {'a', StateRequest::kNone, FastRequest::kNoChange, false, VelocityUpdate::kAdd, {0, 0.1f, 0}},
      {'d', StateRequest::kNone, FastRequest::kNoChange, false, VelocityUpdate::kAdd, {0, -0.1f, 0}},
      {'q', StateRequest::kNone, FastRequest::kNoChange, false, VelocityUpdate::kAdd, {0, 0, 0.1f}},
      {kKeyLeft, StateRequest::kNone, FastRequest::kNoChange, false, VelocityUpdate::kAdd, {0, 0, 0.1f}},
      {'e', StateRequest::kNone, FastRequest::kNoChange, false, VelocityUpdate::kAdd, {0, 0, -0.1f}},
      {kKeyRight, StateRequest::kNone, FastRequest::kNoChange, false, VelocityUpdate::kAdd, {0, 0, -0.1f}},
      {' ', StateRequest::kNone, FastRequest::kNoChange, false, VelocityUpdate::kZero, {}},
      {'x', StateRequest::kNone, FastRequest::kNoChange, true, VelocityUpdate::kNone, {}},
      {kKeyEsc, StateRequest::kNone, FastRequest::kNoChange, true, VelocityUpdate::kNone, {}},
  };
  for (const KeyCase& c : cases) {
    SCOPED_TRACE(c.key);
    bool mapped = false;
    const OperatorInput in = KeyToOperatorInput(c.key, &mapped);
    EXPECT_TRUE(mapped);
    EXPECT_EQ(in.request, c.request);
    EXPECT_EQ(in.fast, c.fast);
    EXPECT_EQ(in.estop, c.estop);
    EXPECT_EQ(in.velocity_update, c.update);
    EXPECT_EQ(in.velocity.vx, c.velocity.vx);
    EXPECT_EQ(in.velocity.vy, c.velocity.vy);
    EXPECT_EQ(in.velocity.wz, c.velocity.wz);
  }
}

TEST(Keyboard, UnboundKeysMapToNothing) {
  for (int key : {'z', '9', '\n', 'p'}) {
    bool mapped = true;
    const OperatorInput in = KeyToOperatorInput(key, &mapped);
    EXPECT_FALSE(mapped);
    EXPECT_FALSE(in.estop);
    EXPECT_EQ(in.request, StateRequest::kNone);
  }
}

TEST(Keyboard, DecodesArrowsAndALoneEscape) {
  const unsigned char bytes[] = {'w', 27, '[', 'A', 27, 'O', 'D', 27, '[', '1', ';', '5', 'C',
                                 27, '[', '2', '~', 'x', 27};
  int keys[16];
  const int n = DecodeKeys(bytes, sizeof(bytes), keys, 16);
  ASSERT_EQ(n, 6);
  EXPECT_EQ(keys[0], 'w');
  EXPECT_EQ(keys[1], kKeyUp);
  EXPECT_EQ(keys[2], kKeyLeft);
  EXPECT_EQ(keys[3], kKeyRight);  // ESC [ 1 ; 5 C (ctrl-right) is still right
  EXPECT_EQ(keys[4], 'x');        // ESC [ 2 ~ (insert) is consumed
  EXPECT_EQ(keys[5], kKeyEsc);
}

TEST(OperatorMessage, FieldsMapToTheSameInputAsTheKeyboard) {
  OperatorInput in;
  ASSERT_TRUE(OperatorFromFields(2, -1, 0.5f, 0.0f, 0.25f, false, &in));
  EXPECT_EQ(in.request, StateRequest::kStand);
  EXPECT_EQ(in.fast, FastRequest::kNoChange);
  EXPECT_EQ(in.velocity_update, VelocityUpdate::kSet);
  EXPECT_EQ(in.velocity.vx, 0.5f);
  EXPECT_EQ(in.velocity.wz, 0.25f);
  ASSERT_TRUE(OperatorFromFields(0, 1, 0, 0, 0, false, &in));
  EXPECT_EQ(in.fast, FastRequest::kEnter);
  ASSERT_TRUE(OperatorFromFields(5, -1, 0, 0, 0, false, &in));
  EXPECT_TRUE(in.estop);
  ASSERT_TRUE(OperatorFromFields(0, -1, 0, 0, 0, true, &in));
  EXPECT_TRUE(in.estop);
}

TEST(OperatorMessage, OutOfRangeOrNonFiniteFieldsAreRejected) {
  OperatorInput in;
  EXPECT_FALSE(OperatorFromFields(4, -1, 0, 0, 0, false, &in));   // FAST is not a state request
  EXPECT_FALSE(OperatorFromFields(9, -1, 0, 0, 0, false, &in));
  EXPECT_FALSE(OperatorFromFields(0, 2, 0, 0, 0, false, &in));
  EXPECT_FALSE(OperatorFromFields(0, -1, NAN, 0, 0, false, &in));
  EXPECT_FALSE(OperatorFromFields(0, -1, 0, INFINITY, 0, false, &in));
}

TEST(OperatorMessage, AnEstopIsNeverDroppedForItsOtherFields) {
  for (int8_t request : {int8_t{0}, int8_t{3}, int8_t{9}}) {
    OperatorInput in;
    ASSERT_TRUE(OperatorFromFields(request, 2, NAN, 0.0f, INFINITY, true, &in)) << int(request);
    EXPECT_TRUE(in.estop);
    EXPECT_EQ(in.request, StateRequest::kNone);
    EXPECT_EQ(in.fast, FastRequest::kNoChange);
    EXPECT_EQ(in.velocity_update, VelocityUpdate::kNone);
  }
  OperatorInput in;
  ASSERT_TRUE(OperatorFromFields(5, 2, NAN, 0.0f, 0.0f, false, &in));  // STATE_DAMP
  EXPECT_TRUE(in.estop);
}

}  // namespace
}  // namespace g1::fsm
