// The clock of g1_fsm and the timing statistics of its loop.
//
// Clock is injected so tests can drive time; MonotonicClock is CLOCK_MONOTONIC in
// microseconds (also the utime of fsm_status_t). TickTimer keeps the deadline of the
// deadline-driven loop and measures period, jitter (|period - nominal|) and tick-to-publish
// latency; it never sleeps itself.
#pragma once

#include <cstdint>

namespace g1::fsm {

class Clock {
 public:
  virtual ~Clock() = default;
  virtual int64_t NowUs() const = 0;  // microseconds, monotonic
};

class MonotonicClock : public Clock {
 public:
  int64_t NowUs() const override;
};

struct TickTiming {
  float period_us = 0.0f;   // since the previous tick start (0 on the first tick)
  float latency_us = 0.0f;  // reference time (tick start, or low-state arrival in --sync) to publish
  float jitter_us = 0.0f;   // |period - nominal| (0 on the first tick)
  float latency_max_us = 0.0f;
  float jitter_max_us = 0.0f;
  int64_t overruns = 0;     // ticks that began more than one period after their deadline
};

class TickTimer {
 public:
  explicit TickTimer(int64_t period_us) : period_us_(period_us) {}

  // Starts the schedule: the first deadline is now_us.
  void Start(int64_t now_us) { deadline_us_ = now_us; }
  int64_t deadline_us() const { return deadline_us_; }
  int64_t period_us() const { return period_us_; }

  // A tick begins at now_us. With `scheduled`, the deadline advances by one period; a tick
  // that starts a full period late counts an overrun and restarts the schedule from now.
  // track_jitter: false in --sync (the period follows the plant, not a schedule).
  void BeginTick(int64_t now_us, bool scheduled, bool track_jitter);
  // The command of this tick was published at now_us; latency is measured from ref_us.
  void Published(int64_t ref_us, int64_t now_us);

  const TickTiming& timing() const { return timing_; }

 private:
  int64_t period_us_;
  int64_t deadline_us_ = 0;
  int64_t last_start_us_ = -1;
  TickTiming timing_;
};

}  // namespace g1::fsm
