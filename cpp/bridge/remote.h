// The robot's wireless remote (LowState_::wireless_remote, 40 bytes) as operator input:
// decoding, and the button table that turns presses into G1_OPERATOR requests (docs/robot.md).
// Pure functions and one small state machine; no DDS, no LCM.
//
// Layout (unitree_sdk2 unitree_joystick.hpp, REMOTE_DATA_RX): bytes 0-1 header; bytes 2-3 the
// button field, little-endian, bit 0 first: R1 L1 Start Select R2 L2 F1 F2 A B X Y Up Right Down
// Left; then little-endian float32 lx (byte 4), rx (8), ry (12), L2 (16), ly (20); 24-39 unused.
#pragma once

#include <cstdint>

#include "hg_wire.h"

namespace g1::bridge {

enum RemoteButton : uint16_t {
  kBtnR1 = 1u << 0, kBtnL1 = 1u << 1, kBtnStart = 1u << 2, kBtnSelect = 1u << 3,
  kBtnR2 = 1u << 4, kBtnL2 = 1u << 5, kBtnF1 = 1u << 6, kBtnF2 = 1u << 7,
  kBtnA = 1u << 8, kBtnB = 1u << 9, kBtnX = 1u << 10, kBtnY = 1u << 11,
  kBtnUp = 1u << 12, kBtnRight = 1u << 13, kBtnDown = 1u << 14, kBtnLeft = 1u << 15,
};

inline constexpr int kRemoteButtonsOffset = 2;
inline constexpr int kRemoteLxOffset = 4;
inline constexpr int kRemoteRxOffset = 8;
inline constexpr int kRemoteRyOffset = 12;
inline constexpr int kRemoteL2Offset = 16;
inline constexpr int kRemoteLyOffset = 20;

struct RemoteSample {
  uint16_t buttons = 0;  // RemoteButton bits
  // Sticks as sent (may be NaN or out of range; RemoteOperator sanitizes): lx, rx right
  // positive, ly, ry up positive, nominally [-1, 1]; l2 the analog trigger.
  float lx = 0, rx = 0, ry = 0, l2 = 0, ly = 0;
};

RemoteSample DecodeRemote(const uint8_t (&bytes)[kRemoteBytes]);
// The inverse, for g1_sim and tests: header 0, unused bytes 0.
void EncodeRemote(const RemoteSample& s, uint8_t (&bytes)[kRemoteBytes]);

// Button combinations, each fires once when it becomes fully held (edge), checked in this order;
// the e-stop is checked first and, while held, nothing else fires.
inline constexpr uint16_t kComboEstop = kBtnL2 | kBtnB;     // DAMP from any state
inline constexpr uint16_t kComboPassive = kBtnL2 | kBtnA;   // PASSIVE (clears DAMP)
inline constexpr uint16_t kComboStand = kBtnL2 | kBtnUp;    // STAND
inline constexpr uint16_t kComboPolicy = kBtnR1 | kBtnA;    // POLICY (from FAST: the exit ramp)
inline constexpr uint16_t kComboFast = kBtnR1 | kBtnX;      // FAST on / off

// Stick dead zone: |stick| below this is 0 (the sticks rest near, not at, zero).
inline constexpr float kStickDeadzone = 0.1f;
// While held, the e-stop and a deflected stick are re-sent at most once per this many ms of the
// robot's tick (50 Hz, g1_fsm's rate; the FSM's operator queue is never flooded).
inline constexpr uint32_t kRemoteRepeatMs = 20;

struct VelocityRange {
  float lo = 0, hi = 0;
};
struct ModeRanges {
  VelocityRange vx, vy, wz;  // m/s, m/s, rad/s (the bundle's commands.normal / commands.fast)
};

// One operator_t's fields (g1lcm constants: request_state REQUEST_NONE 0, PASSIVE 1, STAND 2,
// POLICY 3, DAMP 5; fast_mode FAST_NO_CHANGE -1, FAST_LEAVE 0, FAST_ENTER 1).
struct OperatorRequest {
  int8_t request_state = 0;
  int8_t fast_mode = -1;
  float vx = 0, vy = 0, wz = 0;  // absolute set point, body frame
  bool estop = false;
};

// Turns remote samples into operator requests. The sticks own the set point only while
// deflected: vx = ly, vy = -lx, wz = -rx, each scaled to the active mode's range (positive
// deflection to hi, negative to -lo); NaN/Inf read as 0, values clamped to [-1, 1]. A sample
// publishes (returns true) on a combo edge, while the e-stop is held or a stick is deflected
// (every kRemoteRepeatMs of tick), and once when the sticks return to rest.
class RemoteOperator {
 public:
  RemoteOperator(const ModeRanges& normal, const ModeRanges& fast) : normal_(normal), fast_(fast) {}
  // tick_ms: the robot's LowState_::tick; fsm_fast: g1_fsm's latest fast_mode (FSM status).
  bool Update(const RemoteSample& s, uint32_t tick_ms, bool fsm_fast, OperatorRequest* out);
  int64_t estops() const { return estops_; }
  int64_t requests() const { return requests_; }

 private:
  ModeRanges normal_, fast_;
  uint16_t prev_buttons_ = 0;
  bool have_prev_ = false;
  bool sticks_active_ = false;  // the last published set point was non-zero
  bool have_published_ = false;
  uint32_t last_publish_tick_ = 0;
  int64_t estops_ = 0;
  int64_t requests_ = 0;
};

}  // namespace g1::bridge
