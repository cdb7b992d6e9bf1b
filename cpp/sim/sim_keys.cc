#include "sim_keys.h"

#include <cstdio>

#include "operator_keys.h"

namespace g1::sim {

SimAction KeyToSimAction(int key) {
  switch (key) {
    case 'S': return SimAction::kResetStand;
    case 'P': return SimAction::kResetProne;
    case 'U': return SimAction::kResetSupine;
    case 'D': return SimAction::kResetSide;
    case 'R': return SimAction::kResetFallen;
    case 'I': return SimAction::kPushForward;
    case 'K': return SimAction::kPushBackward;
    case 'J': return SimAction::kPushLeft;
    case 'L': return SimAction::kPushRight;
    case 'G': return SimAction::kBandOn;
    case 'N': return SimAction::kBandLower;
    case 'M': return SimAction::kBandOff;
    case 'C': return SimAction::kToggleFollow;
    case 'O': return SimAction::kToggleContactPoints;
    case 'V': return SimAction::kToggleContactForces;
    case 'Z': return SimAction::kPause;
    case 'A': return SimAction::kStep;
    case 'H': return SimAction::kHelp;
    case 'Q': return SimAction::kQuit;
    default: return SimAction::kNone;
  }
}

std::string SimUnboundKeyHint(int key) {
  if (const common::KeyBinding* b = common::FindKey(common::kFsmKeys, key)) {
    return std::string("'") + static_cast<char>(key) + "' is a g1_fsm key (" + b->label + ": " + b->action +
           "): g1_sim ignores it; type it in g1_fsm's terminal. g1_sim's keys are Shift+letter (H: help)";
  }
  if (key >= 0x21 && key < 0x7f) {
    return std::string("'") + static_cast<char>(key) + "' does nothing in g1_sim (H: help)";
  }
  return "";
}

std::string SimKeyHelp() {
  std::string block = "Keys (terminal or viewer window; Shift+letter, so none of them is a g1_fsm key):\n";
  for (const common::KeyBinding& b : common::kSimKeys) {
    char row[160];
    std::snprintf(row, sizeof(row), "  %-3s %s\n", b.label, b.action);
    block += row;
  }
  block += "g1_fsm's keys (lowercase, digits, space, arrows, Esc) do nothing here; they are named and\n"
           "ignored. Ctrl-C quits.\n";
  return block;
}

}  // namespace g1::sim
