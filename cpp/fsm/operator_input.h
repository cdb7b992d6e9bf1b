// Operator input: one type for the terminal keyboard and the G1_OPERATOR channel, so both
// feed the same path into Fsm::OnOperator(). The key scheme (and g1_sim's, which shares no key
// with it) is cpp/common/operator_keys.h; docs/fsm.md and the README render it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "fsm_types.h"
#include "operator_keys.h"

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

using common::kKeyDown;
using common::kKeyEsc;
using common::kKeyLeft;
using common::kKeyRight;
using common::kKeyUp;

// The operator input of one key; `mapped` is false for a key that commands nothing (input is
// then empty): unbound keys, and h / ? (help, handled by the terminal loop).
// 1 passive, 2 stand, 3 policy, f fast toggle, w/s (Up/Down) vx +/-, a/d vy +/- (a = left),
// q/e (Left/Right) yaw rate +/- (q = counter-clockwise), space zero, x, X or Esc e-stop.
OperatorInput KeyToOperatorInput(int key, bool* mapped);

// True for the keys that print the key help (h, ?).
bool IsHelpKey(int key);

// For a key g1_fsm does not bind: a line saying what it is (a g1_sim key typed into the wrong
// terminal, or unbound) and where to type it; empty for keys not worth a word (control bytes).
std::string UnboundKeyHint(int key);

// What would work after a refused request: e.g. in DAMP asked for POLICY ->
// "in DAMP: press 1 for PASSIVE, then 3 for POLICY". The key path is the shortest one through
// the transition table; a refusal for want of a low state says so instead.
std::string RefusalHint(FsmState from, FsmState asked, RefuseReason reason);

// common::DecodeTerminalKeys (the shared decoder of terminal bytes).
int DecodeKeys(const unsigned char* bytes, size_t n, int* keys_out, int max_keys);

// operator_t field values (g1lcm constants) -> input. An e-stop (estop true or request_state
// STATE_DAMP) is always taken, as an e-stop alone, whatever the other fields hold: a message
// that asks for damping is never dropped. Otherwise returns false (input untouched) when a
// field is out of its range or a velocity is not finite: the message is dropped and counted.
bool OperatorFromFields(int8_t request_state, int8_t fast_mode, float vx, float vy, float wz,
                        bool estop, OperatorInput* out);

// The key help: one line (for the terminal at start-up and on h), or the --help block (one key
// a line, with g1_sim's keys named as the ones g1_fsm ignores).
std::string KeyHelp();
std::string KeyHelpBlock();

}  // namespace g1::fsm
