// g1_sim's keys: every key of the shared table acts, nothing else does, and none is g1_fsm's.
#include <gtest/gtest.h>

#include <string>

#include "cli.h"
#include "operator_keys.h"
#include "sim_keys.h"

namespace g1::sim {
namespace {

TEST(SimKeys, EveryListedKeyActsAndNoOtherDoes) {
  for (int k = 0; k < 0x110; ++k) {
    const bool listed = common::FindKey(common::kSimKeys, k) != nullptr;
    EXPECT_EQ(KeyToSimAction(k) != SimAction::kNone, listed) << k;
  }
}

TEST(SimKeys, G1FsmKeysAndArrowsDoNothingAndAreNamed) {
  for (const common::KeyBinding& b : common::kFsmKeys) {
    SCOPED_TRACE(b.label);
    EXPECT_EQ(KeyToSimAction(b.key), SimAction::kNone);
    EXPECT_NE(SimUnboundKeyHint(b.key).find("is a g1_fsm key"), std::string::npos);
  }
  for (int k : {common::kKeyUp, common::kKeyDown, common::kKeyLeft, common::kKeyRight, common::kKeyEsc}) {
    EXPECT_EQ(KeyToSimAction(k), SimAction::kNone);
  }
}

TEST(SimKeys, HelpListsEveryKey) {
  const std::string help = HelpText();
  for (const common::KeyBinding& b : common::kSimKeys) {
    EXPECT_NE(help.find(std::string("  ") + b.label + "   " + b.action), std::string::npos) << b.label;
  }
}

TEST(Cli, ViewerFlags) {
  ParseResult r = ParseArgs({"--viewer", "--width", "640", "--height", "360", "--screenshot", "x.ppm"});
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_TRUE(r.args.viewer);
  EXPECT_EQ(r.args.width, 640);
  EXPECT_EQ(r.args.height, 360);
  EXPECT_EQ(r.args.screenshot_path, "x.ppm");
  for (const std::vector<std::string>& bad : std::vector<std::vector<std::string>>{
           {"--viewer", "--headless"}, {"--width", "10"}, {"--height", "abc"}, {"--screenshot", "x.ppm"}}) {
    r = ParseArgs(bad);
    EXPECT_FALSE(r.ok) << bad[0];
    EXPECT_FALSE(r.error.empty());
  }
}

}  // namespace
}  // namespace g1::sim
