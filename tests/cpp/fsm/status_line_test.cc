// The operator's view of g1_fsm: the key scheme shared with g1_sim, refusal hints, the status line.
#include <gtest/gtest.h>

#include <cctype>
#include <string>

#include "operator_input.h"
#include "operator_keys.h"
#include "status_line.h"

namespace g1::fsm {
namespace {

TEST(KeyScheme, NoKeyActsInBothProgramsAndG1SimKeysAreUppercase) {
  for (const common::KeyBinding& s : common::kSimKeys) {
    SCOPED_TRACE(s.label);
    EXPECT_TRUE(std::isupper(s.key));
    EXPECT_EQ(common::FindKey(common::kFsmKeys, s.key), nullptr);
    bool mapped = true;
    KeyToOperatorInput(s.key, &mapped);
    EXPECT_FALSE(mapped) << "g1_fsm acts on g1_sim's key";
    EXPECT_FALSE(IsHelpKey(s.key));
    EXPECT_NE(UnboundKeyHint(s.key).find("is a g1_sim key"), std::string::npos);
  }
}

TEST(KeyScheme, EveryListedG1FsmKeyDoesSomething) {
  for (const common::KeyBinding& b : common::kFsmKeys) {
    SCOPED_TRACE(b.label);
    bool mapped = false;
    KeyToOperatorInput(b.key, &mapped);
    EXPECT_TRUE(mapped || IsHelpKey(b.key));
  }
  // And nothing else printable does.
  for (int k = 0x20; k < 0x7f; ++k) {
    bool mapped = false;
    KeyToOperatorInput(k, &mapped);
    if (mapped || IsHelpKey(k)) EXPECT_NE(common::FindKey(common::kFsmKeys, k), nullptr) << char(k);
  }
}

TEST(KeyScheme, EscapeSequencesNeverBecomeLetters) {
  // Shift-Up is ESC [ 1 ; 2 A: an arrow, never the 'A' of g1_sim nor anything else.
  const unsigned char bytes[] = {27, '[', '1', ';', '2', 'A', 27, 'O', 'P'};
  int keys[8];
  const int n = DecodeKeys(bytes, sizeof(bytes), keys, 8);
  ASSERT_EQ(n, 1);
  EXPECT_EQ(keys[0], kKeyUp);
}

TEST(RefusalHint, SaysWhichKeysWouldWork) {
  EXPECT_EQ(RefusalHint(FsmState::kDamp, FsmState::kPolicy, RefuseReason::kNotAllowed),
            "in DAMP: press 1 for PASSIVE, then 3 for POLICY");
  EXPECT_EQ(RefusalHint(FsmState::kDamp, FsmState::kStand, RefuseReason::kNotAllowed),
            "in DAMP: press 1 for PASSIVE, then 2 for STAND");
  EXPECT_EQ(RefusalHint(FsmState::kPassive, FsmState::kFast, RefuseReason::kNotAllowed),
            "in PASSIVE: press 3 for POLICY, then f for FAST");
  EXPECT_EQ(RefusalHint(FsmState::kFast, FsmState::kStand, RefuseReason::kNotAllowed),
            "in FAST: press 3 to ramp back to POLICY, then 2 for STAND");
  EXPECT_NE(RefusalHint(FsmState::kPassive, FsmState::kStand, RefuseReason::kNoState).find("no fresh low state"),
            std::string::npos);
}

TEST(StatusLine, CarriesStateSetPointCommandSpeedFaultsAndTiming) {
  StatusLineInput in;
  in.status.state = FsmState::kFast;
  in.status.fast_mode = true;
  in.status.fast_exit_ramp = true;
  in.status.tick = 1234;
  in.status.fault_bits = kFaultEstop | kFaultStaleState | 1024;
  in.status.cmd = {1.25f, 0.0f, -0.1f};
  in.status.low_state_age_us = 2400;
  in.set_point = {1.5f, 0.1f, -0.2f};
  in.timing.period_us = 20100.0f;
  in.timing.latency_us = 310.0f;
  in.nominal_period_us = 20000;
  in.measured = {true, 1.19f, -0.02f, 0.01f, 12.34};
  const std::string line = FormatStatusLine(in);
  EXPECT_EQ(line,
            "FAST fast+ ramp+ | set +1.50 +0.10 -0.20 | cmd +1.25 +0.00 -0.10 | meas +1.19 -0.02 +0.01 "
            "t=12.3s | faults STALE_STATE|ESTOP|BIT10 | tick 1234 20.1/20ms lat 0.31ms age 2ms ovr 0");
  in.status.fault_bits = kFaultEstop;
  in.status.refused_requests = 3;
  EXPECT_LE(FormatStatusLine(in).size(), 200u);  // cut to the terminal's width when drawn
  in.measured.valid = false;
  EXPECT_NE(FormatStatusLine(in).find("| meas n/a |"), std::string::npos);
}

TEST(StatusLine, FaultNamesOfNoneAndEachBit) {
  EXPECT_EQ(FaultNames(0), "none");
  EXPECT_EQ(FaultNames(kFaultNanAction | kFaultPolicyError), "NAN_ACTION|POLICY_ERROR");
  EXPECT_EQ(FaultNames(kFaultNotUpright), "NOT_UPRIGHT");
}

}  // namespace
}  // namespace g1::fsm
