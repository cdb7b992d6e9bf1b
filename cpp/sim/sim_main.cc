// g1_sim: the G1 plant on LCM. One thread: wait for LCM (and the keyboard) with a timeout,
// step the physics, publish. See docs/sim.md for the modes and the lockstep rule.
#include <poll.h>
#include <signal.h>
#include <termios.h>
#include <unistd.h>

#include <chrono>
#include <climits>
#include <cstdint>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <ctime>
#include <iterator>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "cli.h"
#include "dds_io.h"
#include "g1_motor_table.h"
#include "g1lcm/fsm_status_t.hpp"
#include "g1lcm/low_cmd_t.hpp"
#include "g1lcm/low_state_t.hpp"
#include "g1lcm/sim_control_t.hpp"
#include "g1lcm/sim_remote_t.hpp"
#include "g1lcm/sim_truth_t.hpp"
#include "operator_keys.h"
#include "plant.h"
#include "sim_keys.h"
#include "viewer.h"

namespace g1::sim {
namespace {

volatile std::sig_atomic_t g_stop = 0;
void OnSignal(int) { g_stop = 1; }

using Clock = std::chrono::steady_clock;

double WallSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

int64_t EpochMicros() {
  timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000 + ts.tv_nsec / 1000;
}

// True when the payload is exactly one Msg: no truncation, no trailing bytes, the type's
// fingerprint. LCM's decode returns -1 on error, so a size that is not a positive int fails first.
template <typename Msg>
bool DecodeExactly(const lcm::ReceiveBuffer* rbuf, Msg* msg) {
  if (rbuf->data_size == 0 || rbuf->data_size > static_cast<uint32_t>(INT_MAX)) return false;
  const int n = static_cast<int>(rbuf->data_size);
  return msg->decode(rbuf->data, 0, n) == n;
}

// Byte offset of sim_control_t.num_bodies in its encoding (fingerprint included), found by
// encoding the type with 0 and with 1 body: the first byte that differs is the last of the
// big-endian int32.
uint32_t NumBodiesOffset() {
  g1lcm::sim_control_t a{}, b{};
  b.num_bodies = 1;
  b.body_mass_scale = {1.0};
  std::vector<uint8_t> ea(a.getEncodedSize()), eb(b.getEncodedSize());
  a.encode(ea.data(), 0, static_cast<int>(ea.size()));
  b.encode(eb.data(), 0, static_cast<int>(eb.size()));
  size_t i = 0;
  while (i < ea.size() && ea[i] == eb[i]) ++i;
  return static_cast<uint32_t>(i - 3);
}

// LCM's decoder sizes body_mass_scale from num_bodies before it checks the payload's length,
// so a count that is negative or larger than the payload can hold is caught on the raw bytes.
bool NumBodiesFitsPayload(const lcm::ReceiveBuffer* rbuf, uint32_t offset) {
  if (rbuf->data_size < offset + 4) return false;
  const uint8_t* p = static_cast<const uint8_t*>(rbuf->data) + offset;
  const int32_t n = static_cast<int32_t>((uint32_t{p[0]} << 24) | (uint32_t{p[1]} << 16) |
                                         (uint32_t{p[2]} << 8) | uint32_t{p[3]});
  return n >= 0 && static_cast<uint64_t>(n) * 8 <= rbuf->data_size - offset - 4;
}

Pose PoseOf(const g1lcm::sim_control_t& msg) {
  Pose pose;
  for (int k = 0; k < 3; ++k) pose.base_pos_w[k] = msg.pose_base_pos_w[k];
  for (int k = 0; k < 4; ++k) pose.base_quat_wxyz[k] = msg.pose_base_quat_wxyz[k];
  for (int i = 0; i < kNumMotors; ++i) pose.joint_pos[i] = msg.pose_joint_pos[i];
  return pose;
}

PlantParams ParamsOf(const g1lcm::sim_control_t& msg) {
  PlantParams p;
  p.friction = msg.friction;
  p.body_mass_scale = msg.body_mass_scale;
  p.base_mass_add_kg = msg.base_mass_add_kg;
  for (int k = 0; k < 3; ++k) p.base_com_offset_m[k] = msg.base_com_offset_m[k];
  p.kp_scale = msg.kp_scale;
  p.kd_scale = msg.kd_scale;
  p.motor_strength = msg.motor_strength;
  p.noise = {msg.noise_q, msg.noise_dq, msg.noise_gyro, msg.noise_acc};
  p.latency_s = msg.latency_s;
  p.seed = static_cast<uint64_t>(msg.seed);
  return p;
}

// Raw, non-echoing terminal while alive; restores the original mode on destruction.
class RawTerminal {
 public:
  RawTerminal() {
    if (tcgetattr(STDIN_FILENO, &saved_) != 0) return;
    termios raw = saved_;
    raw.c_lflag &= ~(ICANON | ECHO);
    raw.c_cc[VMIN] = 0;
    raw.c_cc[VTIME] = 0;
    active_ = tcsetattr(STDIN_FILENO, TCSANOW, &raw) == 0;
  }
  ~RawTerminal() {
    if (active_) tcsetattr(STDIN_FILENO, TCSANOW, &saved_);
  }
  bool active() const { return active_; }

