#include "dds_args.h"

#include <cctype>
#include <cerrno>
#include <cstdlib>

namespace g1::sim {
namespace {

bool ParseInt(const std::string& s, long lo, long hi, int* out) {
  if (s.empty()) return false;
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(s.c_str(), &end, 10);
  if (errno != 0 || *end != '\0' || v < lo || v > hi) return false;
  *out = static_cast<int>(v);
  return true;
}

}  // namespace

std::string ParseDdsFlag(const std::vector<std::string>& argv, size_t* i, DdsArgs* out, bool* matched) {
  const std::string& flag = argv[*i];
  *matched = flag == "--dds" || flag == "--dds-domain" || flag == "--dds-interface" || flag == "--mode-machine";
  if (!*matched) return "";
  if (flag == "--dds") {
    out->enabled = true;
    return "";
  }
  if (*i + 1 >= argv.size()) return flag + ": missing value";
  const std::string& v = argv[++*i];
  if (flag == "--dds-domain") {
    if (!ParseInt(v, 0, 232, &out->domain)) return "--dds-domain: expected an integer in 0..232, got '" + v + "'";
  } else if (flag == "--dds-interface") {
    bool ok = !v.empty();
    for (char c : v) ok = ok && (std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-');
    if (!ok) return "--dds-interface: '" + v + "' is not an interface name";
    out->interface = v;
  } else {
    if (!ParseInt(v, 0, 255, &out->mode_machine)) return "--mode-machine: expected an integer in 0..255, got '" + v + "'";
  }
  return "";
}

std::string DdsHelp() {
  return R"(DDS (the robot's interface, for g1_bridge; docs/robot.md):
  --dds                publish rt/lowstate (LowState_, CRC, tick = simulated ms, the remote's
                       bytes from LCM G1_SIM_REMOTE) and take rt/lowcmd (LowCmd_: CRC,
                       mode_machine and mode_pr 0 checked, else dropped and counted) instead of
                       G1_LOW_STATE / G1_LOW_CMD; G1_SIM_TRUTH and G1_SIM_CONTROL stay on LCM.
                       --lockstep takes only a command whose reserve echoes the state's tick
                       (g1_bridge --echo-tick)
  --dds-domain N       DDS domain (default 1)
  --dds-interface IF   network interface (default lo: unicast discovery on 127.0.0.1)
  --mode-machine N     the robot type reported in LowState_ and required in LowCmd_ (default 5)
)";
}

}  // namespace g1::sim
