// g1_fsm core: operator bursts (set points coalesce, requests keep their order, overflow damps),
// frozen and backward low-state sources, and --sync staleness in the plant's time. Fake clock.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "fsm_test_util.h"

namespace g1::fsm::testing {
namespace {

constexpr int kQueue = common::kFsmOperatorQueueSize;

OperatorInput SetPoint(float vx) {
  OperatorInput in;
  in.velocity_update = VelocityUpdate::kSet;
  in.velocity = {vx, 0.0f, 0.0f};
  return in;
}

OperatorInput Req(StateRequest r) {
  OperatorInput in;
  in.request = r;
  return in;
}

// Feeds low state `seq` (utime `utime_us`) at wall time now_us_ + k * kStateUs for one period.
void FeedSame(Harness& h, int64_t seq, int64_t utime_us = 0) {
  for (int k = 0; k < kPeriodUs / kStateUs; ++k) {
    h.now_us_ += kStateUs;
    LowState s = StandingState(seq);
    s.utime = utime_us;
    h.fsm_.OnLowState(s, h.now_us_);
  }
}

TEST(FsmOperator, BurstOfSetPointsCoalescesAndTheNewestWins) {
  for (int burst : {10, 63, 64, 65, 100, 300, 5 * kQueue}) {
    SCOPED_TRACE(burst);
    Harness h;
    h.DriveTo(FsmState::kPolicy);
    for (int i = 0; i < burst; ++i) h.Send(SetPoint(1.0f));
    h.Send(SetPoint(0.0f));
    h.Tick();
    EXPECT_EQ(h.fsm_.shaper().target().vx, 0.0f);
    EXPECT_EQ(h.fsm_.status().operator_overflow, 0);
    EXPECT_EQ(h.fsm_.status().operator_coalesced, burst);
    EXPECT_EQ(h.fsm_.state(), FsmState::kPolicy);
    h.Ticks(50);
    EXPECT_EQ(h.fsm_.status().cmd.vx, 0.0f);
  }
}

TEST(FsmOperator, RequestAfterManySetPointsIsNotLost) {
  Harness h;
  h.DriveTo(FsmState::kPolicy);
  for (int i = 0; i < 3 * kQueue; ++i) h.Send(SetPoint(0.5f));
  h.Send(Req(StateRequest::kPassive));
  h.Tick();
  EXPECT_EQ(h.fsm_.state(), FsmState::kPassive);
  EXPECT_EQ(h.fsm_.status().operator_overflow, 0);
  EXPECT_EQ(h.fsm_.status().refused_requests, 0);
}

TEST(FsmOperator, RequestsKeepTheirOrderAroundSetPoints) {
  Harness h;
  h.DriveTo(FsmState::kPassive);
  h.Send(Req(StateRequest::kStand));
  for (int i = 0; i < 100; ++i) h.Send(SetPoint(0.1f * (i % 5)));
  h.Send(Req(StateRequest::kPolicy));
  h.Send(SetPoint(0.7f));
  h.Tick();
  EXPECT_EQ(h.fsm_.state(), FsmState::kPolicy);  // STAND, then POLICY, in that order
  EXPECT_FLOAT_EQ(h.fsm_.shaper().target().vx, 0.7f);

  Harness g;
  g.DriveTo(FsmState::kPassive);
  g.Send(Req(StateRequest::kPolicy));
  g.Send(Req(StateRequest::kStand));
  g.Tick();
  EXPECT_EQ(g.fsm_.state(), FsmState::kStand);
}

TEST(FsmOperator, SetPointAfterAnEstopInTheSameTickIsKept) {
  Harness h;
  h.DriveTo(FsmState::kPolicy);
  OperatorInput stop;
  stop.estop = true;
  h.Send(stop);
  h.Send(SetPoint(0.4f));
  h.Tick();
  EXPECT_EQ(h.fsm_.state(), FsmState::kDamp);
  EXPECT_FLOAT_EQ(h.fsm_.shaper().target().vx, 0.4f);  // applied after the e-stop, as sent
  EXPECT_EQ(h.fsm_.status().operator_coalesced, 1);
}

TEST(FsmOperator, RepeatedRequestsMergeWhenTheQueueIsFull) {
  Harness h;
  h.DriveTo(FsmState::kStand);
  for (int i = 0; i < kQueue - 1; ++i) h.Send(Req(i % 2 ? StateRequest::kStand : StateRequest::kPolicy));
  for (int i = 0; i < 100; ++i) h.Send(Req(StateRequest::kPassive));
  h.Tick();
  EXPECT_EQ(h.fsm_.status().operator_overflow, 0);
  EXPECT_EQ(h.fsm_.status().operator_coalesced, 99);
  EXPECT_EQ(h.fsm_.state(), FsmState::kPassive);  // the last request is acted on
}

TEST(FsmOperator, OverflowDampsIsCountedAndLogged) {
  Harness h;
  std::vector<std::string> log;
  h.fsm_.SetEventLog([&log](const std::string& line) { log.push_back(line); });
  h.DriveTo(FsmState::kStand);
  for (int i = 0; i < kQueue + 10; ++i) h.Send(Req(i % 2 ? StateRequest::kStand : StateRequest::kPolicy));
  h.Tick();
  EXPECT_EQ(h.fsm_.state(), FsmState::kDamp);
  EXPECT_TRUE(h.fsm_.status().fault_bits & kFaultOperatorOverflow);
  // Of the 10 beyond the queue, the 5 that repeat the newest queued request (STAND) merge into it.
  EXPECT_EQ(h.fsm_.status().operator_overflow, 5);
  EXPECT_EQ(h.fsm_.status().operator_coalesced, 5);
  bool logged = false;
  for (const auto& line : log) logged = logged || line.find("operator queue full") != std::string::npos;
  EXPECT_TRUE(logged);
  // The next tick has an empty queue: PASSIVE leaves DAMP as usual.
  h.Request(StateRequest::kPassive);
  EXPECT_EQ(h.fsm_.state(), FsmState::kPassive);
  EXPECT_EQ(h.fsm_.status().fault_bits, 0);
}

TEST(FsmOperator, EstopInsideAFloodIsActedOn) {
  Harness h;
  h.DriveTo(FsmState::kPolicy);
  for (int i = 0; i < 2 * kQueue; ++i) h.Send(SetPoint(1.0f));
  for (int i = 0; i < 2 * kQueue; ++i) h.Send(Req(i % 2 ? StateRequest::kStand : StateRequest::kPolicy));
  OperatorInput stop;
  stop.estop = true;
  h.Send(stop);
  for (int i = 0; i < 2 * kQueue; ++i) h.Send(Req(StateRequest::kPolicy));
  h.Tick();
  EXPECT_EQ(h.fsm_.state(), FsmState::kDamp);
  EXPECT_TRUE(h.fsm_.status().fault_bits & kFaultEstop);
}

TEST(FsmLowState, FrozenSourceDampsAfterTheStaleLimit) {
  Harness h;
  h.DriveTo(FsmState::kPolicy);
  const int64_t frozen = h.seq_;
  FeedSame(h, frozen);  // 20 ms of repeats
  JointCommand cmd;
  h.fsm_.Tick(h.now_us_, h.now_us_, &cmd);
  FeedSame(h, frozen);  // 40 ms
  h.fsm_.Tick(h.now_us_, h.now_us_, &cmd);
  EXPECT_EQ(h.fsm_.state(), FsmState::kPolicy);
  FeedSame(h, frozen);  // 60 ms > 50 ms without a new seq
  h.fsm_.Tick(h.now_us_, h.now_us_, &cmd);
  EXPECT_EQ(h.fsm_.state(), FsmState::kDamp);
  EXPECT_EQ(h.fsm_.status().fault_bits, kFaultFrozenState);
  EXPECT_EQ(h.fsm_.status().repeated_low_states, 30);
  EXPECT_EQ(h.fsm_.status().last_low_state_seq, frozen);
  EXPECT_EQ(h.fsm_.status().low_state_age_us, 60000);
  // Still frozen: PASSIVE is refused for want of a fresh state.
  h.fsm_.OnOperator(Req(StateRequest::kPassive));
  FeedSame(h, frozen);
  h.fsm_.Tick(h.now_us_, h.now_us_, &cmd);
  EXPECT_EQ(h.fsm_.state(), FsmState::kDamp);
  EXPECT_EQ(h.fsm_.status().last_refused_reason, RefuseReason::kNoState);
}

TEST(FsmLowState, BackwardSeqIsDroppedAndCountedThenRestartsTheStreamInDamp) {
  Harness h;
  h.DriveTo(FsmState::kPolicy);
  const int64_t held = h.seq_;
  JointCommand cmd;
  int64_t seq = held - 100;
  for (int t = 0; t < 3; ++t) {
    for (int k = 0; k < kPeriodUs / kStateUs; ++k) {
      h.now_us_ += kStateUs;
      h.fsm_.OnLowState(StandingState(++seq), h.now_us_);
    }
    h.fsm_.Tick(h.now_us_, h.now_us_, &cmd);
  }
  EXPECT_EQ(h.fsm_.status().backward_low_states, 30);
  EXPECT_EQ(h.fsm_.status().last_low_state_seq, held);  // none of them was taken
  EXPECT_EQ(h.fsm_.state(), FsmState::kDamp);
  EXPECT_EQ(h.fsm_.status().fault_bits, kFaultFrozenState);
  // In DAMP a lower seq restarts the stream; PASSIVE then needs the usual fresh state.
  h.seq_ = 0;
  h.Tick();
  EXPECT_EQ(h.fsm_.status().last_low_state_seq, 10);
  h.Request(StateRequest::kPassive);
  EXPECT_EQ(h.fsm_.state(), FsmState::kPassive);
}

// --sync: one tick per low state, utime = the plant's time (20 ms per state).
struct SyncHarness {
  SyncHarness() : h(Options()) {}
  static FsmOptions Options() {
    FsmOptions o = TestOptions();
    o.plant_clock = true;
    o.sync_wall_limit_us = 1000000;
    return o;
  }
  // One lockstep exchange after wall_gap_us of wall clock; the plant advanced plant_dt_us.
  void Step(int64_t wall_gap_us, int64_t plant_dt_us = kPeriodUs) {
    wall_us += wall_gap_us;
    utime_us += plant_dt_us;
    LowState s = StandingState(++seq);
    s.utime = utime_us;
    h.fsm_.OnLowState(s, wall_us);
    h.fsm_.Tick(control_us += kPeriodUs, wall_us, &cmd);
  }
  Harness h;
  JointCommand cmd;
  int64_t wall_us = 1000000, utime_us = 0, control_us = 0, seq = 0;
};

TEST(FsmSync, StalenessIsMeasuredInPlantTimeNotWallTime) {
  SyncHarness s;
  s.Step(1000);
  s.h.fsm_.OnOperator(Req(StateRequest::kPolicy));
  s.Step(1000);
  ASSERT_EQ(s.h.fsm_.state(), FsmState::kPolicy);
  // A busy machine: 200 ms and then 900 ms of wall clock between two exchanges.
  s.Step(200000);
  s.Step(900000);
  EXPECT_EQ(s.h.fsm_.state(), FsmState::kPolicy);
  EXPECT_EQ(s.h.fsm_.status().fault_bits, 0);
  // The plant ran 60 ms of its time without the controller: stale in plant time.
  s.Step(1000, 60000);
  EXPECT_EQ(s.h.fsm_.state(), FsmState::kDamp);
  EXPECT_EQ(s.h.fsm_.status().fault_bits, kFaultStaleState);
}

TEST(FsmSync, PlantTimeGapOfExactlyTheStaleLimitIsNotStale) {
  SyncHarness s;
  s.Step(1000);
  s.h.fsm_.OnOperator(Req(StateRequest::kPolicy));
  s.Step(1000, 50000);
  EXPECT_EQ(s.h.fsm_.state(), FsmState::kPolicy);
  s.Step(1000, 50001);
  EXPECT_EQ(s.h.fsm_.state(), FsmState::kDamp);
}

TEST(FsmSync, DeadPlantIsCaughtByTheWallClockBound) {
  SyncHarness s;
  s.Step(1000);
  s.h.fsm_.OnOperator(Req(StateRequest::kPolicy));
  s.Step(1000);
  // Watchdog ticks (no low state): still POLICY at 1.0 s, DAMP after.
  s.h.fsm_.Tick(s.control_us += kPeriodUs, s.wall_us + 1000000, &s.cmd);
  EXPECT_EQ(s.h.fsm_.state(), FsmState::kPolicy);
  s.h.fsm_.Tick(s.control_us += kPeriodUs, s.wall_us + 1000001, &s.cmd);
  EXPECT_EQ(s.h.fsm_.state(), FsmState::kDamp);
  EXPECT_EQ(s.h.fsm_.status().fault_bits, kFaultStaleState);
}

TEST(FsmSync, FrozenPlantResendingOneStateIsCaughtByTheWallClockBound) {
  SyncHarness s;
  s.Step(1000);
  s.h.fsm_.OnOperator(Req(StateRequest::kPolicy));
  s.Step(1000);
  LowState again = StandingState(s.seq);
  again.utime = s.utime_us;
  for (int k = 1; k <= 11; ++k) s.h.fsm_.OnLowState(again, s.wall_us + k * 100000);  // resent every 0.1 s
  s.h.fsm_.Tick(s.control_us += kPeriodUs, s.wall_us + 1100000, &s.cmd);
  EXPECT_EQ(s.h.fsm_.state(), FsmState::kDamp);
  EXPECT_EQ(s.h.fsm_.status().fault_bits, kFaultFrozenState);
}

}  // namespace
}  // namespace g1::fsm::testing

