#include "operator_input.h"

#include <cmath>
#include <cstdio>

#include "transition_table.h"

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
    case 'f': {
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
  return common::DecodeTerminalKeys(bytes, n, keys_out, max_keys);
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

bool IsHelpKey(int key) { return key == 'h' || key == '?'; }

std::string UnboundKeyHint(int key) {
  if (const common::KeyBinding* b = common::FindKey(common::kSimKeys, key)) {
    return std::string("'") + static_cast<char>(key) + "' is a g1_sim key (" + b->action +
           "): g1_fsm ignores it; type it in the g1_sim terminal or viewer (Caps Lock on?)";
  }
  if (key >= 0x21 && key < 0x7f) {
    return std::string("'") + static_cast<char>(key) + "' does nothing in g1_fsm (h: keys)";
  }
  return "";
}

namespace {

// The key that fires each operator event (the transition table's events).
const char* KeyOf(Event e) {
  switch (e) {
    case Event::kRequestPassive: return "1";
    case Event::kRequestStand: return "2";
    case Event::kRequestPolicy: return "3";
    case Event::kRequestFastEnter: return "f";
    default: return nullptr;
  }
}

}  // namespace

std::string RefusalHint(FsmState from, FsmState asked, RefuseReason reason) {
  const std::string in = std::string("in ") + StateName(from) + ": ";
  if (reason == RefuseReason::kNoState) {
    return in + "no fresh low state; is g1_sim (or the robot) running and publishing G1_LOW_STATE "
                "in the same network namespace (scripts/netns.sh)?";
  }
  // Breadth-first over the operator events of the table; FAST's exit ramp counts as reaching
  // POLICY (the ramp ends there by itself).
  struct Step {
    FsmState prev;
    Event event;
    bool seen;
  };
  Step steps[kNumStates + 1] = {};
  auto at = [&](FsmState s) -> Step& { return steps[static_cast<int>(s)]; };
  FsmState queue[kNumStates];
  int head = 0, tail = 0;
  queue[tail++] = from;
  at(from).seen = true;
  while (head < tail && !at(asked).seen) {
    const FsmState s = queue[head++];
    for (Event e : kAllEvents) {
      if (!KeyOf(e)) continue;
      const Transition& t = LookupTransition(s, e);
      FsmState to = s;
      if (t.outcome == Outcome::kTransition) to = t.to;
      if (t.outcome == Outcome::kStartFastExit) to = FsmState::kPolicy;
      if (to == s || at(to).seen) continue;
      at(to) = {s, e, true};
      queue[tail++] = to;
    }
  }
  if (!at(asked).seen || asked == from) {
    return in + std::string(StateName(asked)) + " cannot be reached with a key; x e-stops, 1 after it";
  }
  std::string path;
  for (FsmState s = asked; s != from; s = at(s).prev) {
    const Step& st = at(s);
    std::string step = std::string(KeyOf(st.event)) + " for " + StateName(s);
    if (st.prev == FsmState::kFast && s == FsmState::kPolicy) {
      step = std::string(KeyOf(st.event)) + " to ramp back to POLICY";
    }
    path = path.empty() ? step : step + ", then " + path;
  }
  return in + "press " + path;
}

std::string KeyHelp() {
  std::string line = "keys:";
  for (const common::KeyBinding& b : common::kFsmKeys) {
    if (b.key == 'X' || b.key == '?') continue;  // folded into x/X/Esc and h/?
    line += std::string(" ") + b.label + " " + b.brief + " |";
  }
  return line + " Ctrl-C quit; g1_sim keys are Shift+letter";
}

std::string KeyHelpBlock() {
  std::string block;
  for (const common::KeyBinding& b : common::kFsmKeys) {
    if (b.key == 'X' || b.key == '?') continue;
    char row[160];
    std::snprintf(row, sizeof(row), "  %-9s %s\n", b.label, b.action);
    block += row;
  }
  block += "  Ctrl-C    quit (one damping command first)\n";
  char steps[256];
  std::snprintf(steps, sizeof(steps),
                "One step: vx %g m/s, vy %g m/s, yaw rate %g rad/s; set points saturate at the\n"
                "active mode's range (bundle.json commands.normal / commands.fast).\n",
                kKeyStepVx, kKeyStepVy, kKeyStepWz);
  block += steps;
  block += "g1_sim's keys are Shift+letter (";
  for (const common::KeyBinding& b : common::kSimKeys) block += b.label;
  block += "): typed into g1_fsm they are named and ignored.\n";
  return block;
}

}  // namespace g1::fsm
