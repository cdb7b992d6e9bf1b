// g1_policy_bench BUNDLE_DIR [--iters N]: times PolicyRunner::Run and ObservationBuilder::Build
// on one observation at a time (the 50 Hz path) and prints one JSON line:
//   {"runner_us": ..., "builder_us": ..., "iters": N}
// Exit status 2 on a bad bundle or bad arguments.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include "bundle.h"
#include "observation_builder.h"
#include "policy_runner.h"

namespace {

int Usage() {
  std::fprintf(stderr, "usage: g1_policy_bench BUNDLE_DIR [--iters N]\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) return Usage();
  std::string dir = argv[1];
  if (dir == "--help" || dir == "-h") {
    std::printf("usage: g1_policy_bench BUNDLE_DIR [--iters N]\n");
    return 0;
  }
  long iters = 20000;
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--iters" && i + 1 < argc) {
      char* end = nullptr;
      iters = std::strtol(argv[++i], &end, 10);
      if (end == nullptr || *end != '\0' || iters < 1) return Usage();
    } else {
      return Usage();
    }
  }
  try {
    const g1::common::Bundle bundle = g1::common::LoadBundle(dir);
    g1::policy::PolicyRunner runner(bundle);
    g1::policy::ObservationBuilder builder(bundle);
    std::mt19937 rng(0);
    std::normal_distribution<float> normal(0.0f, 1.0f);
    const int n_obs = 64;
    std::vector<float> obs(static_cast<size_t>(n_obs) * runner.obs_dim());
    for (float& x : obs) x = normal(rng);
    std::vector<float> actions(runner.action_dim());
    float sink = 0.0f;
    for (int i = 0; i < 1000; ++i) runner.Run(obs.data() + (i % n_obs) * runner.obs_dim(), actions.data());
    const auto t0 = std::chrono::steady_clock::now();
    for (long i = 0; i < iters; ++i) {
      runner.Run(obs.data() + (i % n_obs) * runner.obs_dim(), actions.data());
      sink += actions[0];
    }
    const auto t1 = std::chrono::steady_clock::now();

    g1::policy::RobotState state{};
    for (int i = 0; i < g1::common::kNumJoints; ++i) {
      state.q[i] = normal(rng);
      state.dq[i] = normal(rng);
    }
    state.imu_quat_wxyz[0] = 1.0f;
    const float cmd[3] = {0.5f, 0.0f, 0.1f};
    std::vector<float> out(builder.dim());
    builder.Reset();
    const auto t2 = std::chrono::steady_clock::now();
    for (long i = 0; i < iters; ++i) {
      state.q[i % g1::common::kNumJoints] += 1e-6f;
      builder.Build(state, cmd, actions.data(), out.data());
      sink += out[0];
    }
    const auto t3 = std::chrono::steady_clock::now();
    const double run_us = std::chrono::duration<double, std::micro>(t1 - t0).count() / iters;
    const double build_us = std::chrono::duration<double, std::micro>(t3 - t2).count() / iters;
    std::printf("{\"runner_us\": %.17g, \"builder_us\": %.17g, \"iters\": %ld, \"sink\": %.9g}\n", run_us, build_us,
                iters, static_cast<double>(sink));
  } catch (const g1::common::BundleError& e) {
    std::fprintf(stderr, "g1_policy_bench: %s\n", e.what());
    return 2;
  }
  return 0;
}
