#include "command_shaper.h"

#include <algorithm>
#include <cmath>

namespace g1::fsm {

namespace {

// Within 0.1 % of a step from the goal the command lands on it, so float rounding of the
// accumulated steps cannot leave a stray extra tick a micrometre per second off the goal.
float StepToward(float from, float to, float max_step) {
  if (std::fabs(to - from) <= max_step * 1.001f) return to;
  return from + std::clamp(to - from, -max_step, max_step);
}

}  // namespace

float ClampToRange(float v, const common::Range& r) {
  return std::clamp(v, static_cast<float>(r.lo), static_cast<float>(r.hi));
}

Velocity ClampToRanges(const Velocity& v, const common::CommandRanges& r) {
  return {ClampToRange(v.vx, r.vx), ClampToRange(v.vy, r.vy), ClampToRange(v.wz, r.wz)};
}

bool InRanges(const Velocity& v, const common::CommandRanges& r) {
  return ClampToRange(v.vx, r.vx) == v.vx && ClampToRange(v.vy, r.vy) == v.vy &&
         ClampToRange(v.wz, r.wz) == v.wz;
}

void CommandShaper::AddTarget(const Velocity& step, const common::CommandRanges& range) {
  const Velocity base = ClampToRanges(target_, range);
  target_ = ClampToRanges({base.vx + step.vx, base.vy + step.vy, base.wz + step.wz}, range);
}

const Velocity& CommandShaper::Update(const common::CommandRanges& range, double dt_s) {
  const Velocity goal = ClampToRanges(target_, range);
  const float dt = static_cast<float>(std::max(dt_s, 0.0));
  command_.vx = StepToward(command_.vx, goal.vx, limit_.vx * dt);
  command_.vy = StepToward(command_.vy, goal.vy, limit_.vy * dt);
  command_.wz = StepToward(command_.wz, goal.wz, limit_.wz * dt);
  return command_;
}

}  // namespace g1::fsm
