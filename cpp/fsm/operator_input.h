// Operator input: one type for the terminal keyboard and the G1_OPERATOR channel, so both
// feed the same path into Fsm::OnOperator(). Key bindings are documented in docs/fsm.md.
#pragma once

#include <cstddef>
#include <cstdint>

#include "fsm_types.h"

namespace g1::fsm {

enum class StateRequest : int8_t { kNone, kPassive, kStand, kPolicy };
enum class FastRequest : int8_t { kNoChange, kEnter, kLeave, kToggle };
enum class VelocityUpdate : int8_t {
  kNone,  // leave the set point
  kSet,   // set point = velocity (G1_OPERATOR: absolute on every message)
  kAdd,   // set point += velocity (keyboard steps), clamped to the active range
  kZero,  // set point = 0 (space)
};

struct OperatorInput {
  StateRequest request = StateRequest::kNone;
  FastRequest fast = FastRequest::kNoChange;
  bool estop = false;  // DAMP from any state; the rest of the input is ignored
  VelocityUpdate velocity_update = VelocityUpdate::kNone;
  Velocity velocity;   // m/s, m/s, rad/s (set point or step)
};

// Keyboard steps of the velocity set point, per key press.
inline constexpr float kKeyStepVx = 0.1f;  // m/s
inline constexpr float kKeyStepVy = 0.1f;  // m/s
inline constexpr float kKeyStepWz = 0.1f;  // rad/s

// Key codes: printable keys are their ASCII value; these are the decoded special keys.
inline constexpr int kKeyEsc = 27;
inline constexpr int kKeyUp = 0x101;
inline constexpr int kKeyDown = 0x102;
inline constexpr int kKeyRight = 0x103;
inline constexpr int kKeyLeft = 0x104;

// The operator input of one key; `mapped` is false for an unbound key (input is then empty).
// 1 passive, 2 stand, 3 policy, f fast toggle, w/s (Up/Down) vx +/-, a/d vy +/- (a = left),
// q/e (Left/Right) yaw rate +/- (q = counter-clockwise), space zero, x or Esc e-stop.
OperatorInput KeyToOperatorInput(int key, bool* mapped);

// Splits raw terminal bytes into key codes: ESC [ A..D (and ESC O A..D) are arrows, other
// escape sequences are consumed and ignored, a lone ESC (end of the read) is kKeyEsc.
// Writes at most max_keys codes to keys_out and returns how many.
int DecodeKeys(const unsigned char* bytes, size_t n, int* keys_out, int max_keys);

// operator_t field values (g1lcm constants) -> input. An e-stop (estop true or request_state
// STATE_DAMP) is always taken, as an e-stop alone, whatever the other fields hold: a message
// that asks for damping is never dropped. Otherwise returns false (input untouched) when a
// field is out of its range or a velocity is not finite: the message is dropped and counted.
bool OperatorFromFields(int8_t request_state, int8_t fast_mode, float vx, float vy, float wz,
                        bool estop, OperatorInput* out);

// The printable key help (for the terminal at start-up).
const char* KeyHelp();

}  // namespace g1::fsm
