// Builds the policy observation from the robot's low state, as the Python env does
// (term definitions in docs/bundle.md; the same names as sdamp/envs/observations.py).
//
// Built once from the bundle's terms (per-term scale and clip, frame_major or term_major
// history). Build() is the 50 Hz call: no allocation. The history is a ring of frames owned
// by the builder; Reset() makes the next Build() fill every history slot with its frame (the
// env does the same at reset; the FSM calls Reset() on entering POLICY).
//
// The gait clock ("gait_phase": sin, cos of 2 pi p) starts at phase p = 0 on the first Build()
// after Reset() and moves by policy_dt_s / period(cmd) after each Build(), the period of that
// Build()'s command: period_s, or with the bundle's period_fast_s the schedule of
// sdamp.envs.observations.clock_period (linear in |v_cmd,xy| between period_speeds_mps). With a
// fixed period p = frac(k * policy_dt_s / period_s) for the k-th Build() up to rounding, as the
// env counts episode steps.
#pragma once

#include <array>
#include <vector>

#include "bundle.h"

namespace g1::policy {

// One low-state sample, arrays in MOTOR order (LCM low_state_t layout).
struct RobotState {
  float q[common::kNumJoints];   // rad
  float dq[common::kNumJoints];  // rad/s
  float imu_quat_wxyz[4];        // pelvis orientation, body to world, w x y z (normalized here)
  float imu_gyro_b[3];           // pelvis angular velocity, body frame, rad/s
};

class ObservationBuilder {
 public:
  // Throws g1::common::BundleError if a term is unknown or its dim is wrong.
  explicit ObservationBuilder(const common::Bundle& bundle);

  int dim() const { return dim_; }

  // The next Build() fills every history slot with its frame.
  void Reset();
  // Reset() then Build(): every slot holds the current frame; writes obs_out [dim()].
  void Reset(const RobotState& state, const float cmd[3], const float* last_action,
             float* obs_out);

  // state: motor order. cmd: vx (m/s), vy (m/s), wz (rad/s), body frame.
  // last_action: [29] raw previous policy action in joint_names order, or nullptr for zeros.
  // Pushes the frame into the history and writes obs_out [dim()].
  void Build(const RobotState& state, const float cmd[3], const float* last_action,
             float* obs_out);

  // Writes the current frame's values (scaled and clipped, no history) to frame_out
  // [frame_dim()], with the gait clock at the next Build()'s time; does not touch the history.
  void Frame(const RobotState& state, const float cmd[3], const float* last_action,
             float* frame_out) const;
  int frame_dim() const { return frame_dim_; }

 private:
  enum class Kind { kBaseAngVel, kProjectedGravity, kVelocityCommands, kJointPosRel, kJointVel,
                    kLastAction, kGaitPhase };
  struct Term {
    Kind kind;
    int dim;
    int frame_offset;  // offset inside one frame
    int history_length;
    int obs_offset;    // term_major: start of this term's block
    std::vector<float> scale;
    bool has_clip;
    float clip;
  };

  // The clock's period under command cmd (docs/bundle.md, gait_phase), s.
  double ClockPeriod(const float cmd[3]) const;

  std::vector<Term> terms_;
  common::HistoryLayout layout_;
  int frame_dim_ = 0;
  int dim_ = 0;
  int max_history_ = 1;
  std::array<int, common::kNumJoints> motor_index_{};
  std::array<float, common::kNumJoints> default_pos_{};
  std::vector<float> ring_;  // [max_history_ * frame_dim_], ring of frames
  int newest_ = -1;          // slot of the newest frame, -1 = empty (next Build fills all)
  double policy_dt_s_ = 0.0;
  double period_s_ = 0.0;          // the gait clock (0: no gait_phase term)
  double period_fast_s_ = 0.0;     // 0: a fixed period
  double period_speed_lo_mps_ = 0.0;
  double period_speed_hi_mps_ = 0.0;
  double phase_ = 0.0;       // the gait clock's phase at the next Build(), [0, 1)
};

}  // namespace g1::policy
