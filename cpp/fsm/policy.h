// The policy as g1_fsm's core sees it: robot state + command in, 29 raw actions out.
//
// OnnxPolicy is the deploy implementation (the bundle's ObservationBuilder and PolicyRunner,
// the previous raw action kept as the last_action term). The core takes the interface so its
// tests can drive it with a known action sequence without an ONNX file.
#pragma once

#include <array>
#include <memory>
#include <vector>

#include "bundle.h"
#include "fsm_types.h"
#include "observation_builder.h"
#include "policy_runner.h"

namespace g1::fsm {

class Policy {
 public:
  virtual ~Policy() = default;
  // Called on entering POLICY from a non-policy state: the next Step() starts a new history
  // (every slot filled with the current frame) and the previous action is zero.
  virtual void Reset() = 0;
  // state: motor order. cmd: vx, vy (m/s), wz (rad/s), body frame. actions_out: [29] raw
  // actions in joint_names order. 50 Hz; must not allocate; may throw std::exception.
  virtual void Step(const policy::RobotState& state, const float cmd[3], float* actions_out) = 0;
};

class OnnxPolicy : public Policy {
 public:
  // Throws g1::common::BundleError (bad ONNX, failed selftest, unknown term).
  explicit OnnxPolicy(const common::Bundle& bundle);
  void Reset() override;
  void Step(const policy::RobotState& state, const float cmd[3], float* actions_out) override;
  float selftest_max_error() const { return runner_.selftest_max_error(); }

 private:
  policy::ObservationBuilder builder_;
  policy::PolicyRunner runner_;
  std::vector<float> obs_;
  std::array<float, kNumJoints> last_action_{};
  bool fresh_ = true;
};

}  // namespace g1::fsm
