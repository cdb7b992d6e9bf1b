#include "operator_input.h"

#include <cmath>

namespace g1::fsm {

namespace {

OperatorInput Request(StateRequest r) {
  OperatorInput in;
  in.request = r;
  return in;
}

OperatorInput Step(float vx, float vy, float wz) {
  OperatorInput in;
  in.velocity_update = VelocityUpdate::kAdd;
  in.velocity = {vx, vy, wz};
  return in;
}

}  // namespace

OperatorInput KeyToOperatorInput(int key, bool* mapped) {
  *mapped = true;
  switch (key) {
    case '1': return Request(StateRequest::kPassive);
    case '2': return Request(StateRequest::kStand);
    case '3': return Request(StateRequest::kPolicy);
    case 'f':
    case 'F': {
      OperatorInput in;
      in.fast = FastRequest::kToggle;
      return in;
    }
    case 'w':
    case kKeyUp: return Step(kKeyStepVx, 0.0f, 0.0f);
    case 's':
    case kKeyDown: return Step(-kKeyStepVx, 0.0f, 0.0f);
    case 'a': return Step(0.0f, kKeyStepVy, 0.0f);
    case 'd': return Step(0.0f, -kKeyStepVy, 0.0f);
    case 'q':
    case kKeyLeft: return Step(0.0f, 0.0f, kKeyStepWz);
    case 'e':
    case kKeyRight: return Step(0.0f, 0.0f, -kKeyStepWz);
    case ' ': {
      OperatorInput in;
      in.velocity_update = VelocityUpdate::kZero;
      return in;
    }
    case 'x':
    case 'X':
    case kKeyEsc: {
      OperatorInput in;
      in.estop = true;
      return in;
    }
    default: *mapped = false; return OperatorInput{};
  }
}

int DecodeKeys(const unsigned char* bytes, size_t n, int* keys_out, int max_keys) {
  int count = 0;
  size_t i = 0;
  while (i < n && count < max_keys) {
    const unsigned char c = bytes[i];
    if (c != kKeyEsc) {
      keys_out[count++] = c;
      ++i;
      continue;
    }
    if (i + 1 >= n || (bytes[i + 1] != '[' && bytes[i + 1] != 'O')) {
      keys_out[count++] = kKeyEsc;
      ++i;
      continue;
    }
    // CSI / SS3 sequence: parameters then one final byte in 0x40..0x7e.
    size_t j = i + 2;
    while (j < n && !(bytes[j] >= 0x40 && bytes[j] <= 0x7e)) ++j;
    if (j < n) {
      switch (bytes[j]) {
        case 'A': keys_out[count++] = kKeyUp; break;
        case 'B': keys_out[count++] = kKeyDown; break;
        case 'C': keys_out[count++] = kKeyRight; break;
        case 'D': keys_out[count++] = kKeyLeft; break;
        default: break;
      }
    }
    i = j + 1;
  }
  return count;
}

bool OperatorFromFields(int8_t request_state, int8_t fast_mode, float vx, float vy, float wz,
                        bool estop, OperatorInput* out) {
  if (estop || request_state == 5) {
    *out = OperatorInput{};
    out->estop = true;
    return true;
  }
  OperatorInput in;
  switch (request_state) {
    case 0: in.request = StateRequest::kNone; break;
    case 1: in.request = StateRequest::kPassive; break;
    case 2: in.request = StateRequest::kStand; break;
    case 3: in.request = StateRequest::kPolicy; break;
    default: return false;
  }
  switch (fast_mode) {
    case -1: in.fast = FastRequest::kNoChange; break;
    case 0: in.fast = FastRequest::kLeave; break;
    case 1: in.fast = FastRequest::kEnter; break;
    default: return false;
  }
  if (!std::isfinite(vx) || !std::isfinite(vy) || !std::isfinite(wz)) return false;
  in.velocity_update = VelocityUpdate::kSet;
  in.velocity = {vx, vy, wz};
  *out = in;
  return true;
}

const char* KeyHelp() {
  return "keys: 1 passive | 2 stand | 3 policy | f fast mode on/off (from POLICY) | "
         "w/s (Up/Down) vx +/-0.1 | a/d vy +/-0.1 | q/e (Left/Right) yaw +/-0.1 | "
         "space zero | x or Esc e-stop | Ctrl-C quit";
}

}  // namespace g1::fsm
