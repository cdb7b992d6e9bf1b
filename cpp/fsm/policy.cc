#include "policy.h"

#include <algorithm>

namespace g1::fsm {

OnnxPolicy::OnnxPolicy(const common::Bundle& bundle)
    : builder_(bundle), runner_(bundle), obs_(static_cast<size_t>(builder_.dim()), 0.0f) {
  if (runner_.obs_dim() != builder_.dim()) {
    throw common::BundleError("bundle.json: observation.dim: the builder gives " +
                              std::to_string(builder_.dim()) + " values, the policy takes " +
                              std::to_string(runner_.obs_dim()));
  }
  if (runner_.action_dim() != kNumJoints) {
    throw common::BundleError("policy.onnx: output dim " + std::to_string(runner_.action_dim()) +
                              ", expected " + std::to_string(kNumJoints));
  }
}

void OnnxPolicy::Reset() {
  fresh_ = true;
  last_action_.fill(0.0f);
}

void OnnxPolicy::Step(const policy::RobotState& state, const float cmd[3], float* actions_out) {
  if (fresh_) {
    builder_.Reset(state, cmd, last_action_.data(), obs_.data());
    fresh_ = false;
  } else {
    builder_.Build(state, cmd, last_action_.data(), obs_.data());
  }
  runner_.Run(obs_.data(), actions_out);
  std::copy(actions_out, actions_out + kNumJoints, last_action_.begin());
}

}  // namespace g1::fsm
