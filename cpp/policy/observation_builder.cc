#include "observation_builder.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>

#include "quat.h"

namespace g1::policy {

ObservationBuilder::ObservationBuilder(const common::Bundle& bundle)
    : layout_(bundle.observation.history_layout),
      motor_index_(bundle.motor_index),
      policy_dt_s_(bundle.timing.policy_dt_s) {
  for (int i = 0; i < common::kNumJoints; ++i) default_pos_[i] = static_cast<float>(bundle.joints.default_pos[i]);
  int offset = 0;
  for (size_t t = 0; t < bundle.observation.terms.size(); ++t) {
    const common::ObsTerm& src = bundle.observation.terms[t];
    const std::string field = "bundle.json: observation.terms[" + std::to_string(t) + "]";
    Term term{};
    if (src.name == "base_ang_vel") {
      term.kind = Kind::kBaseAngVel;
    } else if (src.name == "projected_gravity") {
      term.kind = Kind::kProjectedGravity;
    } else if (src.name == "velocity_commands") {
      term.kind = Kind::kVelocityCommands;
    } else if (src.name == "joint_pos_rel") {
      term.kind = Kind::kJointPosRel;
    } else if (src.name == "joint_vel") {
      term.kind = Kind::kJointVel;
    } else if (src.name == "last_action") {
      term.kind = Kind::kLastAction;
    } else if (src.name == "gait_phase") {
      term.kind = Kind::kGaitPhase;
      if (!(src.period_s > 0.0)) throw common::BundleError(field + ".period_s: expected > 0");
      if (src.period_fast_s < 0.0 ||
          (src.period_fast_s > 0.0 && !(0.0 <= src.period_speed_lo_mps && src.period_speed_lo_mps < src.period_speed_hi_mps))) {
        throw common::BundleError(field + ".period_speeds_mps: expected 0 <= low < high");
      }
      period_s_ = src.period_s;
      period_fast_s_ = src.period_fast_s;
      period_speed_lo_mps_ = src.period_speed_lo_mps;
      period_speed_hi_mps_ = src.period_speed_hi_mps;
    } else {
      throw common::BundleError(field + ".name: unknown observation term \"" + src.name + "\"");
    }
    if (src.dim != common::KnownObsTermDim(src.name) || static_cast<int>(src.scale.size()) != src.dim) {
      throw common::BundleError(field + ".dim: wrong dim for \"" + src.name + "\"");
    }
    if (src.history_length < 1) throw common::BundleError(field + ".history_length: expected >= 1");
    term.dim = src.dim;
    term.frame_offset = offset;
    term.history_length = src.history_length;
    term.scale = src.scale;
    term.has_clip = src.clip.has_value();
    term.clip = src.clip.value_or(0.0f);
    offset += src.dim;
    max_history_ = std::max(max_history_, src.history_length);
    terms_.push_back(std::move(term));
  }
  frame_dim_ = offset;
  int obs_offset = 0;
  for (Term& term : terms_) {
    term.obs_offset = obs_offset;
    obs_offset += term.dim * term.history_length;
  }
  dim_ = obs_offset;
  if (layout_ == common::HistoryLayout::kFrameMajor) {
    for (const Term& term : terms_) {
      if (term.history_length != max_history_) {
        throw common::BundleError("bundle.json: observation.terms: frame_major needs one history length for all terms");
      }
    }
  }
  if (dim_ != bundle.observation.dim) {
    throw common::BundleError("bundle.json: observation.dim: expected " + std::to_string(dim_));
  }
  ring_.assign(static_cast<size_t>(max_history_) * frame_dim_, 0.0f);
}

void ObservationBuilder::Frame(const RobotState& s, const float cmd[3], const float* last_action,
                               float* frame) const {
  for (const Term& term : terms_) {
    float* out = frame + term.frame_offset;
    switch (term.kind) {
      case Kind::kBaseAngVel:
        for (int k = 0; k < 3; ++k) out[k] = s.imu_gyro_b[k];
        break;
      case Kind::kProjectedGravity:
        common::ProjectedGravity(s.imu_quat_wxyz, out);
        break;
      case Kind::kVelocityCommands:
        for (int k = 0; k < 3; ++k) out[k] = cmd[k];
        break;
      case Kind::kJointPosRel:
        for (int i = 0; i < common::kNumJoints; ++i) out[i] = s.q[motor_index_[i]] - default_pos_[i];
        break;
      case Kind::kJointVel:
        for (int i = 0; i < common::kNumJoints; ++i) out[i] = s.dq[motor_index_[i]];
        break;
      case Kind::kLastAction:
        for (int i = 0; i < common::kNumJoints; ++i) out[i] = last_action != nullptr ? last_action[i] : 0.0f;
        break;
      case Kind::kGaitPhase: {
        const double a = 2.0 * M_PI * phase_;
        out[0] = static_cast<float>(std::sin(a));
        out[1] = static_cast<float>(std::cos(a));
        break;
      }
    }
    for (int k = 0; k < term.dim; ++k) {
      float v = out[k] * term.scale[k];
      if (term.has_clip) v = std::min(std::max(v, -term.clip), term.clip);
      out[k] = v;
    }
  }
}

double ObservationBuilder::ClockPeriod(const float cmd[3]) const {
  // Same double arithmetic as sdamp.envs.observations.clock_period.
  if (!(period_fast_s_ > 0.0)) return period_s_;
  const double speed = std::hypot(static_cast<double>(cmd[0]), static_cast<double>(cmd[1]));
  const double u = std::min(std::max((speed - period_speed_lo_mps_) / (period_speed_hi_mps_ - period_speed_lo_mps_), 0.0), 1.0);
  return period_s_ + u * (period_fast_s_ - period_s_);
}

void ObservationBuilder::Reset() {
  newest_ = -1;
  phase_ = 0.0;
}

void ObservationBuilder::Reset(const RobotState& state, const float cmd[3], const float* last_action,
                               float* obs_out) {
  Reset();
  Build(state, cmd, last_action, obs_out);
}

void ObservationBuilder::Build(const RobotState& state, const float cmd[3], const float* last_action,
                               float* obs_out) {
  const size_t fd = static_cast<size_t>(frame_dim_);
  if (newest_ < 0) {
    Frame(state, cmd, last_action, ring_.data());
    for (int h = 1; h < max_history_; ++h) std::memcpy(ring_.data() + h * fd, ring_.data(), sizeof(float) * fd);
    newest_ = 0;
  } else {
    newest_ = (newest_ + 1) % max_history_;
    Frame(state, cmd, last_action, ring_.data() + newest_ * fd);
  }
  // Slot of the frame `age` steps old (age 0 = newest).
  auto slot = [&](int age) { return ring_.data() + ((newest_ - age + max_history_) % max_history_) * fd; };
  if (layout_ == common::HistoryLayout::kFrameMajor) {
    for (int h = 0; h < max_history_; ++h) {
      std::memcpy(obs_out + h * fd, slot(max_history_ - 1 - h), sizeof(float) * fd);
    }
  } else {
    for (const Term& term : terms_) {
      float* out = obs_out + term.obs_offset;
      for (int h = 0; h < term.history_length; ++h) {
        std::memcpy(out + h * term.dim, slot(term.history_length - 1 - h) + term.frame_offset, sizeof(float) * term.dim);
      }
    }
  }
  // Same double arithmetic as sdamp.envs.observations.clock_advance: frac(p + dt / period(cmd)).
  if (period_s_ > 0.0) phase_ = std::fmod(phase_ + policy_dt_s_ / ClockPeriod(cmd), 1.0);
}

}  // namespace g1::policy
