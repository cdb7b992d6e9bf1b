// Conversions between the g1lcm wire types and the core's types. A message that does not
// decode (wrong type fingerprint, truncated, trailing bytes) or has out-of-range fields is
// rejected here; the caller drops and counts it.
#pragma once

#include <cstdint>

#include "fsm.h"
#include "g1lcm/fsm_status_t.hpp"
#include "g1lcm/low_cmd_t.hpp"
#include "g1lcm/low_state_t.hpp"
#include "g1lcm/operator_t.hpp"
#include "tick_timer.h"

namespace g1::fsm {

// data/size: one LCM payload (size in bytes; <= 0 is rejected). True when it is exactly one
// low_state_t.
bool DecodeLowState(const void* data, int size, LowState* out);
// True when it is exactly one operator_t with valid fields (OperatorFromFields).
bool DecodeOperator(const void* data, int size, OperatorInput* out);

void FillLowCmd(const JointCommand& cmd, int64_t utime, int64_t seq, g1lcm::low_cmd_t* msg);

struct DropCounts {
  int64_t low_state = 0;
  int64_t op = 0;
};

void FillStatus(const FsmStatus& s, const TickTiming& t, const DropCounts& drops, bool sync,
                int64_t utime, g1lcm::fsm_status_t* msg);

}  // namespace g1::fsm
