// g1_bridge's logic without sockets (tested by tests/cpp/bridge with a driven clock):
// LowState_ (DDS rt/lowstate) -> low_state_t (LCM G1_LOW_STATE) and low_cmd_t (G1_LOW_CMD) ->
// LowCmd_ (rt/lowcmd), the stale-command rule and the counters. docs/robot.md.
//
// Motor order: LCM slot i is LowCmd_/LowState_ slot i (the motor table g1_motor_table.h is
// Unitree's G1 29-DoF joint index order; tests/cpp/bridge checks it against the SDK's names).
// Slots 29-34 are disabled (mode 0, zero gains) in every command. Quaternions are w x y z on
// both sides. Clock: now_us is CLOCK_MONOTONIC microseconds, the clock g1_fsm stamps
// low_cmd_t.utime with (same machine).
#pragma once

#include <array>
#include <cstdint>
#include <utility>

#include "g1_motor_table.h"
#include "g1lcm/low_cmd_t.hpp"
#include "g1lcm/low_state_t.hpp"
#include "hg_wire.h"

namespace g1::bridge {

inline constexpr int kNumMotors = common::kNumMotors;  // 29, slots 0..28
static_assert(kNumMotors <= kNumSlots, "the G1's motors fit the DDS slots");

// --echo-tick (g1_sim --dds --lockstep only, never the robot): LowCmd_.reserve[0] carries the
// tick of the LowState_ the command answers and reserve[1] this marker.
inline constexpr uint32_t kEchoTickMarker = 1;

struct BridgeOptions {
  std::array<float, kNumMotors> default_damping_kd{};  // N m s/rad, motor order (bundle damping.kd)
  int64_t stale_limit_us = 50000;  // a command older than this is never forwarded
  bool echo_tick = false;
};

struct BridgeCounters {
  int64_t states_in = 0;        // LowState_ received
  int64_t states_crc_bad = 0;   // ... with a wrong CRC: dropped
  int64_t states_out = 0;       // low_state_t published (valid ones)
  int64_t states_repeated = 0;  // ... with the tick of the previous one (same seq)
  int64_t cmds_in = 0;          // low_cmd_t received (decodable)
  int64_t cmds_out = 0;         // forwarded as LowCmd_
  int64_t cmds_stale = 0;       // utime older than the limit (or ahead of now by more): dropped
  int64_t cmds_nonfinite = 0;   // a NaN/Inf field: dropped, damping sent instead
  int64_t cmds_before_state = 0;  // before the first valid LowState_: dropped
  int64_t cmds_resent = 0;      // the latest command sent again with a state (still fresh)
  int64_t damping_out = 0;      // damping LowCmd_ sent for want of a fresh command
  int mode_machine = -1;        // of the latest valid LowState_ (-1 none yet)
  int64_t last_tick = -1;
};

// Fills the LCM state from a LowState_: slots 0..28, IMU w x y z, tick, and utime = tick * 1000
// (the source's clock in us: g1_fsm --sync measures staleness in it, as in g1_sim's lockstep).
void ToLcmState(const LowState& s, int64_t seq, g1lcm::low_state_t* out);
// A LowCmd_ from the LCM command: slots 0..28 mode 1 with the five fields, 29..34 disabled,
// mode_pr 0, the given mode_machine, reserve 0, CRC filled.
void ToDdsCmd(const g1lcm::low_cmd_t& c, uint8_t mode_machine, LowCmd* out);
// Damping: slots 0..28 mode 1, kp 0, kd[i], q dq tau 0; 29..34 disabled; CRC filled.
void DampingCmd(const std::array<float, kNumMotors>& kd, uint8_t mode_machine, LowCmd* out);
bool AllFinite(const g1lcm::low_cmd_t& c);

// The hottest of the G1's motors (slots 0..28) in a LowState_: its slot and the higher of its two
// temperature readings (MotorState_.temperature[2], deg C as the robot reports them). Slot 0 at
// its reading when every motor reads the same. For the status line: the shipped policies hold the
// shoulder rolls against the torso (docs/robot.md, the checklist).
std::pair<int, int> HottestMotor(const LowState& s);

class BridgeCore {
 public:
  explicit BridgeCore(const BridgeOptions& options);

  // A LowState_ from DDS. False: dropped (bad CRC). True: *out is the low_state_t to publish
  // (seq +1, or the previous seq when the tick repeats: the same state sent again).
  bool OnLowState(const LowState& s, g1lcm::low_state_t* out);
  // A low_cmd_t from LCM at now_us. True: *out is to be sent (the command, or damping for a
  // non-finite one). False: dropped (before the first valid state, or stale).
  bool OnLowCmd(const g1lcm::low_cmd_t& c, int64_t now_us, LowCmd* out);
  // After each valid state, what to send with it (the SDK's examples write a command every
  // 2 ms, with every state): the latest forwarded command again while its utime is at most
  // stale_limit_us old (kResend), else damping (kDamping: none yet, or the last one is older).
  // kNone before the first valid state.
  enum class StateSend { kNone, kResend, kDamping };
  StateSend OnStateSend(int64_t now_us, LowCmd* out);

  bool have_state() const { return have_state_; }
  const BridgeCounters& counters() const { return counters_; }
  const std::array<float, kNumMotors>& damping_kd() const { return damping_kd_; }

 private:
  BridgeOptions options_;
  BridgeCounters counters_;
  std::array<float, kNumMotors> damping_kd_;
  bool have_state_ = false;
  uint8_t mode_machine_ = 0;
  int64_t seq_ = 0;
  uint32_t last_tick_ = 0;
  bool have_cmd_ = false;
  int64_t last_cmd_utime_us_ = 0;
  LowCmd last_cmd_{};
  // (LCM seq, tick) of the latest states, for --echo-tick.
  static constexpr int kEchoRing = 16;
  std::array<std::pair<int64_t, uint32_t>, kEchoRing> recent_{};
  int recent_count_ = 0;
};

}  // namespace g1::bridge