 private:
  termios saved_{};
  bool active_ = false;
};

class SimNode {
 public:
  SimNode(lcm::LCM* lcm, Plant* plant, const SimArgs& args, bool keyboard, Viewer* viewer = nullptr)
      : lcm_(lcm), plant_(plant), args_(args), keyboard_(keyboard), viewer_(viewer) {
    lcm_->subscribe("G1_LOW_CMD", &SimNode::OnLowCmd, this);
    lcm_->subscribe("G1_SIM_CONTROL", &SimNode::OnControl, this);
    if (viewer_) lcm_->subscribe("G1_FSM_STATUS", &SimNode::OnFsmStatus, this);
  }

  int Run() {
    start_ = Clock::now();
    switch (args_.mode) {
      case Mode::kRealtime: RunRealtime(); break;
      case Mode::kLockstep: RunLockstep(); break;
      case Mode::kFreerun: RunFreerun(); break;
    }
    const double wall = WallSince(start_);
    const double sim = plant_->sim_time_s();
    double rtf_cmd = 0.0;
    if (first_cmd_sim_s_) {
      const double w = WallSince(first_cmd_wall_);
      rtf_cmd = w > 0 ? (sim - *first_cmd_sim_s_) / w : 0.0;
    }
    if (viewer_ && !args_.screenshot_path.empty()) {
      viewer_->Frame(plant_->model(), plant_->data(), Overlay(), true);
      std::string why;
      if (!viewer_->SaveScreenshot(&why)) {
        std::fprintf(stderr, "g1_sim: --screenshot: %s\n", why.c_str());
        screenshot_failed_ = true;
      }
    }
    if (viewer_) std::fprintf(stderr, "g1_sim: %s\n", viewer_->Stats().c_str());
    std::fprintf(stderr,
                 "g1_sim: done: %.3f s simulated in %.3f s wall, real-time factor %.3f "
                 "(%.3f since the first command); "
                 "commands taken %lld, dropped %lld (non-finite %lld, undecodable %lld), "
                 "ignored %lld; controls dropped %lld\n",
                 sim, wall, wall > 0 ? sim / wall : 0.0, rtf_cmd,
                 static_cast<long long>(plant_->commands_applied()),
                 static_cast<long long>(CommandsDropped()),
                 static_cast<long long>(plant_->commands_dropped_nonfinite()),
                 static_cast<long long>(cmd_undecodable_), static_cast<long long>(cmd_ignored_),
                 static_cast<long long>(ControlsDropped()));
    return lcm_error_ || screenshot_failed_ ? 1 : 0;
  }

 private:
  bool Done() const {
    return g_stop || quit_ || lcm_error_ ||
           (args_.duration_s > 0 && plant_->sim_time_s() >= args_.duration_s - 1e-9);
  }

  int64_t CommandsDropped() const {
    return plant_->commands_dropped_nonfinite() + cmd_undecodable_ + (dds_ ? dds_->dropped() : 0);
  }
  int64_t ControlsDropped() const { return controls_dropped_ + plant_->controls_refused(); }

