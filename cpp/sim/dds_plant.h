// The plant's side of the robot's DDS types (g1_sim --dds): a LowState_ from a sample, and the
// checks and mapping of a LowCmd_ (tested by tests/cpp/bridge/dds_plant_test.cc).
#pragma once

#include <cstdint>
#include <string>

#include "dds_io.h"
#include "hg_wire.h"

namespace g1::sim {

// Slots 0..28 from the sample (motor order = the robot's slots), IMU w x y z, rpy (roll, pitch,
// yaw, Z-Y-X) from the quaternion, tick, mode_machine, remote bytes; motor mode 1 unless the
// motors are limp; CRC filled.
void FillLowState(const Sample& m, uint32_t tick, uint8_t mode_machine, bool motors_limp,
                  const uint8_t (&remote)[bridge::kRemoteBytes], bridge::LowState* out);

enum class CmdCheck { kOk, kBadCrc, kBadModeMachine, kBadModePr };
// The robot's checks, then the mapping: slot i -> motor i; mode 0 -> zero gains and torque.
CmdCheck CheckLowCmd(const bridge::LowCmd& c, uint8_t mode_machine, DdsCommand* out);

}  // namespace g1::sim
