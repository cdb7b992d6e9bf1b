// g1_bridge: g1_fsm's LCM channels <-> the G1's DDS low-level topics, and the robot's remote as
// operator input. One thread: poll() on the LCM socket and the DDS reader's eventfd.
// docs/robot.md: flags, the remote table, faults, the take-over procedure.
#include <poll.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <climits>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "bridge_core.h"
#include "bundle.h"
#include "dds_link.h"
#include "g1lcm/fsm_status_t.hpp"
#include "g1lcm/operator_t.hpp"
#include "remote.h"

namespace g1::bridge {
namespace {

volatile std::sig_atomic_t g_stop = 0;
void OnSignal(int) { g_stop = 1; }

int64_t MonotonicUs() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000 + ts.tv_nsec / 1000;
}

constexpr char kUsage[] =
    "usage: g1_bridge --policy BUNDLE_DIR [--network-interface IF] [--domain N] [--lcm-url URL]\n"
    "                 [--dry-run] [--no-remote] [--echo-tick] [--status-period S] [--help]\n"
    "  --policy DIR             the bundle g1_fsm runs: damping.kd (damping before g1_fsm's first\n"
    "                           damping command) and commands.normal/fast (the remote's sticks)\n"
    "  --network-interface IF   the interface to the robot (e.g. enp3s0), or lo for g1_sim --dds;\n"
    "                           default: Cyclone DDS's own choice ($CYCLONEDDS_URI)\n"
    "  --domain N               DDS domain: 0 the robot (default), 1 g1_sim --dds\n"
    "  --lcm-url URL            LCM provider (default: LCM's default)\n"
    "  --dry-run                decode and print once per status period; send nothing (no DDS\n"
    "                           command, no LCM message)\n"
    "  --no-remote              do not turn the robot's remote into G1_OPERATOR requests\n"
    "  --echo-tick              for g1_sim --dds --lockstep only, never the robot: LowCmd_.reserve\n"
    "                           carries the tick of the state a command answers\n"
    "  --status-period S        seconds between status lines on stderr (default 2)\n"
    "  --help                   this text\n"
    "DDS rt/lowstate -> LCM G1_LOW_STATE (CRC checked, bad ones dropped); LCM G1_LOW_CMD ->\n"
    "rt/lowcmd on arrival and again with every state while it is at most 50 ms old (mode_machine\n"
    "of the latest state, CRC filled; nothing before the first valid state; damping while no\n"
    "command is that fresh); remote -> G1_OPERATOR; G1_FSM_STATUS\n"
    "read for the fast mode. Exit status: 0 stopped, 1 runtime failure, 2 bad flag or bundle.\n";

struct Args {
  std::string policy_dir;
  std::string iface;
  int domain = 0;
  std::string lcm_url;
  bool dry_run = false;
  bool remote = true;
  bool echo_tick = false;
  double status_period_s = 2.0;
};

int Bad(const std::string& why) {
  std::fprintf(stderr, "g1_bridge: %s\n%s", why.c_str(), kUsage);
  return 2;
}

// -1: run; otherwise the exit status.
int ParseArgs(int argc, char** argv, Args* a) {
  for (int i = 1; i < argc; ++i) {
    const std::string f = argv[i];
    auto value = [&](std::string* out) {
      if (i + 1 >= argc) return false;
      *out = argv[++i];
      return true;
    };
    std::string v;
    if (f == "--help" || f == "-h") {
      std::fputs(kUsage, stdout);
      return 0;
    } else if (f == "--policy") {
      if (!value(&a->policy_dir) || a->policy_dir.empty()) return Bad("--policy: missing BUNDLE_DIR");
    } else if (f == "--network-interface") {
      if (!value(&a->iface) || a->iface.empty()) return Bad("--network-interface: missing IF");
      for (char c : a->iface) {
        if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-' || c == ':')) {
          return Bad("--network-interface: '" + a->iface + "' is not an interface name");
        }
      }
    } else if (f == "--domain") {
      if (!value(&v)) return Bad("--domain: missing N");
      char* end = nullptr;
      errno = 0;
      const long d = std::strtol(v.c_str(), &end, 10);
      if (v.empty() || *end != '\0' || errno != 0 || d < 0 || d > 232) {
        return Bad("--domain: expected an integer in 0..232, got '" + v + "'");
      }
      a->domain = static_cast<int>(d);
    } else if (f == "--lcm-url") {
      if (!value(&a->lcm_url) || a->lcm_url.empty()) return Bad("--lcm-url: missing URL");
    } else if (f == "--dry-run") {
      a->dry_run = true;
    } else if (f == "--no-remote") {
      a->remote = false;
    } else if (f == "--echo-tick") {
      a->echo_tick = true;
    } else if (f == "--status-period") {
      if (!value(&v)) return Bad("--status-period: missing S");
      char* end = nullptr;
      const double s = std::strtod(v.c_str(), &end);
      if (v.empty() || *end != '\0' || !(s > 0.0) || s > 3600.0) {
        return Bad("--status-period: expected seconds in (0, 3600], got '" + v + "'");
      }
      a->status_period_s = s;
    } else {
      return Bad("unknown argument '" + f + "'");
    }
  }
  if (a->policy_dir.empty()) return Bad("--policy BUNDLE_DIR is required");
  return -1;
}