namespace g1::fsm::testing {
namespace {

// New seqs whose tick (the source's own clock) stands still: a bridge re-publishing a stuck
// driver. tick 0 is "no clock" and is not checked.
TEST(FsmLowState, NewSeqsWithAStuckTickAreFrozen) {
  for (bool stuck : {false, true}) {
    SCOPED_TRACE(stuck);
    Harness h;
    h.DriveTo(FsmState::kPolicy);
    JointCommand cmd;
    int64_t tick = 5000;
    for (int t = 0; t < 4; ++t) {
      for (int k = 0; k < kPeriodUs / kStateUs; ++k) {
        h.now_us_ += kStateUs;
        LowState s = h.Next();
        s.tick = stuck ? tick : (tick += 2);
        h.fsm_.OnLowState(s, h.now_us_);
      }
      h.fsm_.Tick(h.now_us_, h.now_us_, &cmd);
      if (t == 1) EXPECT_EQ(h.fsm_.state(), FsmState::kPolicy);  // 40 ms
    }
    // 80 ms: the stuck tick last changed at the first state of the run (tick 5000, 78 ms ago).
    EXPECT_EQ(h.fsm_.state(), stuck ? FsmState::kDamp : FsmState::kPolicy);
    EXPECT_EQ(h.fsm_.status().fault_bits, stuck ? kFaultFrozenState : 0);
    EXPECT_EQ(h.fsm_.status().repeated_low_states, 0);
  }
}

TEST(FsmLowState, ATickOfZeroIsNoClockAndIsNotChecked) {
  Harness h;  // StandingState leaves tick at 0
  h.DriveTo(FsmState::kPolicy);
  h.Ticks(20);
  EXPECT_EQ(h.fsm_.state(), FsmState::kPolicy);
}

}  // namespace
}  // namespace g1::fsm::testing
