// The frozen policy of a bundle: policy.onnx evaluated with Eigen (no ONNX Runtime).
//
// Construction (start-up only, may allocate): parses the ONNX file with libonnx's protobuf,
// checks the graph's input/output names and dims against the bundle, rejects any operator
// outside the supported MLP set (the error names it), preallocates every intermediate buffer,
// then re-runs the bundle's selftest pair and refuses (throws) if any action differs from
// Python onnxruntime's by more than kSelftestTolerance. Errors are g1::common::BundleError,
// "policy.onnx: ..." or "bundle.json: selftest.actions: ...".
//
// Run() is the 50 Hz call: no allocation, no lookups, not thread-safe (one caller).
#pragma once

#include <memory>
#include <string>

#include "bundle.h"

namespace g1::policy {

class OnnxModel;

inline constexpr float kSelftestTolerance = 1e-5f;

class PolicyRunner {
 public:
  // Loads bundle.onnx.path; throws g1::common::BundleError.
  explicit PolicyRunner(const common::Bundle& bundle);
  ~PolicyRunner();
  PolicyRunner(PolicyRunner&&) noexcept;
  PolicyRunner& operator=(PolicyRunner&&) noexcept;
  PolicyRunner(const PolicyRunner&) = delete;
  PolicyRunner& operator=(const PolicyRunner&) = delete;

  // obs: [obs_dim()] float32 (the builder's output, normalizer is inside the graph);
  // actions: [action_dim()] raw policy actions in joint_names order.
  void Run(const float* obs, float* actions);

  int obs_dim() const;
  int action_dim() const;
  // Largest |C++ - onnxruntime| over the selftest actions, measured at construction.
  float selftest_max_error() const { return selftest_max_error_; }

 private:
  std::unique_ptr<OnnxModel> model_;
  float selftest_max_error_ = 0.0f;
};

}  // namespace g1::policy
