#include "cli.h"

#include <gtest/gtest.h>

#include <sstream>
#include <string>

namespace g1::sim {
namespace {

ParseResult Parse(std::vector<std::string> a) { return ParseArgs(a); }

TEST(Cli, DefaultsAreRealtimeAndTheGeneratedDeployDefaults) {
  const ParseResult r = Parse({});
  ASSERT_TRUE(r.ok);
  EXPECT_EQ(r.args.mode, Mode::kRealtime);
  EXPECT_EQ(r.args.plant.dt_s, common::kSimDtS);
  EXPECT_EQ(r.args.control_period_s, common::kSimControlPeriodS);
  EXPECT_DOUBLE_EQ(r.args.state_rate_hz, 500.0);
  EXPECT_EQ(r.args.plant.command_timeout_s, common::kSimCommandTimeoutS);
}

TEST(Cli, HelpStatesTheDefaults) {
  auto text = [](double v) {
    std::ostringstream s;
    s << v;  // default stream format: 6 significant digits, shortest (0.002, 500)
    return s.str();
  };
  const SimArgs d;
  const std::string help = HelpText();
  for (const std::string& needle : {"physics substep, s (default " + text(d.plant.dt_s) + ";",
                                    "per low_state, s (default " + text(d.control_period_s) + ")",
                                    "motors limp (" + text(d.plant.command_timeout_s) + ")",
                                    "Hz (default " + text(d.state_rate_hz) + ")"}) {
    EXPECT_NE(help.find(needle), std::string::npos) << needle << "\n" << help;
  }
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
      {{"--latency", "-0.002"}, "--latency"},
      {{"--latency", "1.5"}, "--latency: expected at most 1 s"},
  };
  for (const auto& [argv, needle] : cases) {
    const ParseResult r = Parse(argv);
    EXPECT_FALSE(r.ok) << argv[0];
    EXPECT_NE(r.error.find(needle), std::string::npos) << r.error;
  }
}

}  // namespace
}  // namespace g1::sim