  // Waits up to timeout_s for LCM or keyboard input and handles at most one LCM message.
  void WaitAndHandle(double timeout_s) {
    pollfd fds[3] = {{lcm_->getFileno(), POLLIN, 0}, {STDIN_FILENO, POLLIN, 0},
                     {dds_ ? dds_->fd() : -1, POLLIN, 0}};
    const nfds_t n = 3;
    if (!keyboard_) fds[1].fd = -1;
    timespec ts;
    timeout_s = std::max(0.0, timeout_s);
    ts.tv_sec = static_cast<time_t>(timeout_s);
    ts.tv_nsec = static_cast<long>((timeout_s - static_cast<double>(ts.tv_sec)) * 1e9);
    const int r = ppoll(fds, n, &ts, nullptr);
    if (r <= 0) return;
    if (fds[0].revents & POLLIN) {
      if (lcm_->handle() != 0) lcm_error_ = true;
    }
    if (keyboard_ && (fds[1].revents & POLLIN)) ReadKeys();
    if (fds[2].revents & POLLIN) HandleDds();
  }

  void DrainLcm() {
    for (int k = 0; k < 1000 && !lcm_error_; ++k) {
      pollfd fd = {lcm_->getFileno(), POLLIN, 0};
      if (poll(&fd, 1, 0) <= 0 || !(fd.revents & POLLIN)) break;
      if (lcm_->handle() != 0) lcm_error_ = true;
    }
    if (dds_) HandleDds();
  }

  void RunRealtime() {
    const int every = static_cast<int>(std::lround(1.0 / (args_.state_rate_hz * plant_->dt_s())));
    Publish();
    auto deadline = Clock::now();
    const auto dt = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(plant_->dt_s()));
    double next_report = 10.0;
    double report_sim0 = 0.0, report_wall0 = 0.0;
    while (!Done()) {
      deadline += dt;
      for (auto now = Clock::now(); now < deadline && !Done(); now = Clock::now()) {
        WaitAndHandle(std::chrono::duration<double>(deadline - now).count());
      }
      if (Clock::now() - deadline > std::chrono::milliseconds(100)) deadline = Clock::now();
      if (!paused_) {
        plant_->Step();
      } else if (step_requested_) {
        step_requested_ = false;
        plant_->Advance(static_cast<int>(std::lround(args_.control_period_s / plant_->dt_s())));
      }
      // Paused, the plant keeps publishing its still state at the same rate (fresh seqs).
      if ((paused_ ? ++paused_ticks_ : plant_->step_count()) % every == 0) Publish();
      ViewerTick();
      const double wall = WallSince(start_);
      if (wall >= next_report) {
        std::fprintf(stderr, "g1_sim: t=%.1f s, real-time factor %.3f\n", plant_->sim_time_s(),
                     (plant_->sim_time_s() - report_sim0) / (wall - report_wall0));
        report_sim0 = plant_->sim_time_s();
        report_wall0 = wall;
        next_report = wall + 10.0;
      }
    }
  }

  void RunLockstep() {
    const int substeps = static_cast<int>(std::lround(args_.control_period_s / plant_->dt_s()));
    Publish();
    while (!Done()) {
      got_cmd_ = false;
      auto resend_at = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                          std::chrono::duration<double>(args_.resend_s));
      while (!got_cmd_ && !g_stop && !quit_ && !lcm_error_) {
        const auto now = Clock::now();
        if (now >= resend_at) {
          Republish();
          resend_at = now + std::chrono::duration_cast<Clock::duration>(
                                std::chrono::duration<double>(args_.resend_s));
        }
        WaitAndHandle(std::min(0.01, std::chrono::duration<double>(resend_at - Clock::now()).count()));
        ViewerTick();
      }
      if (!got_cmd_) break;
      plant_->Advance(substeps);
      Publish();
      ViewerTick();
    }
  }

