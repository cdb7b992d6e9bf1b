#include "observation_builder.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "bundle_fixture.h"

namespace g1::policy {
namespace {

using nlohmann::json;

common::Bundle LoadJson(const json& j) {
  const std::string dir = testing::MakeTempDir();
  testing::WriteBundleDir(dir, j, "onnx bytes");
  return common::LoadBundle(dir);
}

// motor_index swaps motors 0 and 1; default_pos[i] = 0.01 i; the env's scales; joint_vel clipped at 1.
json PaperBundleJson() {
  json j = testing::ValidBundleJson(4);
  j["motor_index"][0] = 1;
  j["motor_index"][1] = 0;
  std::swap(j["joint_names"][0], j["joint_names"][1]);
  j["observation"]["terms"][0]["scale"] = {0.25, 0.25, 0.25};
  j["observation"]["terms"][2]["scale"] = {2.0, 2.0, 0.25};
  j["observation"]["terms"][4]["scale"] = std::vector<double>(29, 0.05);
  j["observation"]["terms"][4]["clip"] = 1.0;
  return j;
}

RobotState HandState() {
  RobotState s{};
  for (int m = 0; m < 29; ++m) {
    s.q[m] = 0.1f * m;
    s.dq[m] = 2.0f * (m - 14);
  }
  const float h = std::sqrt(0.5f);
  s.imu_quat_wxyz[0] = h;  // rolled +90 deg about x: gravity along body -y
  s.imu_quat_wxyz[1] = h;
  s.imu_gyro_b[0] = 1.0f;
  s.imu_gyro_b[1] = 2.0f;
  s.imu_gyro_b[2] = 3.0f;
  return s;
}

// The frame derived by hand from docs/bundle.md for HandState(), cmd (0.5, -0.2, 0.4),
// last_action[i] = -0.01 i.
std::vector<float> HandFrame() {
  std::vector<float> f;
  f.insert(f.end(), {0.25f, 0.5f, 0.75f});  // base_ang_vel * 0.25
  f.insert(f.end(), {0.0f, -1.0f, 0.0f});   // projected_gravity
  f.insert(f.end(), {1.0f, -0.4f, 0.1f});   // velocity_commands * (2, 2, 0.25)
  auto motor = [](int i) { return i == 0 ? 1 : i == 1 ? 0 : i; };
  for (int i = 0; i < 29; ++i) f.push_back(0.1f * motor(i) - 0.01f * i);  // q[motor] - default
  for (int i = 0; i < 29; ++i) f.push_back(std::clamp(0.05f * 2.0f * (motor(i) - 14), -1.0f, 1.0f));
  for (int i = 0; i < 29; ++i) f.push_back(-0.01f * i);
  return f;
}

TEST(ObservationBuilder, FrameMajorFromHandBuiltStateIsHandDerived384Vector) {
  ObservationBuilder builder(LoadJson(PaperBundleJson()));
  ASSERT_EQ(builder.dim(), 384);
  ASSERT_EQ(builder.frame_dim(), 96);
  const RobotState s = HandState();
  const float cmd[3] = {0.5f, -0.2f, 0.4f};
  std::vector<float> last(29);
  for (int i = 0; i < 29; ++i) last[i] = -0.01f * i;
  std::vector<float> obs(384, NAN);
  builder.Reset(s, cmd, last.data(), obs.data());
  const std::vector<float> f = HandFrame();
  for (int h = 0; h < 4; ++h) {
    for (int k = 0; k < 96; ++k) EXPECT_NEAR(obs[h * 96 + k], f[k], 1e-6f) << "frame " << h << " value " << k;
  }
  // joint_vel of motor 28 is 0.05 * 28 = 1.4 before the clip.
  EXPECT_EQ(obs[9 + 29 + 28], 1.0f);
}

TEST(ObservationBuilder, FrameMajorHistoryIsOldestFirst) {
  ObservationBuilder builder(LoadJson(PaperBundleJson()));
  RobotState s = HandState();
  std::vector<float> obs(384);
  builder.Reset();
  for (int k = 0; k <= 5; ++k) {
    const float cmd[3] = {0.1f * k, 0.0f, 0.0f};
    builder.Build(s, cmd, nullptr, obs.data());
    if (k == 0) {
      for (int h = 0; h < 4; ++h) EXPECT_EQ(obs[h * 96 + 6], 0.0f);
    }
  }
  // After steps 0..5 the frames are steps 2, 3, 4, 5; vx scaled by 2.
  for (int h = 0; h < 4; ++h) EXPECT_NEAR(obs[h * 96 + 6], 2.0f * 0.1f * (h + 2), 1e-6f) << h;
  // nullptr last_action gives zeros.
  for (int i = 0; i < 29; ++i) EXPECT_EQ(obs[3 * 96 + 67 + i], 0.0f);
  // Reset makes the next Build fill every slot again.
  builder.Reset();
  const float cmd[3] = {0.3f, 0.0f, 0.0f};
  builder.Build(s, cmd, nullptr, obs.data());
  for (int h = 0; h < 4; ++h) EXPECT_NEAR(obs[h * 96 + 6], 0.6f, 1e-6f);
}

TEST(ObservationBuilder, TermMajorKeepsEachTermsHistoryContiguous) {
  json j = PaperBundleJson();
  j["observation"]["history_layout"] = "term_major";
  for (auto& t : j["observation"]["terms"]) t["history_length"] = 1;
  j["observation"]["terms"][0]["history_length"] = 3;
  const int dim = 9 + 3 + 3 + 29 * 3;
  j["observation"]["dim"] = dim;
  j["onnx"]["input_dim"] = dim;
  j["selftest"]["obs"] = std::vector<double>(dim, 0.0);
  ObservationBuilder builder(LoadJson(j));
  ASSERT_EQ(builder.dim(), dim);
  RobotState s = HandState();
  const float cmd[3] = {0.5f, -0.2f, 0.4f};
  std::vector<float> obs(dim);
  builder.Reset();
  for (int k = 0; k <= 2; ++k) {
    s.imu_gyro_b[0] = static_cast<float>(k);
    builder.Build(s, cmd, nullptr, obs.data());
  }
  // base_ang_vel block: gyro x of steps 0, 1, 2 (oldest first), scaled 0.25.
  for (int h = 0; h < 3; ++h) {
    EXPECT_NEAR(obs[3 * h + 0], 0.25f * h, 1e-6f);
    EXPECT_NEAR(obs[3 * h + 1], 0.5f, 1e-6f);
  }
  const std::vector<float> f = HandFrame();
  for (int k = 3; k < 96 - 29; ++k) EXPECT_NEAR(obs[9 + k - 3], f[k], 1e-6f) << k;  // one frame of the rest
  for (int i = 0; i < 29; ++i) EXPECT_EQ(obs[dim - 29 + i], 0.0f);
}

TEST(ObservationBuilder, TermSubsetAndOrderFollowTheBundle) {
  // A policy trained elsewhere: two terms, gravity first, clipped joint positions.
  json j = testing::ValidBundleJson(1);
  json terms = json::array();
  terms.push_back({{"name", "projected_gravity"}, {"dim", 3}, {"scale", {1.0, 1.0, 1.0}}, {"clip", nullptr}, {"history_length", 2}});
  terms.push_back({{"name", "joint_pos_rel"}, {"dim", 29}, {"scale", std::vector<double>(29, 10.0)}, {"clip", 1.5}, {"history_length", 2}});
  j["observation"]["terms"] = terms;
  j["observation"]["dim"] = 64;
  j["onnx"]["input_dim"] = 64;
  j["selftest"]["obs"] = std::vector<double>(64, 0.0);
  ObservationBuilder builder(LoadJson(j));
  RobotState s = HandState();
  s.imu_quat_wxyz[0] = 1.0f;
  s.imu_quat_wxyz[1] = 0.0f;
  const float cmd[3] = {0, 0, 0};
  std::vector<float> obs(64);
  builder.Reset(s, cmd, nullptr, obs.data());
  EXPECT_NEAR(obs[2], -1.0f, 1e-7f);
  // joint 0: 10 * (q[0] - 0) = 0; joint 1: 10 * (0.1 - 0.01) = 0.9; joint 20: 10 * (2.0 - 0.2) = 18 -> 1.5
  EXPECT_NEAR(obs[3 + 0], 0.0f, 1e-6f);
  EXPECT_NEAR(obs[3 + 1], 0.9f, 1e-5f);
  EXPECT_EQ(obs[3 + 20], 1.5f);
  EXPECT_EQ(obs[32 + 3 + 20], 1.5f);
}

TEST(ObservationBuilder, GaitClockCountsBuildsSinceResetAndRestartsAtZero) {
  // gait_phase alone, history 2: the k-th Build() since Reset() shows sin, cos of 2 pi k dt / T.
  json j = testing::ValidBundleJson(1);
  json terms = json::array();
  terms.push_back({{"name", "gait_phase"}, {"dim", 2}, {"scale", {1.0, 1.0}}, {"clip", nullptr},
                   {"history_length", 2}, {"period_s", 0.7}});
  j["observation"]["terms"] = terms;
  j["observation"]["dim"] = 4;
  j["onnx"]["input_dim"] = 4;
  j["selftest"]["obs"] = std::vector<double>(4, 0.0);
  const common::Bundle bundle = LoadJson(j);
  ASSERT_EQ(bundle.observation.terms[0].period_s, 0.7);
  const double dt = bundle.timing.policy_dt_s;  // 0.02 s
  ObservationBuilder builder(bundle);
  const RobotState s = HandState();
  const float cmd[3] = {0, 0, 0};
  std::vector<float> obs(4);
  builder.Reset(s, cmd, nullptr, obs.data());  // k = 0 fills both slots: (0, 1, 0, 1)
  EXPECT_EQ(obs, (std::vector<float>{0.0f, 1.0f, 0.0f, 1.0f}));
  for (int k = 1; k <= 40; ++k) {
    builder.Build(s, cmd, nullptr, obs.data());
    const double a_new = 2.0 * M_PI * std::fmod(k * dt / 0.7, 1.0);
    const double a_old = 2.0 * M_PI * std::fmod((k - 1) * dt / 0.7, 1.0);
    EXPECT_NEAR(obs[0], std::sin(a_old), 1e-6) << k;  // oldest first
    EXPECT_NEAR(obs[1], std::cos(a_old), 1e-6) << k;
    EXPECT_NEAR(obs[2], std::sin(a_new), 1e-6) << k;
    EXPECT_NEAR(obs[3], std::cos(a_new), 1e-6) << k;
  }
  // 35 steps of 0.02 s = 0.7 s = one full cycle: back to phase 0
  builder.Reset();
  for (int k = 0; k <= 35; ++k) builder.Build(s, cmd, nullptr, obs.data());
  EXPECT_NEAR(obs[2], 0.0f, 1e-5f);
  EXPECT_NEAR(obs[3], 1.0f, 1e-6f);
}

// A bundle whose only term is a gait clock with the schedule 0.7 s at rest, 0.5 s from 1.2 m/s,
// linear from 0.3 m/s (speeds: period_speeds_mps).
json FastClockBundleJson(const json& speeds) {
  json j = testing::ValidBundleJson(1);
  json terms = json::array();
  terms.push_back({{"name", "gait_phase"}, {"dim", 2}, {"scale", {1.0, 1.0}}, {"clip", nullptr},
                   {"history_length", 1}, {"period_s", 0.7}, {"period_fast_s", 0.5},
                   {"period_speeds_mps", speeds}});
  j["observation"]["terms"] = terms;
  j["observation"]["dim"] = 2;
  j["onnx"]["input_dim"] = 2;
  j["selftest"]["obs"] = std::vector<double>(2, 0.0);
  return j;
}

TEST(ObservationBuilder, SpeedDependentGaitClockIntegratesThePeriodOfEachCommand) {
  const common::Bundle bundle = LoadJson(FastClockBundleJson({0.3, 1.2}));
  ASSERT_EQ(bundle.observation.terms[0].period_fast_s, 0.5);
  ASSERT_EQ(bundle.observation.terms[0].period_speed_hi_mps, 1.2);
  ObservationBuilder builder(bundle);
  const RobotState s = HandState();
  const float walk[3] = {0.75f, 0.0f, 0.0f};  // halfway up the ramp: 0.6 s
  const float run[3] = {0.0f, -2.0f, 0.0f};   // beyond it: 0.5 s, whatever the direction
  std::vector<float> obs(2);
  builder.Reset();
  for (int k = 0; k < 10; ++k) builder.Build(s, walk, nullptr, obs.data());
  for (int k = 0; k < 10; ++k) builder.Build(s, run, nullptr, obs.data());
  builder.Build(s, run, nullptr, obs.data());  // shows the phase after the 20 steps
  const double a = 2.0 * M_PI * (10 * 0.02 / 0.6 + 10 * 0.02 / 0.5);
  EXPECT_NEAR(obs[0], std::sin(a), 1e-6);
  EXPECT_NEAR(obs[1], std::cos(a), 1e-6);
}

TEST(ObservationBuilder, FallingClockSpeedRampIsNamed) {
  try {
    LoadJson(FastClockBundleJson({1.2, 0.3}));
    FAIL() << "a falling speed ramp was accepted";
  } catch (const common::BundleError& e) {
    EXPECT_EQ(std::string(e.what()),
              "bundle.json: observation.terms[0].period_speeds_mps: expected 0 <= low < high, got [1.2, 0.3]");
  }
}

}  // namespace
}  // namespace g1::policy
