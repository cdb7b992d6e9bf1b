#include "cli.h"

#include <gtest/gtest.h>

namespace g1::sim {
namespace {

ParseResult Parse(std::vector<std::string> a) { return ParseArgs(a); }

TEST(Cli, DefaultsAreRealtimeTwoMillisecondStep) {
  const ParseResult r = Parse({});
  ASSERT_TRUE(r.ok);
  EXPECT_EQ(r.args.mode, Mode::kRealtime);
  EXPECT_DOUBLE_EQ(r.args.plant.dt_s, 0.002);
  EXPECT_DOUBLE_EQ(r.args.control_period_s, 0.02);
  EXPECT_DOUBLE_EQ(r.args.state_rate_hz, 500.0);
  EXPECT_DOUBLE_EQ(r.args.plant.command_timeout_s, 0.05);
}

TEST(Cli, ParsesEveryDocumentedFlag) {
  const ParseResult r = Parse({"--model", "m.xml", "--dt", "0.001", "--lockstep", "--lcm-url",
                               "udpm://239.255.76.67:7700?ttl=0", "--scenario", "band", "--seed", "42",
                               "--duration", "3", "--headless", "--control-period", "0.01",
                               "--latency", "0.004", "--noise-q", "0.01", "--no-keyboard"});
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_EQ(r.args.model_path, "m.xml");
  EXPECT_EQ(r.args.mode, Mode::kLockstep);
  EXPECT_EQ(r.args.scenario, Scenario::kBand);
  EXPECT_EQ(r.args.seed, 42u);
  EXPECT_EQ(r.args.plant.seed, 42u);
  EXPECT_DOUBLE_EQ(r.args.duration_s, 3.0);
  EXPECT_DOUBLE_EQ(r.args.plant.latency_s, 0.004);
  EXPECT_TRUE(r.args.headless);
  EXPECT_FALSE(r.args.keyboard);
}

TEST(Cli, EveryScenarioNameParsesAndPrintsBack) {
  for (const char* name : {"stand", "prone", "supine", "side", "fallen", "band"}) {
    const ParseResult r = Parse({"--scenario", name});
    ASSERT_TRUE(r.ok) << name << ": " << r.error;
    EXPECT_STREQ(ScenarioName(r.args.scenario), name);
  }
}

TEST(Cli, BadFlagsAndValuesNameTheFlag) {
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"--dt", "abc"}, "--dt"},
      {{"--dt", "-0.002"}, "--dt"},
      {{"--dt"}, "--dt"},
      {{"--dt", "nan"}, "--dt"},
      {{"--bogus"}, "--bogus"},
      {{"--scenario", "moon"}, "moon"},
      {{"--seed", "-1"}, "--seed"},
      {{"--lockstep", "--realtime"}, "exclusive"},
      {{"--lockstep", "--control-period", "0.003"}, "--control-period"},
      {{"--state-rate", "300"}, "--state-rate"},
      {{"--duration", "-1"}, "--duration"},
  };
  for (const auto& [argv, needle] : cases) {
    const ParseResult r = Parse(argv);
    EXPECT_FALSE(r.ok) << argv[0];
    EXPECT_NE(r.error.find(needle), std::string::npos) << r.error;
  }
}

}  // namespace
}  // namespace g1::sim
