// g1_sim's DDS flags (--dds and its options), parsed with the rest of the command line (cli.cc)
// whether or not this build has DDS; without it, --dds exits 2 at start-up (dds_io.h).
#pragma once

#include <string>
#include <vector>

namespace g1::sim {

struct DdsArgs {
  bool enabled = false;          // --dds: rt/lowstate out, rt/lowcmd in, like the robot
  int domain = 1;                // --dds-domain (Unitree's MuJoCo simulator uses 1)
  std::string interface = "lo";  // --dds-interface
  int mode_machine = 5;          // --mode-machine: reported in LowState_, required in LowCmd_
};

// If argv[*i] is one of the DDS flags, *matched is set and its value (if any) consumed (*i
// advanced); returns "" or the error naming the flag and the value.
std::string ParseDdsFlag(const std::vector<std::string>& argv, size_t* i, DdsArgs* out, bool* matched);
std::string DdsHelp();

}  // namespace g1::sim