  void RunFreerun() {
    const int substeps = static_cast<int>(std::lround(args_.control_period_s / plant_->dt_s()));
    Publish();
    auto resend_at = Clock::now();
    while (!first_cmd_sim_s_ && !g_stop && !quit_ && !lcm_error_) {
      if (Clock::now() >= resend_at) {
        Republish();
        resend_at = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                       std::chrono::duration<double>(args_.resend_s));
      }
      WaitAndHandle(std::chrono::duration<double>(resend_at - Clock::now()).count());
    }
    while (!Done()) {
      DrainLcm();
      while (keyboard_ && !quit_) {
        pollfd fd = {STDIN_FILENO, POLLIN, 0};
        if (poll(&fd, 1, 0) <= 0) break;
        ReadKeys();
      }
      plant_->Advance(substeps);
      Publish();
      ViewerTick();
    }
  }

  void Publish() {
    ++seq_;
    const Sample m = plant_->Measure();
    const Sample& t = plant_->Truth();
    const int64_t utime = args_.mode == Mode::kRealtime ? EpochMicros()
                                                        : static_cast<int64_t>(std::llround(t.time_s * 1e6));
    g1lcm::sim_truth_t truth{};
    truth.utime = utime;
    truth.seq = seq_;
    truth.sim_time_s = t.time_s;
    for (int k = 0; k < 3; ++k) {
      truth.base_pos_w[k] = t.base_pos_w[k];
      truth.base_lin_vel_w[k] = t.base_lin_vel_w[k];
      truth.base_ang_vel_b[k] = t.base_ang_vel_b[k];
    }
    for (int k = 0; k < 4; ++k) truth.base_quat_wxyz[k] = t.base_quat_wxyz[k];
    for (int k = 0; k < 2; ++k) {
      truth.foot_force_n[k] = static_cast<float>(t.foot_force_n[k]);
      truth.foot_contact[k] = t.foot_force_n[k] > 0.0 ? 1 : 0;
    }
    const SupportTally support = plant_->TakeSupport();
    const int64_t tally[4] = {support.steps, support.left, support.right, support.both};
    for (int k = 0; k < 4; ++k) truth.support_substeps[k] = static_cast<int32_t>(tally[k]);
    truth.motors_limp = plant_->motors_limp();
    truth.band_active = plant_->band_active();
    truth.commands_applied = plant_->commands_applied();
    truth.commands_dropped = CommandsDropped();
    truth.controls_dropped = ControlsDropped();
    for (int i = 0; i < kNumMotors; ++i) {
      truth.joint_pos[i] = t.q[i];
      truth.joint_vel[i] = t.dq[i];
      truth.joint_tau[i] = static_cast<float>(t.tau[i]);
    }
    truth.nonfoot_force_max_n = static_cast<float>(support.nonfoot_force_max_n);

    state_ = g1lcm::low_state_t{};
    state_.utime = utime;
    state_.seq = seq_;
    for (int i = 0; i < kNumMotors; ++i) {
      state_.q[i] = static_cast<float>(m.q[i]);
      state_.dq[i] = static_cast<float>(m.dq[i]);
      state_.tau_est[i] = static_cast<float>(m.tau[i]);
    }
    for (int k = 0; k < 4; ++k) state_.imu_quat_wxyz[k] = static_cast<float>(m.imu_quat_wxyz[k]);
    for (int k = 0; k < 3; ++k) {
      state_.imu_gyro_b[k] = static_cast<float>(m.imu_gyro_b[k]);
      state_.imu_acc_b[k] = static_cast<float>(m.imu_acc_b[k]);
    }
    truth_ = truth;
    lcm_->publish("G1_SIM_TRUTH", &truth_);
    state_.tick = std::llround(t.time_s * 1000.0);
    if (dds_) {
      dds_->PublishState(m, t.time_s, plant_->motors_limp());
    } else {
      lcm_->publish("G1_LOW_STATE", &state_);
    }
  }

  void Republish() {
    lcm_->publish("G1_SIM_TRUTH", &truth_);
    if (dds_) {
      dds_->Republish();
    } else {
      lcm_->publish("G1_LOW_STATE", &state_);
    }
  }

  void OnLowCmd(const lcm::ReceiveBuffer* rbuf, const std::string&) {
    g1lcm::low_cmd_t msg;
    if (dds_) {  // --dds: commands come from rt/lowcmd only
      ++cmd_ignored_;
      return;
    }
    if (!DecodeExactly(rbuf, &msg)) {
      ++cmd_undecodable_;
      return;
    }
    if (args_.mode == Mode::kLockstep) {
      if (msg.seq != seq_ || (last_cmd_seq_ && *last_cmd_seq_ == msg.seq)) {
        ++cmd_ignored_;
        return;
      }
      last_cmd_seq_ = msg.seq;
      got_cmd_ = true;
    }
    MotorCommand cmd;
    for (int i = 0; i < kNumMotors; ++i) {
      cmd.q_des[i] = msg.q_des[i];
      cmd.dq_des[i] = msg.dq_des[i];
      cmd.kp[i] = msg.kp[i];
      cmd.kd[i] = msg.kd[i];
      cmd.tau_ff[i] = msg.tau_ff[i];
    }
    ApplyCommand(cmd, msg.seq);
  }

  void ApplyCommand(const MotorCommand& cmd, int64_t seq) {
    if (!first_cmd_sim_s_) {
      first_cmd_sim_s_ = plant_->sim_time_s();
      first_cmd_wall_ = Clock::now();
    }
    if (!plant_->SetCommand(cmd) && plant_->commands_dropped_nonfinite() <= 10) {
      std::fprintf(stderr, "g1_sim: low_cmd seq %lld has a non-finite value: dropped, motors limp\n",
                   static_cast<long long>(seq));
    }
  }

  // --dds: the commands waiting on rt/lowcmd (checked by DdsPort). Lockstep takes the first that
  // echoes the published state's tick (g1_bridge --echo-tick), as the LCM path takes cmd.seq.
  void HandleDds() {
    DdsCommand c;
    while (dds_->Take(&c)) {
      if (args_.mode == Mode::kLockstep) {
        if (got_cmd_ || !c.echo || c.echo_tick != dds_->tick()) {
          ++cmd_ignored_;
          continue;
        }
        got_cmd_ = true;
      }
      ApplyCommand(c.cmd, c.echo_tick);
    }
  }

  void OnRemote(const lcm::ReceiveBuffer* rbuf, const std::string&) {
    g1lcm::sim_remote_t msg;
    if (!dds_ || !DecodeExactly(rbuf, &msg)) return;
    dds_->SetRemote(reinterpret_cast<const uint8_t*>(msg.wireless_remote), 40);
  }

 public:
  // --dds: states go to rt/lowstate, commands come from rt/lowcmd, the remote from G1_SIM_REMOTE.
  void AttachDds(DdsPort* dds) {
    dds_ = dds;
    lcm_->subscribe("G1_SIM_REMOTE", &SimNode::OnRemote, this);
  }

 private:

  void OnControl(const lcm::ReceiveBuffer* rbuf, const std::string&) {
    g1lcm::sim_control_t msg;
    if (!NumBodiesFitsPayload(rbuf, num_bodies_offset_) || !DecodeExactly(rbuf, &msg)) {
      ++controls_dropped_;
      std::fprintf(stderr, "g1_sim: undecodable message on G1_SIM_CONTROL dropped\n");
      return;
    }
    std::string why;      // refused here: counted in controls_dropped_
    std::string refused;  // refused by the plant: counted in plant_->controls_refused()
    switch (msg.action) {
      case g1lcm::sim_control_t::RESET_STAND: plant_->ResetStand(); break;
      case g1lcm::sim_control_t::RESET_PRONE: plant_->ResetProne(); break;
      case g1lcm::sim_control_t::RESET_SUPINE: plant_->ResetSupine(); break;
      case g1lcm::sim_control_t::RESET_FALLEN: plant_->ResetFallen(static_cast<uint64_t>(msg.seed)); break;
      case g1lcm::sim_control_t::RESET_SIDE: plant_->ResetSide(static_cast<uint64_t>(msg.seed)); break;
      case g1lcm::sim_control_t::PUSH:
        if (!std::isfinite(msg.push_impulse_w[0]) || !std::isfinite(msg.push_impulse_w[1]) ||
            !std::isfinite(msg.push_impulse_w[2])) {
          why = "push_impulse_w is not finite";
        } else {
          plant_->Push({msg.push_impulse_w[0], msg.push_impulse_w[1], msg.push_impulse_w[2]});
        }
        break;
      case g1lcm::sim_control_t::BAND_ON: plant_->BandOn(); break;
      case g1lcm::sim_control_t::BAND_LOWER:
        if (!(msg.band_lower_m > 0.0) || !std::isfinite(msg.band_lower_m)) {
          why = "band_lower_m must be a positive number of metres";
        } else if (!plant_->band_active()) {
          why = "the band is off";
        } else {
          plant_->BandLower(msg.band_lower_m);
        }
        break;
      case g1lcm::sim_control_t::BAND_OFF: plant_->BandOff(); break;
      case g1lcm::sim_control_t::RESET_POSE: plant_->ResetPose(PoseOf(msg), &refused); break;
      case g1lcm::sim_control_t::RANDOMIZE: plant_->Randomize(ParamsOf(msg), &refused); break;
      default: why = "unknown action " + std::to_string(msg.action);
    }
    if (!why.empty()) ++controls_dropped_;
    if (!why.empty() || !refused.empty()) {
      std::fprintf(stderr, "g1_sim: sim_control seq %lld (action %d) refused: %s\n",
                   static_cast<long long>(msg.seq), msg.action, (why + refused).c_str());
    }
  }

  void ReadKeys() {
    unsigned char buf[64];
    const ssize_t n = read(STDIN_FILENO, buf, sizeof(buf));
    if (n <= 0) {
      keyboard_ = false;
      return;
    }
    int keys[64];
    const int k = common::DecodeTerminalKeys(buf, static_cast<size_t>(n), keys, 64);
    for (int i = 0; i < k; ++i) HandleKey(keys[i]);
  }

  // One key from the terminal or the viewer window (cpp/sim/sim_keys.h).
  void HandleKey(int key) {
    const double j = args_.push_impulse_ns;
    switch (KeyToSimAction(key)) {
      case SimAction::kResetStand: plant_->ResetStand(); break;
      case SimAction::kResetProne: plant_->ResetProne(); break;
      case SimAction::kResetSupine: plant_->ResetSupine(); break;
      case SimAction::kResetFallen: plant_->ResetFallen(args_.seed + (++fallen_count_)); break;
      case SimAction::kResetSide: plant_->ResetSide(++side_count_); break;
      case SimAction::kPushForward: plant_->Push({j, 0, 0}); break;
      case SimAction::kPushBackward: plant_->Push({-j, 0, 0}); break;
      case SimAction::kPushLeft: plant_->Push({0, j, 0}); break;
      case SimAction::kPushRight: plant_->Push({0, -j, 0}); break;
      case SimAction::kBandOn: plant_->BandOn(); break;
      case SimAction::kBandLower: plant_->BandLower(args_.plant.band.lower_step_m); break;
      case SimAction::kBandOff: plant_->BandOff(); break;
      case SimAction::kToggleFollow:
      case SimAction::kToggleContactPoints:
      case SimAction::kToggleContactForces:
        if (!viewer_) {
          std::fprintf(stderr, "g1_sim: no viewer: '%c' changes nothing\n", key);
        } else if (KeyToSimAction(key) == SimAction::kToggleFollow) {
          viewer_->ToggleFollow();
        } else if (KeyToSimAction(key) == SimAction::kToggleContactPoints) {
          viewer_->ToggleContactPoints();
        } else {
          viewer_->ToggleContactForces();
        }
        break;
      case SimAction::kPause:
        if (args_.mode != Mode::kRealtime) {
          std::fprintf(stderr, "g1_sim: pause only in --realtime (in lockstep g1_fsm would see a stale plant and damp)\n");
        } else {
          paused_ = !paused_;
          std::fprintf(stderr, "g1_sim: %s at t=%.3f s\n", paused_ ? "paused (A: one step)" : "resumed",
                       plant_->sim_time_s());
        }
        break;
      case SimAction::kStep:
        if (paused_) step_requested_ = true;
        else std::fprintf(stderr, "g1_sim: A steps only while paused (Z pauses)\n");
        break;
      case SimAction::kHelp: std::fprintf(stderr, "%s", SimKeyHelp().c_str()); break;
      case SimAction::kQuit: quit_ = true; break;
      case SimAction::kNone: {
        const std::string hint = SimUnboundKeyHint(key);
        if (!hint.empty()) std::fprintf(stderr, "g1_sim: %s\n", hint.c_str());
        break;
      }
    }
  }

  // G1_FSM_STATUS, for the viewer's overlay only.
  void OnFsmStatus(const lcm::ReceiveBuffer* rbuf, const std::string&) {
    g1lcm::fsm_status_t msg;
    if (DecodeExactly(rbuf, &msg)) {
      fsm_status_ = msg;
      have_fsm_status_ = true;
    }
  }

  ViewerOverlay Overlay() const {
    using S = g1lcm::fsm_status_t;
    ViewerOverlay o;
    o.have_fsm = have_fsm_status_;
    if (have_fsm_status_) {
      const S& f = fsm_status_;
      o.fsm_state = f.state == S::PASSIVE ? "PASSIVE" : f.state == S::STAND ? "STAND"
                  : f.state == S::POLICY ? "POLICY" : f.state == S::FAST ? "FAST"
                  : f.state == S::DAMP ? "DAMP" : "?";
      o.fast_mode = f.fast_mode;
      o.cmd[0] = f.cmd_vx;
      o.cmd[1] = f.cmd_vy;
      o.cmd[2] = f.cmd_wz;
      static constexpr struct { int32_t bit; const char* name; } kFaults[] = {
          {S::FAULT_STALE_STATE, "STALE_STATE"}, {S::FAULT_NAN_STATE, "NAN_STATE"},
          {S::FAULT_NAN_ACTION, "NAN_ACTION"}, {S::FAULT_POLICY_ERROR, "POLICY_ERROR"},
          {S::FAULT_ESTOP, "ESTOP"}, {S::FAULT_NOT_UPRIGHT, "NOT_UPRIGHT"},
          {S::FAULT_FROZEN_STATE, "FROZEN_STATE"}, {S::FAULT_OPERATOR_OVERFLOW, "OPERATOR_OVERFLOW"}};
      for (const auto& ft : kFaults) {
        if (f.fault_bits & ft.bit) o.faults += (o.faults.empty() ? "" : "|") + std::string(ft.name);
      }
      if (o.faults.empty()) o.faults = f.fault_bits ? "other" : "none";
    }
    const Sample& t = plant_->Truth();
    const double w = t.base_quat_wxyz[0], x = t.base_quat_wxyz[1], y = t.base_quat_wxyz[2], z = t.base_quat_wxyz[3];
    const double yaw = std::atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z));
    o.meas[0] = std::cos(yaw) * t.base_lin_vel_w[0] + std::sin(yaw) * t.base_lin_vel_w[1];
    o.meas[1] = -std::sin(yaw) * t.base_lin_vel_w[0] + std::cos(yaw) * t.base_lin_vel_w[1];
    o.meas[2] = t.base_ang_vel_b[2];
    o.sim_time_s = plant_->sim_time_s();
    o.paused = paused_;
    o.follow = viewer_ && viewer_->follow();
    o.mode = args_.mode == Mode::kRealtime ? "realtime" : args_.mode == Mode::kLockstep ? "lockstep" : "freerun";
    return o;
  }

  // Draws a frame when one is due and takes the window's keys; closing the window quits.
  void ViewerTick() {
    if (!viewer_) return;
    viewer_->Frame(plant_->model(), plant_->data(), Overlay(), false);
    for (int key : viewer_->TakeKeys()) HandleKey(key);
    if (viewer_->ShouldClose()) quit_ = true;
  }

  lcm::LCM* lcm_;
  Plant* plant_;
  const SimArgs& args_;
  bool keyboard_;
  Clock::time_point start_;
  int64_t seq_ = -1;
  std::optional<int64_t> last_cmd_seq_;
  std::optional<double> first_cmd_sim_s_;
  Clock::time_point first_cmd_wall_;
  bool got_cmd_ = false;
  bool quit_ = false;
  bool lcm_error_ = false;
  int64_t cmd_undecodable_ = 0;
  int64_t cmd_ignored_ = 0;  // lockstep: seq not the last published one, or already answered
  int64_t controls_dropped_ = 0;  // undecodable, unknown action, bad PUSH or BAND_LOWER
  const uint32_t num_bodies_offset_ = NumBodiesOffset();
  uint64_t fallen_count_ = 0;
  uint64_t side_count_ = 0;
  g1lcm::low_state_t state_{};
  DdsPort* dds_ = nullptr;
  g1lcm::sim_truth_t truth_{};
  Viewer* viewer_;
  g1lcm::fsm_status_t fsm_status_{};
  bool have_fsm_status_ = false;
  bool paused_ = false;
  bool step_requested_ = false;
  int64_t paused_ticks_ = 0;
  bool screenshot_failed_ = false;
};

