#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <utility>

#include "fsm_test_util.h"
#include "tick_timer.h"

namespace g1::fsm {
namespace {

using testing::Harness;
using testing::kPeriodUs;
using testing::StandingState;

TEST(TransitionTable, HasExactlyOneRowPerStateAndEvent) {
  std::set<std::pair<int, int>> seen;
  for (const Transition& t : TransitionTable()) {
    EXPECT_TRUE(seen.insert({static_cast<int>(t.from), static_cast<int>(t.event)}).second)
        << StateName(t.from) << " / " << EventName(t.event) << " has two rows";
    if (t.outcome != Outcome::kTransition) EXPECT_EQ(t.to, t.from);
  }
  EXPECT_EQ(seen.size(), static_cast<size_t>(kNumStates * kNumEvents));
}

TEST(TransitionTable, EstopAndFaultReachDampFromEveryState) {
  for (FsmState s : kAllStates) {
    for (Event e : {Event::kEstop, Event::kFault}) {
      const Transition& t = LookupTransition(s, e);
      EXPECT_EQ(t.to, FsmState::kDamp) << StateName(s);
      EXPECT_EQ(t.guard, Guard::kNone) << StateName(s);
    }
  }
}

TEST(TransitionTable, FastIsEnteredOnlyFromPolicy) {
  for (const Transition& t : TransitionTable()) {
    if (t.outcome == Outcome::kTransition && t.to == FsmState::kFast) {
      EXPECT_EQ(t.from, FsmState::kPolicy);
      EXPECT_EQ(t.event, Event::kRequestFastEnter);
    }
  }
}

TEST(TransitionTable, DampLeavesOnlyToPassive) {
  for (Event e : kAllEvents) {
    const Transition& t = LookupTransition(FsmState::kDamp, e);
    if (t.outcome == Outcome::kTransition) {
      EXPECT_EQ(t.to, FsmState::kPassive);
      EXPECT_EQ(e, Event::kRequestPassive);
    }
  }
}

// Raises `e` on a running FSM the way the outside world does.
void RaiseEvent(Harness& h, Event e) {
  switch (e) {
    case Event::kRequestPassive: h.Request(StateRequest::kPassive); break;
    case Event::kRequestStand: h.Request(StateRequest::kStand); break;
    case Event::kRequestPolicy: h.Request(StateRequest::kPolicy); break;
    case Event::kRequestFastEnter: h.Fast(FastRequest::kEnter); break;
    case Event::kRequestFastLeave: h.Fast(FastRequest::kLeave); break;
    case Event::kEstop: h.Estop(); break;
    case Event::kFault: {
      LowState bad = StandingState(999);
      bad.robot.dq[5] = NAN;
      h.fsm_.OnLowState(bad, h.now_us_);
      h.Tick();
      break;
    }
    case Event::kFastRampDone: break;
  }
}

// Every row of the table, on the running core: allowed rows change the state (or not) as the
// table says with no refusal; refused rows leave the state and report the refusal.
TEST(Fsm, EveryTableRowBehavesAsTheTableSays) {
  for (const Transition& t : TransitionTable()) {
    if (t.event == Event::kFastRampDone) continue;  // internal, see FastExitRampsThenDrops
    SCOPED_TRACE(std::string(StateName(t.from)) + " / " + EventName(t.event));
    Harness h;
    h.DriveTo(t.from);
    const int64_t refused_before = h.fsm_.status().refused_requests;
    RaiseEvent(h, t.event);
    const FsmStatus& s = h.fsm_.status();
    switch (t.outcome) {
      case Outcome::kTransition:
        EXPECT_EQ(h.fsm_.state(), t.to);
        EXPECT_EQ(s.refused_requests, refused_before);
        break;
      case Outcome::kNoChange:
      case Outcome::kCancelFastExit:
        EXPECT_EQ(h.fsm_.state(), t.from);
        EXPECT_EQ(s.refused_requests, refused_before);
        break;
      case Outcome::kStartFastExit:
        EXPECT_EQ(h.fsm_.state(), FsmState::kFast);
        EXPECT_TRUE(s.fast_exit_ramp);
        EXPECT_EQ(s.refused_requests, refused_before);
        break;
      case Outcome::kRefused:
        EXPECT_EQ(h.fsm_.state(), t.from);
        EXPECT_EQ(s.refused_requests, refused_before + 1);
        EXPECT_EQ(s.last_refused_state, static_cast<int8_t>(RequestedState(t.event)));
        EXPECT_EQ(s.last_refused_from, static_cast<int8_t>(t.from));
        EXPECT_EQ(s.last_refused_reason, RefuseReason::kNotAllowed);
        break;
    }
  }
}

TEST(Fsm, StartsPassiveAndPublishesNothingBeforeTheFirstLowState) {
  Harness h;
  h.robot_alive_ = false;
  EXPECT_FALSE(h.Tick());
  EXPECT_EQ(h.fsm_.state(), FsmState::kPassive);
  EXPECT_EQ(h.fsm_.status().last_low_state_seq, -1);
  h.robot_alive_ = true;
  EXPECT_TRUE(h.Tick());
  EXPECT_EQ(h.fsm_.status().last_low_state_seq, 10);  // states 1..10 of the second period
}

TEST(Fsm, GuardedRequestsWithoutAFreshStateAreRefusedAsNoState) {
  Harness h;
  h.robot_alive_ = false;
  h.Tick();
  h.Request(StateRequest::kStand);
  EXPECT_EQ(h.fsm_.state(), FsmState::kPassive);
  EXPECT_EQ(h.fsm_.status().last_refused_reason, RefuseReason::kNoState);
  EXPECT_EQ(h.fsm_.status().last_refused_state, static_cast<int8_t>(FsmState::kStand));
  h.Request(StateRequest::kPolicy);
  EXPECT_EQ(h.fsm_.status().refused_requests, 2);
}

TEST(Fsm, PassiveDampsAtTheMeasuredPose) {
  Harness h;
  ASSERT_TRUE(h.Tick());
  const LowState s = StandingState(0);
  for (int m = 0; m < kNumJoints; ++m) {
    EXPECT_EQ(h.cmd_.q_des[m], s.robot.q[m]);
    EXPECT_EQ(h.cmd_.kp[m], 0.0f);
    EXPECT_EQ(h.cmd_.dq_des[m], 0.0f);
    EXPECT_EQ(h.cmd_.tau_ff[m], 0.0f);
  }
  // damping.kd is in joint order; motor slot motor_index[i] gets entry i.
  for (int i = 0; i < kNumJoints; ++i) {
    EXPECT_EQ(h.cmd_.kd[h.bundle_.motor_index[i]], static_cast<float>(0.5 + 0.0625 * i));
  }
}

TEST(Fsm, StandInterpolatesFromTheMeasuredPoseToTheDefaultPose) {
  Harness h;
  h.Tick();
  h.Request(StateRequest::kStand);  // entered and first run at the same tick
  const int64_t t0 = h.now_us_;
  const LowState s = StandingState(0);
  const MotorParams& p = h.fsm_.params();
  for (int m = 0; m < kNumJoints; ++m) EXPECT_EQ(h.cmd_.q_des[m], s.robot.q[m]) << m;
  // Midpoint: duration 2 s = 100 ticks, 50 ticks later alpha = 0.5.
  h.Ticks(50);
  EXPECT_DOUBLE_EQ(h.fsm_.StandAlpha(h.now_us_), 0.5);
  for (int m = 0; m < kNumJoints; ++m) {
    EXPECT_NEAR(h.cmd_.q_des[m], 0.5f * (s.robot.q[m] + p.default_pos[m]), 1e-6f) << m;
  }
  h.Ticks(50);
  EXPECT_EQ(h.now_us_ - t0, 2000000);
  for (int i = 0; i < kNumJoints; ++i) {
    const int m = h.bundle_.motor_index[i];
    EXPECT_EQ(h.cmd_.q_des[m], static_cast<float>(0.01 * (i + 1))) << i;
    EXPECT_EQ(h.cmd_.kp[m], static_cast<float>(100.0 + i));
    EXPECT_EQ(h.cmd_.kd[m], static_cast<float>(3.0 + 0.25 * i));
  }
  h.Ticks(25);  // holds
  for (int m = 0; m < kNumJoints; ++m) EXPECT_EQ(h.cmd_.q_des[m], p.default_pos[m]);
  EXPECT_EQ(h.fsm_.state(), FsmState::kStand);
}

TEST(Fsm, PolicyActionsMapThroughMotorIndexAndClampToLimits) {
  Harness h;
  h.DriveTo(FsmState::kPolicy);
  for (int i = 0; i < kNumJoints; ++i) h.policy_->actions[i] = 0.5f;
  h.policy_->actions[4] = 100.0f;   // 0.05 + 25 -> upper limit 1.04
  h.policy_->actions[6] = -100.0f;  // 0.07 - 25 -> lower limit -1.06
  h.Tick();
  for (int i = 0; i < kNumJoints; ++i) {
    const int m = h.bundle_.motor_index[i];
    float expect = 0.01f * (i + 1) + 0.25f * 0.5f;
    if (i == 4) expect = 1.04f;
    if (i == 6) expect = -1.06f;
    EXPECT_NEAR(h.cmd_.q_des[m], expect, 1e-6f) << i;
    EXPECT_EQ(h.cmd_.kp[m], static_cast<float>(20.0 + i));
    EXPECT_EQ(h.cmd_.kd[m], static_cast<float>(1.0 + 0.125 * i));
  }
}

TEST(Fsm, ActionClipAppliesBeforeScaling) {
  common::Bundle b = testing::MakeBundle();
  b.action_clip = 2.0;
  Harness h(testing::TestOptions(), b);
  h.DriveTo(FsmState::kPolicy);
  h.policy_->actions.fill(3.0f);
  h.Tick();
  const int m = b.motor_index[10];
  EXPECT_NEAR(h.cmd_.q_des[m], 0.11f + 0.25f * 2.0f, 1e-6f);
}

TEST(Fsm, EnteringPolicyResetsThePolicyHistoryButFastDoesNot) {
  Harness h;
  h.DriveTo(FsmState::kPolicy);
  EXPECT_EQ(h.policy_->resets, 1);
  h.Fast(FastRequest::kEnter);
  h.Fast(FastRequest::kLeave);
  EXPECT_EQ(h.fsm_.state(), FsmState::kPolicy);
  EXPECT_EQ(h.policy_->resets, 1);
  h.Request(StateRequest::kStand);
  h.Request(StateRequest::kPolicy);
  EXPECT_EQ(h.policy_->resets, 2);
}

TEST(Fsm, StaleStateForcesDampingAfterFiftyMilliseconds) {
  Harness h;
  h.DriveTo(FsmState::kPolicy);
  const int64_t last_rx = h.now_us_;
  h.robot_alive_ = false;
  h.Tick();  // 20 ms
  h.Tick();  // 40 ms
  EXPECT_EQ(h.fsm_.state(), FsmState::kPolicy);
  h.Tick();  // 60 ms > 50 ms
  EXPECT_EQ(h.now_us_ - last_rx, 60000);
  EXPECT_EQ(h.fsm_.state(), FsmState::kDamp);
  EXPECT_EQ(h.fsm_.status().fault_bits, kFaultStaleState);
  EXPECT_EQ(h.fsm_.status().low_state_age_us, 60000);
  for (int m = 0; m < kNumJoints; ++m) EXPECT_EQ(h.cmd_.kp[m], 0.0f);
}

TEST(Fsm, StaleLimitIsStrictlyMoreThanFiftyMilliseconds) {
  Harness h;
  h.DriveTo(FsmState::kStand);
  h.robot_alive_ = false;
  h.now_us_ += 30000;  // the next tick is exactly 50 ms after the last state
  h.Tick();
  EXPECT_EQ(h.fsm_.status().low_state_age_us, 50000);
  EXPECT_EQ(h.fsm_.state(), FsmState::kStand);
  h.now_us_ += 1;
  JointCommand cmd;
  h.fsm_.Tick(h.now_us_, h.now_us_, &cmd);
  EXPECT_EQ(h.fsm_.state(), FsmState::kDamp);
}

TEST(Fsm, DampLeavesToPassiveOnlyWithAFreshStateAndClearsFaults) {
  Harness h;
  h.DriveTo(FsmState::kPolicy);
  h.robot_alive_ = false;
  h.Ticks(4);
  ASSERT_EQ(h.fsm_.state(), FsmState::kDamp);
  h.Request(StateRequest::kPassive);
  EXPECT_EQ(h.fsm_.state(), FsmState::kDamp);
  EXPECT_EQ(h.fsm_.status().last_refused_reason, RefuseReason::kNoState);
  h.robot_alive_ = true;
  h.Request(StateRequest::kPassive);
  EXPECT_EQ(h.fsm_.state(), FsmState::kPassive);
  EXPECT_EQ(h.fsm_.status().fault_bits, 0);
}

TEST(Fsm, NonFiniteStateForcesDampingFromEveryState) {
  for (FsmState from : kAllStates) {
    for (int field = 0; field < 4; ++field) {
      SCOPED_TRACE(std::string(StateName(from)) + " field " + std::to_string(field));
      Harness h;
      h.DriveTo(from);
      LowState bad = StandingState(500);
      if (field == 0) bad.robot.q[7] = NAN;
      if (field == 1) bad.robot.dq[0] = INFINITY;
      if (field == 2) bad.robot.imu_quat_wxyz[1] = NAN;
      if (field == 3) bad.other_fields_finite = false;
      h.fsm_.OnLowState(bad, h.now_us_);
      h.robot_alive_ = false;
      h.now_us_ += kPeriodUs;
      ASSERT_TRUE(h.fsm_.Tick(h.now_us_, h.now_us_, &h.cmd_));
      EXPECT_EQ(h.fsm_.state(), FsmState::kDamp);
      if (from != FsmState::kDamp) EXPECT_TRUE(h.fsm_.status().fault_bits & kFaultNanState);
      EXPECT_EQ(h.fsm_.status().nonfinite_low_states, 1);
      const LowState good = StandingState(0);
      for (int m = 0; m < kNumJoints; ++m) {
        EXPECT_EQ(h.cmd_.q_des[m], good.robot.q[m]);  // the last finite pose
        EXPECT_EQ(h.cmd_.kp[m], 0.0f);
      }
    }
  }
}

TEST(Fsm, NonFiniteActionForcesDampingInTheSameTick) {
  Harness h;
  h.DriveTo(FsmState::kPolicy);
  h.policy_->emit_nan = true;
  ASSERT_TRUE(h.Tick());
  EXPECT_EQ(h.fsm_.state(), FsmState::kDamp);
  EXPECT_EQ(h.fsm_.status().fault_bits, kFaultNanAction);
  for (int m = 0; m < kNumJoints; ++m) {
    EXPECT_TRUE(std::isfinite(h.cmd_.q_des[m]));
    EXPECT_EQ(h.cmd_.kp[m], 0.0f);
  }
}

TEST(Fsm, PolicyErrorForcesDamping) {
  Harness h;
  h.DriveTo(FsmState::kFast);
  h.policy_->throw_error = true;
  h.Tick();
  EXPECT_EQ(h.fsm_.state(), FsmState::kDamp);
  EXPECT_EQ(h.fsm_.status().fault_bits, kFaultPolicyError);
}

// The command of a damping state: kp 0, the bundle's damping kd, q_des the measured pose.
void ExpectDampingCommand(const Harness& h) {
  const LowState measured = StandingState(0);
  for (int m = 0; m < kNumJoints; ++m) {
    EXPECT_EQ(h.cmd_.kp[m], 0.0f) << m;
    EXPECT_EQ(h.cmd_.kd[m], h.fsm_.params().damping_kd[m]) << m;
    EXPECT_EQ(h.cmd_.q_des[m], measured.robot.q[m]) << m;
  }
}

TEST(Fsm, PolicyThrowingANonStdExceptionForcesDamping) {
  Harness h;
  h.DriveTo(FsmState::kPolicy);
  h.policy_->throw_non_std = true;
  ASSERT_TRUE(h.Tick());
  EXPECT_EQ(h.fsm_.state(), FsmState::kDamp);
  EXPECT_EQ(h.fsm_.status().fault_bits, kFaultPolicyError);
  ExpectDampingCommand(h);
}

TEST(Fsm, AnExceptionOutsideRunIsCaughtInTheTickAndDamps) {
  // Policy::Reset runs on entering POLICY, inside the transition, not inside a state's Run().
  Harness h;
  h.DriveTo(FsmState::kPassive);
  h.policy_->throw_on_reset = true;
  OperatorInput in;
  in.request = StateRequest::kPolicy;
  h.Send(in);
  bool published = false;
  ASSERT_NO_THROW(published = h.Tick());
  EXPECT_TRUE(published);
  EXPECT_EQ(h.policy_->resets, 1);
  EXPECT_EQ(h.fsm_.state(), FsmState::kDamp);
  EXPECT_EQ(h.fsm_.status().state, FsmState::kDamp);
  EXPECT_EQ(h.fsm_.status().fault_bits, kFaultPolicyError);
  ExpectDampingCommand(h);
  // Still a working FSM: damped on the next tick, and DAMP -> PASSIVE as usual.
  ASSERT_TRUE(h.Tick());
  EXPECT_EQ(h.fsm_.state(), FsmState::kDamp);
  ExpectDampingCommand(h);
  h.Request(StateRequest::kPassive);
  EXPECT_EQ(h.fsm_.state(), FsmState::kPassive);
  EXPECT_EQ(h.fsm_.status().fault_bits, 0);
}

// Requests queued in the tick of a fault or an e-stop cannot leave DAMP in that tick (before,
// DAMP -> PASSIVE -> POLICY could all run in the fault's own tick: no damping command at all).
TEST(Fsm, AFaultOrEstopEndsItsTickInDampWhateverRequestsAreQueued) {
  for (int cause = 0; cause < 2; ++cause) {
    SCOPED_TRACE(cause == 0 ? "non-finite state in DAMP" : "e-stop in POLICY");
    Harness h;
    h.DriveTo(cause == 0 ? FsmState::kDamp : FsmState::kPolicy);
    h.Tick();
    const int steps = h.policy_->steps;
    if (cause == 0) {
      LowState bad = StandingState(999);
      bad.robot.q[2] = NAN;
      h.fsm_.OnLowState(bad, h.now_us_);
    } else {
      OperatorInput stop;
      stop.estop = true;
      h.Send(stop);
    }
    for (StateRequest r : {StateRequest::kPassive, StateRequest::kPolicy}) {
      OperatorInput in;
      in.request = r;
      h.Send(in);
    }
    ASSERT_TRUE(h.Tick());
    EXPECT_EQ(h.fsm_.state(), FsmState::kDamp);
    EXPECT_EQ(h.fsm_.status().state, FsmState::kDamp);
    EXPECT_TRUE(h.fsm_.status().fault_bits & (cause == 0 ? kFaultNanState : kFaultEstop));
    EXPECT_EQ(h.policy_->steps, steps);  // the policy did not run in that tick
    ExpectDampingCommand(h);
  }
}

TEST(Fsm, EstopWorksFromEveryStateEvenWithAFullOperatorQueue) {
  for (FsmState from : kAllStates) {
    SCOPED_TRACE(StateName(from));
    Harness h;
    h.DriveTo(from);
    // Distinct requests that do not coalesce: more than the queue holds.
    for (int i = 0; i < 2 * common::kFsmOperatorQueueSize; ++i) {
      OperatorInput noise;
      noise.request = i % 2 ? StateRequest::kStand : StateRequest::kPassive;
      h.Send(noise);
    }
    OperatorInput stop;
    stop.estop = true;
    h.Send(stop);
    h.Tick();
    EXPECT_EQ(h.fsm_.state(), FsmState::kDamp);
    EXPECT_TRUE(h.fsm_.status().fault_bits & kFaultEstop);
    EXPECT_GT(h.fsm_.status().operator_overflow, 0);
  }
}

TEST(Fsm, FastToggleKeyIsRefusedOutsidePolicy) {
  for (FsmState from : {FsmState::kPassive, FsmState::kStand, FsmState::kDamp}) {
    Harness h;
    h.DriveTo(from);
    bool mapped = false;
    h.Send(KeyToOperatorInput('f', &mapped));
    h.Tick();
    EXPECT_EQ(h.fsm_.state(), from);
    EXPECT_EQ(h.fsm_.status().last_refused_state, static_cast<int8_t>(FsmState::kFast));
    EXPECT_EQ(h.fsm_.status().refused_requests, 1);
  }
  Harness h;
  h.DriveTo(FsmState::kPolicy);
  bool mapped = false;
  h.Send(KeyToOperatorInput('f', &mapped));
  h.Tick();
  EXPECT_EQ(h.fsm_.state(), FsmState::kFast);
  h.Send(KeyToOperatorInput('f', &mapped));
  h.Tick();
  EXPECT_EQ(h.fsm_.state(), FsmState::kPolicy);  // zero command: the ramp ends at once
}

// Rate limit 1 m/s^2 on vx, 0.5 on vy, 1 rad/s^2 on wz: 0.02, 0.01, 0.02 per 20 ms tick.
TEST(Fsm, CommandIsClampedToTheNormalRangeInPolicy) {
  Harness h;
  h.DriveTo(FsmState::kPolicy);
  h.SetVelocity(5.0f, -5.0f, 5.0f);
  h.Tick();
  EXPECT_NEAR(h.fsm_.status().cmd.vx, 0.02f, 1e-6f);
  EXPECT_NEAR(h.fsm_.status().cmd.vy, -0.01f, 1e-6f);
  EXPECT_NEAR(h.fsm_.status().cmd.wz, 0.02f, 1e-6f);
  h.Ticks(200);
  EXPECT_FLOAT_EQ(h.fsm_.status().cmd.vx, 1.0f);
  EXPECT_FLOAT_EQ(h.fsm_.status().cmd.vy, -0.3f);
  EXPECT_FLOAT_EQ(h.fsm_.status().cmd.wz, 1.0f);
  EXPECT_FLOAT_EQ(h.policy_->last_cmd[0], 1.0f);  // what the policy saw
  h.SetVelocity(-5.0f, 5.0f, -5.0f);
  h.Ticks(200);
  EXPECT_FLOAT_EQ(h.policy_->last_cmd[0], -0.5f);
  EXPECT_FLOAT_EQ(h.policy_->last_cmd[1], 0.3f);
  EXPECT_FLOAT_EQ(h.policy_->last_cmd[2], -1.0f);
}

TEST(Fsm, CommandIsClampedToTheFastRangeInFast) {
  Harness h;
  h.DriveTo(FsmState::kFast);
  h.SetVelocity(5.0f, 5.0f, 5.0f);
  h.Ticks(300);
  EXPECT_FLOAT_EQ(h.policy_->last_cmd[0], 3.0f);
  EXPECT_FLOAT_EQ(h.policy_->last_cmd[1], 0.5f);
  EXPECT_FLOAT_EQ(h.policy_->last_cmd[2], 1.5f);
  h.SetVelocity(-5.0f, 0.0f, 0.0f);
  h.Ticks(300);
  EXPECT_FLOAT_EQ(h.policy_->last_cmd[0], -1.5f);
}

TEST(Fsm, KeyStepsSaturateAtTheActiveRange) {
  Harness h;
  h.DriveTo(FsmState::kPolicy);
  bool mapped = false;
  for (int i = 0; i < 30; ++i) h.Send(KeyToOperatorInput('w', &mapped));
  h.Tick();
  EXPECT_FLOAT_EQ(h.fsm_.shaper().target().vx, 1.0f);
  h.Send(KeyToOperatorInput('s', &mapped));
  h.Tick();
  EXPECT_NEAR(h.fsm_.shaper().target().vx, 0.9f, 1e-6f);
  h.Send(KeyToOperatorInput(' ', &mapped));
  h.Tick();
  EXPECT_EQ(h.fsm_.shaper().target().vx, 0.0f);
}

// From 3.0 m/s the exit ramp needs (3.0 - 1.0) / 0.02 = 100 ticks at 1 m/s^2; FAST (with
// fast_exit_ramp) until then, POLICY after, and the command never jumps.
TEST(Fsm, FastExitRampsTheCommandIntoTheNormalRangeBeforeTheModeDrops) {
  Harness h;
  h.DriveTo(FsmState::kFast);
  h.SetVelocity(3.0f, 0.0f, 0.0f);
  h.Ticks(100);
  ASSERT_FLOAT_EQ(h.fsm_.status().cmd.vx, 3.0f);
  h.Fast(FastRequest::kLeave);
  int ramp_ticks = 1;
  float prev = h.fsm_.status().cmd.vx;
  while (h.fsm_.state() == FsmState::kFast) {
    EXPECT_TRUE(h.fsm_.status().fast_mode);
    EXPECT_TRUE(h.fsm_.status().fast_exit_ramp);
    EXPECT_GT(h.fsm_.status().cmd.vx, 1.0f);
    h.Tick();
    EXPECT_NEAR(prev - h.fsm_.status().cmd.vx, 0.02f, 1e-4f);
    prev = h.fsm_.status().cmd.vx;
    ++ramp_ticks;
    ASSERT_LT(ramp_ticks, 200);
  }
  EXPECT_EQ(ramp_ticks, 100);
  EXPECT_EQ(h.fsm_.state(), FsmState::kPolicy);
  EXPECT_FALSE(h.fsm_.status().fast_mode);
  EXPECT_NEAR(h.fsm_.status().cmd.vx, 1.0f, 1e-4f);
  h.Tick();
  EXPECT_NEAR(h.fsm_.status().cmd.vx, 1.0f, 1e-4f);  // held at the normal limit
}

TEST(Fsm, FastEnterDuringTheExitRampCancelsIt) {
  Harness h;
  h.DriveTo(FsmState::kFast);
  h.Fast(FastRequest::kLeave);
  ASSERT_TRUE(h.fsm_.status().fast_exit_ramp);
  h.Fast(FastRequest::kEnter);
  EXPECT_EQ(h.fsm_.state(), FsmState::kFast);
  EXPECT_FALSE(h.fsm_.status().fast_exit_ramp);
  h.Ticks(50);
  EXPECT_EQ(h.fsm_.state(), FsmState::kFast);
}

TEST(Fsm, RequestingPassiveOrStandInFastIsRefused) {
  Harness h;
  h.DriveTo(FsmState::kFast);
  h.Request(StateRequest::kStand);
  h.Request(StateRequest::kPassive);
  EXPECT_EQ(h.fsm_.state(), FsmState::kFast);
  EXPECT_EQ(h.fsm_.status().refused_requests, 2);
  EXPECT_EQ(h.fsm_.status().last_refused_state, static_cast<int8_t>(FsmState::kPassive));
}

TEST(Fsm, NoTiltShutdownWithoutUprightTimeout) {
  Harness h;
  h.DriveTo(FsmState::kPolicy);
  h.tilted_ = true;
  h.Ticks(500);  // 10 s lying down
  EXPECT_EQ(h.fsm_.state(), FsmState::kPolicy);
}

TEST(Fsm, NotUprightWithinTheTimeoutForcesDamping) {
  FsmOptions o = testing::TestOptions();
  o.upright_timeout_s = 1.0;
  Harness h(o);
  h.DriveTo(FsmState::kPolicy);
  h.tilted_ = true;
  const int64_t t_tilt = h.now_us_;
  h.Ticks(50);  // 1.0 s after the last upright tick: not yet (strictly more)
  EXPECT_EQ(h.fsm_.state(), FsmState::kPolicy);
  h.tilted_ = false;  // gets up in time: the timer restarts
  h.Ticks(5);
  h.tilted_ = true;
  h.Ticks(50);
  EXPECT_EQ(h.fsm_.state(), FsmState::kPolicy);
  h.Tick();
  EXPECT_EQ(h.fsm_.state(), FsmState::kDamp);
  EXPECT_EQ(h.fsm_.status().fault_bits, kFaultNotUpright);
  EXPECT_EQ(h.now_us_ - t_tilt, 106 * kPeriodUs);
}

TEST(TickTimer, MeasuresPeriodJitterLatencyAndOverruns) {
  TickTimer t(20000);
  t.Start(1000000);
  t.BeginTick(1000050, true, true);
  t.Published(1000050, 1000080);
  EXPECT_EQ(t.timing().latency_us, 30.0f);
  EXPECT_EQ(t.deadline_us(), 1020000);
  t.BeginTick(1020110, true, true);
  EXPECT_EQ(t.timing().period_us, 20060.0f);
  EXPECT_EQ(t.timing().jitter_us, 60.0f);
  EXPECT_EQ(t.deadline_us(), 1040000);
  t.BeginTick(1039990, true, true);
  EXPECT_EQ(t.timing().jitter_us, 120.0f);
  EXPECT_EQ(t.timing().jitter_max_us, 120.0f);
  EXPECT_EQ(t.timing().overruns, 0);
  t.BeginTick(1085000, true, true);  // deadline 1060000 missed by more than a period
  EXPECT_EQ(t.timing().overruns, 1);
  EXPECT_EQ(t.deadline_us(), 1105000);
}

}  // namespace
}  // namespace g1::fsm
