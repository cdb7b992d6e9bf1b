// g1_sim's keys (terminal and viewer window): plant actions on Shift + letter only, so that no
// key acts in both g1_sim and g1_fsm (the table: cpp/common/operator_keys.h kSimKeys).
#pragma once

#include <string>

namespace g1::sim {

enum class SimAction {
  kNone,
  kResetStand, kResetProne, kResetSupine, kResetSide, kResetFallen,
  kPushForward, kPushBackward, kPushLeft, kPushRight,
  kBandOn, kBandLower, kBandOff,
  kToggleFollow, kToggleContactPoints, kToggleContactForces,
  kPause, kStep, kHelp, kQuit,
};

// The action of one key code (common::DecodeTerminalKeys codes, or a viewer character).
SimAction KeyToSimAction(int key);

// For a key g1_sim does not bind: what it is (a g1_fsm key typed into the wrong terminal) and
// where it belongs; empty for keys not worth a word.
std::string SimUnboundKeyHint(int key);

// The keys block of --help and of H.
std::string SimKeyHelp();

}  // namespace g1::sim