ModeRanges RangesOf(const common::CommandRanges& r) {
  auto f = [](const common::Range& x) { return VelocityRange{static_cast<float>(x.lo), static_cast<float>(x.hi)}; };
  return ModeRanges{f(r.vx), f(r.vy), f(r.wz)};
}

class Node {
 public:
  Node(const Args& args, const BridgeOptions& options, const ModeRanges& normal, const ModeRanges& fast,
       lcm::LCM* lcm, DdsParticipant* dds)
      : args_(args), core_(options), remote_(normal, fast), lcm_(lcm),
        state_reader_(*dds, &unitree_hg_msg_dds__LowState__desc, kTopicLowState, 16),
        cmd_writer_(*dds, &unitree_hg_msg_dds__LowCmd__desc, kTopicLowCmd) {
    lcm_->subscribe("G1_LOW_CMD", &Node::OnLowCmdRaw, this);
    lcm_->subscribe("G1_FSM_STATUS", &Node::OnStatusRaw, this);
  }

  int Run() {
    const int64_t period_us = static_cast<int64_t>(args_.status_period_s * 1e6);
    int64_t next_status = MonotonicUs() + period_us;
    while (!g_stop) {
      pollfd fds[2] = {{lcm_->getFileno(), POLLIN, 0}, {state_reader_.fd(), POLLIN, 0}};
      const int64_t wait_ms = std::max<int64_t>(0, (next_status - MonotonicUs()) / 1000 + 1);
      const int r = poll(fds, 2, static_cast<int>(std::min<int64_t>(wait_ms, 100)));
      if (r < 0 && errno != EINTR) {
        std::fprintf(stderr, "g1_bridge: poll: %s\n", std::strerror(errno));
        return 1;
      }
      if (r > 0 && (fds[1].revents & POLLIN)) DrainStates();
      if (r > 0 && (fds[0].revents & POLLIN)) {
        if (lcm_->handleTimeout(0) < 0) {
          std::fprintf(stderr, "g1_bridge: LCM failed\n");
          return 1;
        }
      }
      const int64_t now = MonotonicUs();
      if (now >= next_status) {
        PrintStatus();
        next_status = now + period_us;
      }
    }
    PrintStatus();
    return 0;
  }

 private:
  void DrainStates() {
    state_reader_.ClearWake();
    LowState s;
    while (state_reader_.Take(&s)) {
      if (!core_.OnLowState(s, &state_msg_)) continue;
      last_state_ = s;
      if (!args_.dry_run) {
        Publish("G1_LOW_STATE", state_msg_);
        LowCmd cmd;
        if (core_.OnStateSend(MonotonicUs(), &cmd) != BridgeCore::StateSend::kNone) Send(cmd);
      }
      if (args_.remote) {
        OperatorRequest req;
        if (remote_.Update(DecodeRemote(s.wireless_remote), s.tick, fsm_fast_, &req)) {
          ++operator_out_;
          if (!args_.dry_run) PublishOperator(req);
        }
      }
    }
  }

  void OnLowCmdRaw(const lcm::ReceiveBuffer* rbuf, const std::string&) {
    g1lcm::low_cmd_t c;
    if (rbuf->data_size == 0 || rbuf->data_size > static_cast<uint32_t>(INT_MAX) ||
        c.decode(rbuf->data, 0, static_cast<int>(rbuf->data_size)) != static_cast<int>(rbuf->data_size)) {
      ++cmds_undecodable_;
      return;
    }
    LowCmd out;
    if (core_.OnLowCmd(c, MonotonicUs(), &out) && !args_.dry_run) Send(out);
  }

  void OnStatusRaw(const lcm::ReceiveBuffer* rbuf, const std::string&) {
    g1lcm::fsm_status_t st;
    if (rbuf->data_size == 0 || rbuf->data_size > static_cast<uint32_t>(INT_MAX) ||
        st.decode(rbuf->data, 0, static_cast<int>(rbuf->data_size)) != static_cast<int>(rbuf->data_size)) {
      return;
    }
    fsm_fast_ = st.fast_mode;
  }

  void Send(const LowCmd& cmd) {
    if (!cmd_writer_.Write(&cmd)) ++dds_write_errors_;
  }

  template <typename Msg>
  void Publish(const char* channel, const Msg& msg) {
    const int n = msg.getEncodedSize();
    if (static_cast<size_t>(n) > buf_.size()) buf_.resize(static_cast<size_t>(n));
    if (msg.encode(buf_.data(), 0, n) == n) lcm_->publish(channel, buf_.data(), n);
  }

  void PublishOperator(const OperatorRequest& r) {
    g1lcm::operator_t m{};
    m.utime = MonotonicUs();
    m.seq = ++operator_seq_;
    m.request_state = r.request_state;
    m.fast_mode = r.fast_mode;
    m.vx = r.vx;
    m.vy = r.vy;
    m.wz = r.wz;
    m.estop = r.estop;
    Publish("G1_OPERATOR", m);
  }

