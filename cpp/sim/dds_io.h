// g1_sim --dds: the plant's rt/lowstate and rt/lowcmd (docs/robot.md). No DDS header here:
// built without DDS (SDAMP_WITH_DDS=OFF), Open() refuses with the reason.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "dds_args.h"
#include "motor_pd.h"
#include "plant.h"

namespace g1::sim {

// A command from rt/lowcmd that passed the checks (CRC, mode_machine, mode_pr); a disabled slot
// (mode 0) has zero gains and torque. echo: reserve carries the tick of the state it answers.
struct DdsCommand {
  MotorCommand cmd;
  bool echo = false;
  uint32_t echo_tick = 0;
};

class DdsPort {
 public:
  // nullptr and *error set when DDS cannot start (or this build has none).
  static std::unique_ptr<DdsPort> Open(const DdsArgs& args, std::string* error);
  static bool Built();  // false: this g1_sim has no DDS (--dds is then a bad flag)
  virtual ~DdsPort() = default;
  virtual int fd() const = 0;  // readable when commands may be waiting
  // rt/lowstate from the measured sample at plant time time_s (tick = round(time_s * 1000)).
  virtual void PublishState(const Sample& measured, double time_s, bool motors_limp) = 0;
  virtual void Republish() = 0;  // the last state again (same tick)
  virtual uint32_t tick() const = 0;  // of the last state published
  // The next command that passed the checks; false when none is left (bad ones are counted).
  virtual bool Take(DdsCommand* out) = 0;
  virtual void SetRemote(const uint8_t* bytes, int n) = 0;  // wireless_remote of the next states
  virtual int64_t dropped() const = 0;  // bad CRC + wrong mode_machine + mode_pr not 0
  virtual std::string Summary() const = 0;
};

}  // namespace g1::sim
