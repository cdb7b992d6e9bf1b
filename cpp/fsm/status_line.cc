#include "status_line.h"

#include <cstdio>

namespace g1::fsm {

std::string FormatStatusLine(const StatusLineInput& in) {
  const FsmStatus& s = in.status;
  char buf[512];
  int n = std::snprintf(buf, sizeof(buf), "%s fast%c ramp%c | set %+.2f %+.2f %+.2f | cmd %+.2f %+.2f %+.2f",
                        StateName(s.state), s.fast_mode ? '+' : '-', s.fast_exit_ramp ? '+' : '-',
                        in.set_point.vx, in.set_point.vy, in.set_point.wz, s.cmd.vx, s.cmd.vy,
                        s.cmd.wz);
  std::string line(buf, static_cast<size_t>(n));
  if (in.measured.valid) {
    n = std::snprintf(buf, sizeof(buf), " | meas %+.2f %+.2f %+.2f t=%.1fs", in.measured.vx,
                      in.measured.vy, in.measured.wz, in.measured.sim_time_s);
  } else {
    n = std::snprintf(buf, sizeof(buf), " | meas n/a");
  }
  line.append(buf, static_cast<size_t>(n));
  line += " | faults " + FaultNames(s.fault_bits);
  const double age_ms = s.low_state_age_us < 0 ? -1.0 : s.low_state_age_us / 1000.0;
  n = std::snprintf(buf, sizeof(buf), " | tick %lld %.1f/%.0fms lat %.2fms age %s ovr %lld",
                    static_cast<long long>(s.tick), in.timing.period_us / 1000.0,
                    in.nominal_period_us / 1000.0, in.timing.latency_us / 1000.0,
                    age_ms < 0 ? "-" : (std::to_string(static_cast<long long>(age_ms + 0.5)) + "ms").c_str(),
                    static_cast<long long>(in.timing.overruns));
  line.append(buf, static_cast<size_t>(n));
  if (s.refused_requests > 0 || in.dropped > 0 || s.operator_overflow > 0) {
    n = std::snprintf(buf, sizeof(buf), " | refused %lld dropped %lld",
                      static_cast<long long>(s.refused_requests + s.operator_overflow),
                      static_cast<long long>(in.dropped));
    line.append(buf, static_cast<size_t>(n));
  }
  return line;
}

}  // namespace g1::fsm
