#include "policy_runner.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <string>
#include <vector>

#include "bundle_fixture.h"
#include "observation_builder.h"
#include "onnx_builder.h"
#include "onnx_model.h"

// Counts heap allocations of this process while g_count_allocs is set (glibc: the executable's
// malloc replaces libc's for every library, and operator new calls malloc).
static std::atomic<bool> g_count_allocs{false};
static std::atomic<long> g_allocs{0};
#if !defined(__SANITIZE_ADDRESS__)
#define G1_COUNT_ALLOCS 1
extern "C" void* __libc_malloc(size_t);
extern "C" void* __libc_calloc(size_t, size_t);
extern "C" void* __libc_realloc(void*, size_t);
extern "C" void* malloc(size_t n) {
  if (g_count_allocs.load(std::memory_order_relaxed)) g_allocs.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(n);
}
extern "C" void* calloc(size_t n, size_t m) {
  if (g_count_allocs.load(std::memory_order_relaxed)) g_allocs.fetch_add(1, std::memory_order_relaxed);
  return __libc_calloc(n, m);
}
extern "C" void* realloc(void* p, size_t n) {
  if (g_count_allocs.load(std::memory_order_relaxed)) g_allocs.fetch_add(1, std::memory_order_relaxed);
  return __libc_realloc(p, n);
}
#endif