std::string DefaultModel() {
  const std::string rel = "assets/g1/scene.xml";
  if (access(rel.c_str(), R_OK) == 0) return rel;
#ifdef SDAMP_SOURCE_DIR
  return std::string(SDAMP_SOURCE_DIR) + "/" + rel;
#else
  return rel;
#endif
}

int Main(int argc, char** argv) {
  const ParseResult parsed = ParseArgs(std::vector<std::string>(argv + 1, argv + argc));
  if (!parsed.ok) {
    std::fprintf(stderr, "g1_sim: %s\n", parsed.error.c_str());
    return 2;
  }
  const SimArgs& args = parsed.args;
  if (args.help) {
    std::fputs(HelpText().c_str(), stdout);
    return 0;
  }
  const std::string model = args.model_path.empty() ? DefaultModel() : args.model_path;
  // Motor i (LCM slot i) is the joint kMotorJointNames[i] of the generated table (g1.py).
  static_assert(g1::common::kNumMotors == kNumMotors, "motor table and LCM arrays disagree");
  const std::vector<std::string> motor_names(std::begin(g1::common::kMotorJointNames),
                                             std::end(g1::common::kMotorJointNames));
  std::unique_ptr<Plant> plant;
  try {
    plant = Plant::Load(model, args.plant, motor_names);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "g1_sim: %s\n", e.what());
    return 2;
  }
  if (args.list_motors) {
    const ModelIndex& ix = plant->index();
    for (int i = 0; i < kNumMotors; ++i) {
      std::printf("%d %s %.17g %.17g\n", i, ix.motor_names[i].c_str(), ix.tau_min[i], ix.tau_max[i]);
    }
    return 0;
  }
  switch (args.scenario) {
    case Scenario::kStand: break;
    case Scenario::kProne: plant->ResetProne(); break;
    case Scenario::kSupine: plant->ResetSupine(); break;
    case Scenario::kSide: plant->ResetSide(args.seed); break;
    case Scenario::kFallen: plant->ResetFallen(args.seed); break;
    case Scenario::kBand: plant->BandOn(); break;
  }

  lcm::LCM lcm(args.lcm_url);
  if (!lcm.good()) {
    std::fprintf(stderr, "g1_sim: cannot open LCM (url '%s')\n", args.lcm_url.c_str());
    return 1;
  }
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  std::optional<RawTerminal> term;
  if (args.keyboard && isatty(STDIN_FILENO)) term.emplace();
  const bool keyboard = term && term->active();
  // A viewer with --viewer, or by default when there is a display and a person at a terminal.
  std::unique_ptr<Viewer> viewer;
  std::string no_viewer = "--headless";
  if (args.viewer || (!args.headless && isatty(STDIN_FILENO))) {
    ViewerOptions vo;
    vo.width = args.width;
    vo.height = args.height;
    vo.screenshot_path = args.screenshot_path;
    viewer = Viewer::Open(plant->model(), vo, &no_viewer);
    if (!viewer && args.viewer) {
      std::fprintf(stderr, "g1_sim: --viewer: %s\n", no_viewer.c_str());
      return 2;
    }
  } else if (!args.headless) {
    no_viewer = "stdin is not a terminal; --viewer opens one";
  }
  const char* mode = args.mode == Mode::kRealtime ? "realtime" : args.mode == Mode::kLockstep ? "lockstep" : "freerun";
  std::fprintf(stderr, "g1_sim: %s, MuJoCo %s, dt %g s, %s, scenario %s, %s, %s\n", model.c_str(),
               mj_versionString(), plant->dt_s(), mode, ScenarioName(args.scenario),
               keyboard ? "keyboard on (H: help; Shift+letter)" : "no keyboard",
               viewer ? "viewer on" : ("headless (" + no_viewer + ")").c_str());
  SimNode node(&lcm, plant.get(), args, keyboard, viewer.get());
  std::unique_ptr<DdsPort> dds;
  if (args.dds.enabled) {
    std::string why;
    dds = DdsPort::Open(args.dds, &why);
    if (!dds) {
      std::fprintf(stderr, "g1_sim: %s\n", why.c_str());
      return DdsPort::Built() ? 1 : 2;
    }
    node.AttachDds(dds.get());
    std::fprintf(stderr, "g1_sim: DDS domain %d, interface %s, mode_machine %d: rt/lowstate out, rt/lowcmd in\n",
                 args.dds.domain, args.dds.interface.c_str(), args.dds.mode_machine);
  }
  const int rc = node.Run();
  if (dds) std::fprintf(stderr, "g1_sim: dds: %s\n", dds->Summary().c_str());
  return rc;
}

}  // namespace
}  // namespace g1::sim

int main(int argc, char** argv) { return g1::sim::Main(argc, argv); }
