#include "policy_runner.h"

#include <cmath>
#include <string>
#include <vector>

#include "onnx_model.h"

namespace g1::policy {

PolicyRunner::PolicyRunner(const common::Bundle& bundle) {
  OnnxIo io;
  io.input_name = bundle.onnx.input_name;
  io.output_name = bundle.onnx.output_name;
  io.input_dim = bundle.onnx.input_dim;
  io.output_dim = bundle.onnx.output_dim;
  // Read as LoadBundle reads it: a regular file inside the bundle directory, size-limited.
  model_ = OnnxModel::FromBytes(
      common::ReadBundleFile(bundle.dir, bundle.onnx.file, common::kBundleOnnxMaxBytes), io, bundle.onnx.file);
  if (static_cast<int>(bundle.selftest.obs.size()) != io.input_dim ||
      static_cast<int>(bundle.selftest.actions.size()) != io.output_dim) {
    throw common::BundleError("bundle.json: selftest: sizes do not match onnx.input_dim/output_dim");
  }
  std::vector<float> actions(io.output_dim);
  model_->Run(bundle.selftest.obs.data(), actions.data());
  float worst = 0.0f;
  int worst_at = 0;
  for (int i = 0; i < io.output_dim; ++i) {
    const float err = std::abs(actions[i] - bundle.selftest.actions[i]);
    if (!(err <= worst) || std::isnan(err)) {
      worst = std::isnan(err) ? INFINITY : err;
      worst_at = i;
    }
  }
  selftest_max_error_ = worst;
  if (!(worst <= kSelftestTolerance)) {
    throw common::BundleError("bundle.json: selftest.actions: policy.onnx evaluated here differs from onnxruntime by " +
                              std::to_string(worst) + " at action " + std::to_string(worst_at) + " (" +
                              std::to_string(actions[worst_at]) + " vs " +
                              std::to_string(bundle.selftest.actions[worst_at]) + "), tolerance 1e-5");
  }
}

PolicyRunner::~PolicyRunner() = default;
PolicyRunner::PolicyRunner(PolicyRunner&&) noexcept = default;
PolicyRunner& PolicyRunner::operator=(PolicyRunner&&) noexcept = default;

void PolicyRunner::Run(const float* obs, float* actions) { model_->Run(obs, actions); }

int PolicyRunner::obs_dim() const { return model_->input_dim(); }
int PolicyRunner::action_dim() const { return model_->output_dim(); }

}  // namespace g1::policy
