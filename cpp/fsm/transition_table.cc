#include "transition_table.h"

#include <string>

#include <stdexcept>

namespace g1::fsm {

std::string FaultNames(int32_t bits) {
  if (bits == 0) return "none";
  static constexpr struct {
    int32_t bit;
    const char* name;
  } kNames[] = {
      {kFaultStaleState, "STALE_STATE"}, {kFaultNanState, "NAN_STATE"},
      {kFaultNanAction, "NAN_ACTION"},   {kFaultPolicyError, "POLICY_ERROR"},
      {kFaultEstop, "ESTOP"},            {kFaultNotUpright, "NOT_UPRIGHT"},
      {kFaultFrozenState, "FROZEN_STATE"}, {kFaultOperatorOverflow, "OPERATOR_OVERFLOW"},
  };
  std::string out;
  int32_t left = bits;
  for (const auto& n : kNames) {
    if (bits & n.bit) {
      out += out.empty() ? "" : "|";
      out += n.name;
      left &= ~n.bit;
    }
  }
  for (int b = 0; b < 31; ++b) {
    if (left & (int32_t{1} << b)) {
      out += out.empty() ? "" : "|";
      out += "BIT" + std::to_string(b);
    }
  }
  return out;
}

const char* StateName(FsmState s) {
  switch (s) {
    case FsmState::kPassive: return "PASSIVE";
    case FsmState::kStand: return "STAND";
    case FsmState::kPolicy: return "POLICY";
    case FsmState::kFast: return "FAST";
    case FsmState::kDamp: return "DAMP";
  }
  return "?";
}

const char* EventName(Event e) {
  switch (e) {
    case Event::kRequestPassive: return "request PASSIVE";
    case Event::kRequestStand: return "request STAND";
    case Event::kRequestPolicy: return "request POLICY";
    case Event::kRequestFastEnter: return "request FAST";
    case Event::kRequestFastLeave: return "leave FAST";
    case Event::kEstop: return "e-stop";
    case Event::kFault: return "fault";
    case Event::kFastRampDone: return "fast exit ramp done";
  }
  return "?";
}

FsmState RequestedState(Event e) {
  switch (e) {
    case Event::kRequestPassive: return FsmState::kPassive;
    case Event::kRequestStand: return FsmState::kStand;
    case Event::kRequestPolicy: return FsmState::kPolicy;
    case Event::kRequestFastEnter: return FsmState::kFast;
    case Event::kRequestFastLeave: return FsmState::kPolicy;
    case Event::kEstop: return FsmState::kDamp;
    case Event::kFault: return FsmState::kDamp;
    case Event::kFastRampDone: return FsmState::kPolicy;
  }
  return FsmState::kDamp;
}

namespace {

using E = Event;
using O = Outcome;
using S = FsmState;
using G = Guard;

std::vector<Transition> MakeTable() {
  return {
      // PASSIVE: damping only, the start state.
      {S::kPassive, E::kRequestPassive, O::kNoChange, S::kPassive, G::kNone},
      {S::kPassive, E::kRequestStand, O::kTransition, S::kStand, G::kFreshState},
      // The policy gets up by itself, so it may start from the ground (PASSIVE).
      {S::kPassive, E::kRequestPolicy, O::kTransition, S::kPolicy, G::kFreshState},
      {S::kPassive, E::kRequestFastEnter, O::kRefused, S::kPassive, G::kNone},
      {S::kPassive, E::kRequestFastLeave, O::kNoChange, S::kPassive, G::kNone},
      {S::kPassive, E::kEstop, O::kTransition, S::kDamp, G::kNone},
      {S::kPassive, E::kFault, O::kTransition, S::kDamp, G::kNone},
      {S::kPassive, E::kFastRampDone, O::kNoChange, S::kPassive, G::kNone},
      // STAND: interpolate to the default pose, then hold.
      {S::kStand, E::kRequestPassive, O::kTransition, S::kPassive, G::kNone},
      {S::kStand, E::kRequestStand, O::kNoChange, S::kStand, G::kNone},
      {S::kStand, E::kRequestPolicy, O::kTransition, S::kPolicy, G::kFreshState},
      {S::kStand, E::kRequestFastEnter, O::kRefused, S::kStand, G::kNone},
      {S::kStand, E::kRequestFastLeave, O::kNoChange, S::kStand, G::kNone},
      {S::kStand, E::kEstop, O::kTransition, S::kDamp, G::kNone},
      {S::kStand, E::kFault, O::kTransition, S::kDamp, G::kNone},
      {S::kStand, E::kFastRampDone, O::kNoChange, S::kStand, G::kNone},
      // POLICY: normal command range.
      {S::kPolicy, E::kRequestPassive, O::kTransition, S::kPassive, G::kNone},
      {S::kPolicy, E::kRequestStand, O::kTransition, S::kStand, G::kFreshState},
      {S::kPolicy, E::kRequestPolicy, O::kNoChange, S::kPolicy, G::kNone},
      {S::kPolicy, E::kRequestFastEnter, O::kTransition, S::kFast, G::kFreshState},
      {S::kPolicy, E::kRequestFastLeave, O::kNoChange, S::kPolicy, G::kNone},
      {S::kPolicy, E::kEstop, O::kTransition, S::kDamp, G::kNone},
      {S::kPolicy, E::kFault, O::kTransition, S::kDamp, G::kNone},
      {S::kPolicy, E::kFastRampDone, O::kNoChange, S::kPolicy, G::kNone},
      // FAST: fast command range; leaves only through the exit ramp (or damping).
      {S::kFast, E::kRequestPassive, O::kRefused, S::kFast, G::kNone},
      {S::kFast, E::kRequestStand, O::kRefused, S::kFast, G::kNone},
      {S::kFast, E::kRequestPolicy, O::kStartFastExit, S::kFast, G::kNone},
      {S::kFast, E::kRequestFastEnter, O::kCancelFastExit, S::kFast, G::kNone},
      {S::kFast, E::kRequestFastLeave, O::kStartFastExit, S::kFast, G::kNone},
      {S::kFast, E::kEstop, O::kTransition, S::kDamp, G::kNone},
      {S::kFast, E::kFault, O::kTransition, S::kDamp, G::kNone},
      {S::kFast, E::kFastRampDone, O::kTransition, S::kPolicy, G::kNone},
      // DAMP: the fault state; leaves only to PASSIVE, and only with a fresh state.
      {S::kDamp, E::kRequestPassive, O::kTransition, S::kPassive, G::kFreshState},
      {S::kDamp, E::kRequestStand, O::kRefused, S::kDamp, G::kNone},
      {S::kDamp, E::kRequestPolicy, O::kRefused, S::kDamp, G::kNone},
      {S::kDamp, E::kRequestFastEnter, O::kRefused, S::kDamp, G::kNone},
      {S::kDamp, E::kRequestFastLeave, O::kNoChange, S::kDamp, G::kNone},
      {S::kDamp, E::kEstop, O::kNoChange, S::kDamp, G::kNone},
      {S::kDamp, E::kFault, O::kNoChange, S::kDamp, G::kNone},
      {S::kDamp, E::kFastRampDone, O::kNoChange, S::kDamp, G::kNone},
  };
}

}  // namespace

const std::vector<Transition>& TransitionTable() {
  static const std::vector<Transition> table = MakeTable();
  return table;
}

const Transition& LookupTransition(FsmState from, Event event) {
  for (const Transition& t : TransitionTable()) {
    if (t.from == from && t.event == event) return t;
  }
  throw std::logic_error("transition table has no row for this pair");
}

}  // namespace g1::fsm
