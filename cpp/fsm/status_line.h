// The operator's one-line view of g1_fsm (keyboard mode: redrawn in place at <= 10 Hz on the
// terminal; without one, the same line every few seconds on stderr). Pure formatting: no
// LCM, no terminal; cpp/fsm/fsm_main.cc feeds it once per tick and decides when to draw.
#pragma once

#include <cstdint>
#include <string>

#include "fsm.h"
#include "tick_timer.h"

namespace g1::fsm {

// The base speed as measured, for display only (the FSM never reads it). The low state carries
// no base velocity, so on g1_sim it is G1_SIM_TRUTH's (the robot has no such channel: invalid).
struct MeasuredSpeed {
  bool valid = false;
  float vx = 0.0f;  // m/s, forward, in the pelvis' heading frame (yaw only)
  float vy = 0.0f;  // m/s, left, heading frame
  float wz = 0.0f;  // rad/s, pelvis angular velocity about its body z
  double sim_time_s = 0.0;  // plant time of the sample, s
};

struct StatusLineInput {
  FsmStatus status;
  Velocity set_point;      // operator target (before clamp and rate limit)
  TickTiming timing;
  int64_t nominal_period_us = 0;
  int64_t dropped = 0;     // undecodable messages on any channel
  MeasuredSpeed measured;
};


// The status line, without a newline. Fields, in order: state and its flags (fast, ramp), the
// set point and the command given to the policy (vx vy wz), the measured speed, faults, tick
// count and timing (period, latency, low state age, overruns), refusals and drops.
// Shape: "POLICY fast- ramp- | set +0.50 +0.00 +0.00 | cmd +0.42 +0.00 +0.00 | meas +0.40 -0.02
// +0.01 t=12.3s | faults none | tick 617 20.0/20ms lat 0.31ms age 2ms ovr 0" (about 140 columns).
std::string FormatStatusLine(const StatusLineInput& in);

}  // namespace g1::fsm