  void PrintStatus() {
    const BridgeCounters& c = core_.counters();
    std::fprintf(stderr,
                 "g1_bridge: states in %lld (crc bad %lld, repeated %lld) out %lld | cmds in %lld "
                 "out %lld (stale %lld, non-finite %lld, before state %lld, undecodable %lld) | "
                 "re-sent %lld, damping %lld | operator %lld (e-stops %lld) | mode_machine %d, tick %lld, "
                 "readers %d%s\n",
                 static_cast<long long>(c.states_in), static_cast<long long>(c.states_crc_bad),
                 static_cast<long long>(c.states_repeated), static_cast<long long>(c.states_out),
                 static_cast<long long>(c.cmds_in), static_cast<long long>(c.cmds_out),
                 static_cast<long long>(c.cmds_stale), static_cast<long long>(c.cmds_nonfinite),
                 static_cast<long long>(c.cmds_before_state), static_cast<long long>(cmds_undecodable_),
                 static_cast<long long>(c.cmds_resent), static_cast<long long>(c.damping_out), static_cast<long long>(operator_out_),
                 static_cast<long long>(remote_.estops()), c.mode_machine,
                 static_cast<long long>(c.last_tick), cmd_writer_.matched(),
                 dds_write_errors_ ? (", DDS write errors " + std::to_string(dds_write_errors_)).c_str() : "");
    if (core_.have_state()) {
      const auto [slot, celsius] = HottestMotor(last_state_);
      std::fprintf(stderr, "g1_bridge: hottest motor %s %d C\n", common::kMotorJointNames[slot], celsius);
    }
    if (args_.dry_run && core_.have_state()) {
      const LowState& s = last_state_;
      const RemoteSample rs = DecodeRemote(s.wireless_remote);
      std::fprintf(stderr,
                   "g1_bridge: dry run: tick %u mode_pr %u mode_machine %u quat wxyz [%.4f %.4f %.4f "
                   "%.4f] gyro [%.3f %.3f %.3f] q0..5 [%.3f %.3f %.3f %.3f %.3f %.3f] remote buttons "
                   "0x%04x lx %.2f ly %.2f rx %.2f ry %.2f\n",
                   s.tick, s.mode_pr, s.mode_machine, s.imu_state.quaternion[0], s.imu_state.quaternion[1],
                   s.imu_state.quaternion[2], s.imu_state.quaternion[3], s.imu_state.gyroscope[0],
                   s.imu_state.gyroscope[1], s.imu_state.gyroscope[2], s.motor_state[0].q, s.motor_state[1].q,
                   s.motor_state[2].q, s.motor_state[3].q, s.motor_state[4].q, s.motor_state[5].q, rs.buttons,
                   rs.lx, rs.ly, rs.rx, rs.ry);
    }
  }

  const Args& args_;
  BridgeCore core_;
  RemoteOperator remote_;
  lcm::LCM* lcm_;
  DdsReader state_reader_;
  DdsWriter cmd_writer_;
  g1lcm::low_state_t state_msg_{};
  LowState last_state_{};
  std::vector<uint8_t> buf_ = std::vector<uint8_t>(4096);
  bool fsm_fast_ = false;
  int64_t operator_seq_ = 0;
  int64_t operator_out_ = 0;
  int64_t cmds_undecodable_ = 0;
  int64_t dds_write_errors_ = 0;
};

int Main(int argc, char** argv) {
  Args args;
  const int parsed = ParseArgs(argc, argv, &args);
  if (parsed >= 0) return parsed;
  common::Bundle bundle;
  try {
    bundle = common::LoadBundle(args.policy_dir);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "g1_bridge: bad policy bundle %s: %s\n", args.policy_dir.c_str(), e.what());
    return 2;
  }
  BridgeOptions options;
  for (int j = 0; j < common::kNumJoints; ++j) {
    options.default_damping_kd[bundle.motor_index[j]] = static_cast<float>(bundle.damping.kd[j]);
  }
  options.echo_tick = args.echo_tick;
  lcm::LCM lcm(args.lcm_url);
  if (!lcm.good()) {
    std::fprintf(stderr, "g1_bridge: cannot open LCM (--lcm-url '%s')\n", args.lcm_url.c_str());
    return 1;
  }
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  try {
    DdsParticipant dds(args.domain, args.iface);
    Node node(args, options, RangesOf(bundle.commands.normal), RangesOf(bundle.commands.fast), &lcm, &dds);
    std::fprintf(stderr, "g1_bridge: DDS domain %d, interface %s; bundle '%s'; %s%s%s\n", args.domain,
                 args.iface.empty() ? "(Cyclone's default)" : args.iface.c_str(), bundle.name.c_str(),
                 args.dry_run ? "dry run (sends nothing)" : "forwarding",
                 args.remote ? ", remote on" : ", remote off", args.echo_tick ? ", echo-tick (sim only)" : "");
    return node.Run();
  } catch (const DdsError& e) {
    std::fprintf(stderr, "g1_bridge: %s\n", e.what());
    return 1;
  }
}

}  // namespace
}  // namespace g1::bridge

int main(int argc, char** argv) { return g1::bridge::Main(argc, argv); }