namespace g1::policy {
namespace {

using nlohmann::json;
using testing::OnnxBuilder;

constexpr int kObs = 96;  // 6 terms x 1 frame

// actions_i = tanh(0.5 obs_i + 0.01 i): a Gemm (W [29, 96] with W[i][i] = 0.5) then Tanh.
std::string DiagonalTanhModel(const std::string& in_name = "obs") {
  OnnxBuilder b(kObs, 29, 17, in_name);
  std::vector<float> w(29 * kObs, 0.0f), bias(29);
  for (int i = 0; i < 29; ++i) {
    w[i * kObs + i] = 0.5f;
    bias[i] = 0.01f * i;
  }
  b.Init("W", {29, kObs}, w);
  b.Init("b", {29}, bias);
  OnnxBuilder::AttrInt(b.Node("Gemm", {in_name, "W", "b"}, "h"), "transB", 1);
  b.Node("Tanh", {"h"}, "actions");
  return b.Bytes();
}

json BundleWithSelftest(double perturb = 0.0) {
  json j = testing::ValidBundleJson(/*history=*/1);
  std::vector<double> obs(kObs), act(29);
  for (int k = 0; k < kObs; ++k) obs[k] = static_cast<float>(std::sin(k));
  for (int i = 0; i < 29; ++i) act[i] = std::tanh(0.5 * static_cast<float>(obs[i]) + 0.01 * i);
  act[3] += perturb;
  j["selftest"]["obs"] = obs;
  j["selftest"]["actions"] = act;
  return j;
}

std::string RunnerError(const json& j, const std::string& onnx) {
  const std::string dir = testing::MakeTempDir();
  testing::WriteBundleDir(dir, j, onnx);
  try {
    PolicyRunner runner(common::LoadBundle(dir));
  } catch (const common::BundleError& e) {
    return e.what();
  }
  return "";
}

TEST(PolicyRunner, SelftestPassesAndRunMatchesHandComputed) {
  const std::string dir = testing::MakeTempDir();
  testing::WriteBundleDir(dir, BundleWithSelftest(), DiagonalTanhModel());
  PolicyRunner runner(common::LoadBundle(dir));
  EXPECT_EQ(runner.obs_dim(), kObs);
  EXPECT_EQ(runner.action_dim(), 29);
  EXPECT_LE(runner.selftest_max_error(), 1e-6f);
  std::vector<float> obs(kObs), act(29);
  for (int k = 0; k < kObs; ++k) obs[k] = 0.1f * k - 3.0f;
  runner.Run(obs.data(), act.data());
  for (int i = 0; i < 29; ++i) EXPECT_NEAR(act[i], std::tanh(0.5 * obs[i] + 0.01 * i), 1e-6) << i;
}

TEST(PolicyRunner, BadSelftestRefusesToStart) {
  EXPECT_EQ(RunnerError(BundleWithSelftest(5e-6), DiagonalTanhModel()), "");
  const std::string what = RunnerError(BundleWithSelftest(1e-4), DiagonalTanhModel());
  EXPECT_EQ(what.rfind("bundle.json: selftest.actions: policy.onnx evaluated here differs from onnxruntime", 0), 0u) << what;
  EXPECT_NE(what.find("at action 3"), std::string::npos) << what;
}

TEST(PolicyRunner, OnnxIoMismatchWithBundleRefuses) {
  EXPECT_EQ(RunnerError(BundleWithSelftest(), DiagonalTanhModel("x")), "policy.onnx: input name is 'x', expected 'obs'");
  json j = BundleWithSelftest();
  j["onnx"]["output_name"] = "mu";
  EXPECT_EQ(RunnerError(j, DiagonalTanhModel()), "policy.onnx: output name is 'actions', expected 'mu'");
}

TEST(PolicyRunner, UnsupportedOperatorRefusesToStart) {
  OnnxBuilder b(kObs, 29);
  b.Init("W", {kObs, 29}, std::vector<float>(kObs * 29, 0.01f));
  b.Node("MatMul", {"obs", "W"}, "h");
  b.Node("Softplus", {"h"}, "actions");
  const std::string what = RunnerError(BundleWithSelftest(), b.Bytes());
  EXPECT_EQ(what, "policy.onnx: node 1 'Softplus_2' (Softplus): unsupported operator Softplus");
}

TEST(PolicyRunner, CorruptOnnxWithMatchingShaRefuses) {
  std::string bytes = DiagonalTanhModel();
  bytes.resize(bytes.size() / 3);
  const std::string what = RunnerError(BundleWithSelftest(), bytes);  // sha256 updated to the truncated bytes
  EXPECT_EQ(what.rfind("policy.onnx: ", 0), 0u) << what;
}

TEST(PolicyRunner, RunAndBuildDoNotAllocate) {
  const std::string dir = testing::MakeTempDir();
  json j = testing::ValidBundleJson(4);
  testing::WriteBundleDir(dir, j, std::string());
  // A 384 -> 64 -> 29 MLP with a normalizer and broadcasting, as the exporter writes it.
  OnnxBuilder b(384, 29);
  b.Init("mean", {1, 384}, std::vector<float>(384, 0.1f));
  b.Init("std", {1, 384}, std::vector<float>(384, 2.0f));
  b.Init("W0", {64, 384}, std::vector<float>(64 * 384, 0.001f));
  b.Init("b0", {64}, std::vector<float>(64, 0.1f));
  b.Init("W1", {29, 64}, std::vector<float>(29 * 64, 0.01f));
  b.Init("b1", {29}, std::vector<float>(29, 0.0f));
  b.Node("Sub", {"obs", "mean"}, "c");
  b.Node("Div", {"c", "std"}, "x");
  OnnxBuilder::AttrInt(b.Node("Gemm", {"x", "W0", "b0"}, "h"), "transB", 1);
  b.Node("Elu", {"h"}, "e");
  OnnxBuilder::AttrInt(b.Node("Gemm", {"e", "W1", "b1"}, "actions"), "transB", 1);
  auto model = OnnxModel::FromBytes(b.Bytes(), OnnxIo{"obs", "actions", 384, 29}, "policy.onnx");
  testing::WriteBundleDir(dir, j, b.Bytes());
  {
    // A NaN in the observation reaches every action (the FSM's NaN check relies on it).
    std::vector<float> bad(384, 0.3f), out(29);
    bad[100] = NAN;
    model->Run(bad.data(), out.data());
    for (int i = 0; i < 29; ++i) EXPECT_TRUE(std::isnan(out[i])) << i;
  }
  ObservationBuilder builder(common::LoadBundle(dir));

  std::vector<float> obs(384, 0.3f), act(29);
  RobotState s{};
  s.imu_quat_wxyz[0] = 1.0f;
  const float cmd[3] = {0.5f, 0.0f, 0.0f};
  model->Run(obs.data(), act.data());
#ifndef G1_COUNT_ALLOCS
  GTEST_SKIP() << "allocation counting is off under AddressSanitizer (it owns malloc)";
#endif
  g_allocs = 0;
  g_count_allocs = true;
  builder.Reset();
  for (int i = 0; i < 1000; ++i) {
    builder.Build(s, cmd, act.data(), obs.data());
    model->Run(obs.data(), act.data());
  }
  g_count_allocs = false;
  EXPECT_EQ(g_allocs.load(), 0);
  // The counter works: a vector allocates.
  g_count_allocs = true;
  std::vector<float>* v = new std::vector<float>(100);
  g_count_allocs = false;
  delete v;
  EXPECT_GE(g_allocs.load(), 1);
}

}  // namespace
}  // namespace g1::policy
