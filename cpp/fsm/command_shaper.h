// The velocity command given to the policy: the operator's set point, clamped to the active
// mode's range (bundle commands.normal / commands.fast), then rate-limited per axis.
#pragma once

#include "bundle.h"
#include "fsm_types.h"
#include "g1_deploy_defaults.h"

namespace g1::fsm {

// Largest change of the command per second: m/s^2, m/s^2, rad/s^2. Defaults: the generated
// g1_deploy_defaults.h (sdamp.robot.deploy.FSM_RATE_LIMIT).
struct RateLimit {
  float vx = common::kFsmRateLimitVx;
  float vy = common::kFsmRateLimitVy;
  float wz = common::kFsmRateLimitWz;
};

float ClampToRange(float v, const common::Range& r);
Velocity ClampToRanges(const Velocity& v, const common::CommandRanges& r);
bool InRanges(const Velocity& v, const common::CommandRanges& r);

class CommandShaper {
 public:
  explicit CommandShaper(RateLimit limit) : limit_(limit) {}

  void SetTarget(const Velocity& v) { target_ = v; }
  // target += step, the result clamped to `range` (so key presses saturate at the limits).
  void AddTarget(const Velocity& step, const common::CommandRanges& range);
  void ZeroTarget() { target_ = Velocity{}; }
  // Command back to zero; the target is kept.
  void ResetCommand() { command_ = Velocity{}; }
  // Target and command to zero.
  void Reset() { target_ = Velocity{}; command_ = Velocity{}; }

  // One control step of dt_s seconds: command moves toward clamp(target, range) by at most
  // limit * dt_s per axis. Returns the new command.
  const Velocity& Update(const common::CommandRanges& range, double dt_s);

  const Velocity& target() const { return target_; }
  const Velocity& command() const { return command_; }

 private:
  RateLimit limit_;
  Velocity target_;
  Velocity command_;
};

}  // namespace g1::fsm
