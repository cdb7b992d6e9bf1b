// The one transition table of g1_fsm: for every (state, event) pair, what happens.
//
// Every pair of kAllStates x kAllEvents has exactly one row (checked by the tests), so a
// request is either acted on or refused (and reported in fsm_status_t), never dropped.
// Guards are part of the row: kFreshState means the request is refused with
// RefuseReason::kNoState unless a finite low state newer than the stale limit is held.
#pragma once

#include <vector>

#include "fsm_types.h"

namespace g1::fsm {

enum class Event : int8_t {
  kRequestPassive,    // operator: key 1, operator_t STATE_PASSIVE
  kRequestStand,      // operator: key 2, STATE_STAND
  kRequestPolicy,     // operator: key 3, STATE_POLICY (in FAST: leave fast mode)
  kRequestFastEnter,  // operator: key f in POLICY, FAST_ENTER
  kRequestFastLeave,  // operator: key f in FAST, FAST_LEAVE
  kEstop,             // operator: key x / Esc, estop, STATE_DAMP
  kFault,             // safety: stale or non-finite state, bad action, policy error, not upright
  kFastRampDone,      // internal: FAST's exit ramp reached the normal range
};
inline constexpr int kNumEvents = 8;
inline constexpr Event kAllEvents[kNumEvents] = {
    Event::kRequestPassive, Event::kRequestStand,    Event::kRequestPolicy,
    Event::kRequestFastEnter, Event::kRequestFastLeave, Event::kEstop,
    Event::kFault,          Event::kFastRampDone};
const char* EventName(Event e);
// The state an operator event asks for (fsm_status_t last_refused_state); kFast for the
// fast-mode requests.
FsmState RequestedState(Event e);

enum class Outcome : int8_t {
  kTransition,      // OnExit(from), OnEnter(to)
  kNoChange,        // accepted, nothing to do (e.g. asking for the current state)
  kStartFastExit,   // FAST: ramp the command into the normal range, then kFastRampDone
  kCancelFastExit,  // FAST: stop a running exit ramp, stay fast
  kRefused,         // reported in fsm_status_t
};

enum class Guard : int8_t { kNone, kFreshState };

struct Transition {
  FsmState from;
  Event event;
  Outcome outcome;
  FsmState to;  // == from unless outcome is kTransition
  Guard guard;
};

// All kNumStates * kNumEvents rows.
const std::vector<Transition>& TransitionTable();
// The row of (from, event). Never fails: the table is complete.
const Transition& LookupTransition(FsmState from, Event event);

}  // namespace g1::fsm
