#include "tick_timer.h"

#include <algorithm>
#include <cstdlib>
#include <ctime>

namespace g1::fsm {

int64_t MonotonicClock::NowUs() const {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000 + ts.tv_nsec / 1000;
}

void TickTimer::BeginTick(int64_t now_us, bool scheduled, bool track_jitter) {
  if (last_start_us_ >= 0) {
    const int64_t period = now_us - last_start_us_;
    timing_.period_us = static_cast<float>(period);
    if (track_jitter) {
      timing_.jitter_us = static_cast<float>(std::llabs(period - period_us_));
      timing_.jitter_max_us = std::max(timing_.jitter_max_us, timing_.jitter_us);
    } else {
      timing_.jitter_us = 0.0f;
    }
  }
  last_start_us_ = now_us;
  if (scheduled) {
    deadline_us_ += period_us_;
    if (now_us >= deadline_us_) {
      ++timing_.overruns;
      deadline_us_ = now_us + period_us_;
    }
  }
}

void TickTimer::Published(int64_t ref_us, int64_t now_us) {
  timing_.latency_us = static_cast<float>(now_us - ref_us);
  timing_.latency_max_us = std::max(timing_.latency_max_us, timing_.latency_us);
}

}  // namespace g1::fsm
