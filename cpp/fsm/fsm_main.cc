// g1_fsm: the deploy controller. One thread, one deadline-driven 50 Hz loop (docs/fsm.md):
// G1_LOW_STATE + G1_OPERATOR + keyboard in, G1_LOW_CMD + G1_FSM_STATUS out.
#include <poll.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "bundle.h"
#include "fsm.h"
#include "messages.h"
#include "policy.h"
#include "terminal.h"
#include "tick_timer.h"

namespace g1::fsm {
namespace {

constexpr char kUsage[] =
    "usage: g1_fsm --policy BUNDLE_DIR [--lcm-url URL] [--no-keyboard] [--log FILE] [--sync]\n"
    "              [--upright-timeout S] [--help]\n"
    "  --policy DIR          policy bundle (bundle.json + policy.onnx, docs/bundle.md)\n"
    "  --lcm-url URL         LCM provider (default: LCM's default, udpm://239.255.76.67:7667?ttl=0)\n"
    "  --no-keyboard         do not read the terminal (tests, scripts)\n"
    "  --log FILE            one JSON line per tick and per transition\n"
    "  --sync                one tick per received low state (for g1_sim --lockstep); the\n"
    "                        low_cmd seq echoes the low_state seq; stale watchdog on the wall clock\n"
    "  --upright-timeout S   in POLICY/FAST: not upright again within S seconds -> DAMP\n"
    "  --help                this text\n";

struct Args {
  std::string policy_dir;
  std::string lcm_url;
  std::string log_file;
  bool no_keyboard = false;
  bool sync = false;
  std::optional<double> upright_timeout_s;
};

// Returns -1 to run, or the exit status (0 after --help, 2 on a bad command line).
int ParseArgs(int argc, char** argv, Args* args) {
  auto bad = [](const std::string& why) {
    std::fprintf(stderr, "g1_fsm: %s\n%s", why.c_str(), kUsage);
    return 2;
  };
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](std::string* out) {
      if (i + 1 >= argc) return false;
      *out = argv[++i];
      return true;
    };
    if (a == "--help" || a == "-h") {
      std::fputs(kUsage, stdout);
      return 0;
    } else if (a == "--policy") {
      if (!value(&args->policy_dir)) return bad("--policy needs a directory");
    } else if (a == "--lcm-url") {
      if (!value(&args->lcm_url)) return bad("--lcm-url needs a URL");
    } else if (a == "--log") {
      if (!value(&args->log_file)) return bad("--log needs a file");
    } else if (a == "--no-keyboard") {
      args->no_keyboard = true;
    } else if (a == "--sync") {
      args->sync = true;
    } else if (a == "--upright-timeout") {
      std::string v;
      if (!value(&v)) return bad("--upright-timeout needs seconds");
      char* end = nullptr;
      const double s = std::strtod(v.c_str(), &end);
      if (end == v.c_str() || *end != '\0' || !std::isfinite(s) || s <= 0.0) {
        return bad("--upright-timeout: expected a positive number of seconds, got '" + v + "'");
      }
      args->upright_timeout_s = s;
    } else {
      return bad("unknown argument '" + a + "'");
    }
  }
  if (args->policy_dir.empty()) return bad("--policy BUNDLE_DIR is required");
  return -1;
}

class Node {
 public:
  Node(Fsm* fsm, lcm::LCM* lcm, const Clock* clock, int64_t period_us, int64_t stale_limit_us,
       bool sync, RawTerminal* keyboard, std::FILE* log)
      : fsm_(fsm), lcm_(lcm), clock_(clock), timer_(period_us), period_us_(period_us),
        stale_limit_us_(stale_limit_us), sync_(sync), keyboard_(keyboard), log_(log) {
    lcm_->subscribe("G1_LOW_STATE", &Node::OnLowStateRaw, this);
    lcm_->subscribe("G1_OPERATOR", &Node::OnOperatorRaw, this);
    fsm_->SetEventLog([this](const std::string& line) { LogEvent(line); });
  }

  void Run() {
    const int64_t start = clock_->NowUs();
    control_origin_us_ = start;
    timer_.Start(start);
    while (!g_stop_requested) {
      if (!sync_) {
        WaitUntil(timer_.deadline_us());
        if (g_stop_requested) break;
        const int64_t now = clock_->NowUs();
        DoTick(now, now, now, true);
        continue;
      }
      WaitUntil(SyncDeadline());
      if (g_stop_requested) break;
      if (pending_) {
        pending_ = false;
        // A repeat of the state last answered gets the same command again. A state that got
        // no command (nothing to act on yet, e.g. it was non-finite) is ticked again instead:
        // a command is only ever one that a tick computed.
        if (pending_seq_ == answered_seq_ && have_answer_ && have_cmd_) {
          Publish("G1_LOW_CMD", last_cmd_msg_);
          continue;
        }
        answered_seq_ = pending_seq_;
        have_answer_ = true;
        DoTick(control_origin_us_ + sync_ticks_++ * period_us_, clock_->NowUs(), pending_rx_us_,
               false);
      } else if (have_answer_ && clock_->NowUs() >= SyncDeadline()) {
        // No low state: watchdog ticks on the wall clock, one per period.
        const int64_t now = clock_->NowUs();
        last_watchdog_tick_us_ = now;
        DoTick(control_origin_us_ + sync_ticks_++ * period_us_, now, now, false);
      }
    }
    // Leave the robot damped: one last tick with the e-stop.
    OperatorInput stop;
    stop.estop = true;
    fsm_->OnOperator(stop);
    const int64_t now = clock_->NowUs();
    DoTick(sync_ ? control_origin_us_ + sync_ticks_ * period_us_ : now, now, now, false, false);
    const TickTiming& t = timer_.timing();
    std::fprintf(stderr,
                 "g1_fsm: stopped after %lld ticks; latency max %.1f us, jitter max %.1f us, "
                 "overruns %lld, dropped %lld low_state + %lld operator, refused %lld\n",
                 static_cast<long long>(fsm_->status().tick), t.latency_max_us, t.jitter_max_us,
                 static_cast<long long>(t.overruns), static_cast<long long>(drops_.low_state),
                 static_cast<long long>(drops_.op),
                 static_cast<long long>(fsm_->status().refused_requests));
  }

 private:
  int64_t SyncDeadline() const {
    if (!have_answer_) return clock_->NowUs() + 100000;
    const int64_t stale_at = last_state_wall_us_ + stale_limit_us_ + 1000;
    if (last_watchdog_tick_us_ > last_state_wall_us_) {
      return std::max(stale_at, last_watchdog_tick_us_ + period_us_);
    }
    return stale_at;
  }

  void WaitUntil(int64_t deadline_us) {
    pollfd fds[2];
    fds[0] = {lcm_->getFileno(), POLLIN, 0};
    const int nfds = keyboard_ ? 2 : 1;
    if (keyboard_) fds[1] = {keyboard_->fd(), POLLIN, 0};
    while (!g_stop_requested && !(sync_ && pending_)) {
      const int64_t left = deadline_us - clock_->NowUs();
      if (left <= 0) return;
      timespec ts{static_cast<time_t>(left / 1000000), static_cast<long>((left % 1000000) * 1000)};
      const int r = ppoll(fds, static_cast<nfds_t>(nfds), &ts, nullptr);
      if (r < 0) {
        if (errno == EINTR) continue;
        return;
      }
      if (r == 0) return;
      if (fds[0].revents & POLLIN) lcm_->handleTimeout(0);
      if (keyboard_ && (fds[1].revents & (POLLIN | POLLHUP))) ReadKeyboard();
    }
  }

  void ReadKeyboard() {
    unsigned char buf[64];
    const int n = keyboard_->Read(buf, sizeof(buf));
    if (n < 0) {
      LogEvent("keyboard closed; reading G1_OPERATOR only");
      keyboard_ = nullptr;
      return;
    }
    int keys[64];
    const int k = DecodeKeys(buf, static_cast<size_t>(n), keys, 64);
    for (int i = 0; i < k; ++i) {
      bool mapped = false;
      const OperatorInput in = KeyToOperatorInput(keys[i], &mapped);
      if (mapped) fsm_->OnOperator(in);
    }
  }

  void OnLowStateRaw(const lcm::ReceiveBuffer* rbuf, const std::string& /*channel*/) {
    const int64_t now = clock_->NowUs();
    LowState s;
    if (!DecodeLowState(rbuf->data, static_cast<int>(rbuf->data_size), &s)) {
      ++drops_.low_state;
      return;
    }
    fsm_->OnLowState(s, now);
    last_state_wall_us_ = now;
    if (sync_) {
      pending_ = true;
      pending_seq_ = s.seq;
      pending_rx_us_ = now;
    }
  }

  void OnOperatorRaw(const lcm::ReceiveBuffer* rbuf, const std::string& /*channel*/) {
    OperatorInput in;
    if (!DecodeOperator(rbuf->data, static_cast<int>(rbuf->data_size), &in)) {
      ++drops_.op;
      return;
    }
    fsm_->OnOperator(in);
  }

  // scheduled: a wall-clock tick on the deadline grid (period jitter is measured on those).
  void DoTick(int64_t control_us, int64_t wall_us, int64_t latency_ref_us, bool scheduled,
              bool track_jitter = true) {
    timer_.BeginTick(wall_us, scheduled, scheduled && track_jitter);
    const bool publish = fsm_->Tick(control_us, wall_us, &cmd_);
    if (publish) {
      const int64_t seq = sync_ ? answered_seq_ : ++cmd_seq_;
      FillLowCmd(cmd_, wall_us, seq, &last_cmd_msg_);
      have_cmd_ = true;
      Publish("G1_LOW_CMD", last_cmd_msg_);
      timer_.Published(latency_ref_us, clock_->NowUs());
    }
    FillStatus(fsm_->status(), timer_.timing(), drops_, sync_, wall_us, &status_msg_);
    Publish("G1_FSM_STATUS", status_msg_);
    if (log_) LogTick();
  }

  // Encodes into a buffer sized once (lcm::LCM::publish(msg) would allocate every call).
  template <typename Msg>
  void Publish(const char* channel, const Msg& msg) {
    const int n = msg.getEncodedSize();
    if (static_cast<size_t>(n) > encode_buf_.size()) encode_buf_.resize(static_cast<size_t>(n));
    if (msg.encode(encode_buf_.data(), 0, n) == n) lcm_->publish(channel, encode_buf_.data(), n);
  }

  void LogTick() {
    const g1lcm::fsm_status_t& s = status_msg_;
    std::fprintf(log_,
                 "{\"utime\": %lld, \"tick\": %lld, \"state\": \"%s\", \"fault_bits\": %d, "
                 "\"low_state_seq\": %lld, \"cmd\": [%.9g, %.9g, %.9g], \"period_us\": %.9g, "
                 "\"latency_us\": %.9g, \"jitter_us\": %.9g}\n",
                 static_cast<long long>(s.utime), static_cast<long long>(s.seq),
                 StateName(static_cast<FsmState>(s.state)), s.fault_bits,
                 static_cast<long long>(s.last_low_state_seq), s.cmd_vx, s.cmd_vy, s.cmd_wz,
                 s.period_us, s.latency_us, s.jitter_us);
  }

  void LogEvent(const std::string& line) {
    std::fprintf(stderr, "g1_fsm: %s\n", line.c_str());
    if (log_) {
      std::string escaped;
      for (char c : line) {
        if (c == '"' || c == '\\') escaped += '\\';
        escaped += c;
      }
      std::fprintf(log_, "{\"utime\": %lld, \"event\": \"%s\"}\n",
                   static_cast<long long>(clock_->NowUs()), escaped.c_str());
    }
  }

  Fsm* fsm_;
  lcm::LCM* lcm_;
  const Clock* clock_;
  TickTimer timer_;
  int64_t period_us_;
  int64_t stale_limit_us_;
  bool sync_;
  RawTerminal* keyboard_;
  std::FILE* log_;

  JointCommand cmd_;
  std::vector<uint8_t> encode_buf_ = std::vector<uint8_t>(4096);
  g1lcm::low_cmd_t last_cmd_msg_{};
  bool have_cmd_ = false;  // last_cmd_msg_ holds a command a tick computed
  g1lcm::fsm_status_t status_msg_{};
  DropCounts drops_;
  int64_t cmd_seq_ = 0;
  int64_t control_origin_us_ = 0;
  int64_t last_state_wall_us_ = 0;

  bool pending_ = false;
  int64_t pending_seq_ = 0;
  int64_t pending_rx_us_ = 0;
  bool have_answer_ = false;
  int64_t answered_seq_ = 0;
  int64_t sync_ticks_ = 0;
  int64_t last_watchdog_tick_us_ = 0;
};

int Main(int argc, char** argv) {
  Args args;
  const int parsed = ParseArgs(argc, argv, &args);
  if (parsed >= 0) return parsed;

  common::Bundle bundle;
  std::unique_ptr<OnnxPolicy> policy;
  try {
    bundle = common::LoadBundle(args.policy_dir);
    policy = std::make_unique<OnnxPolicy>(bundle);
  } catch (const common::BundleError& e) {
    std::fprintf(stderr, "g1_fsm: bad policy bundle %s: %s\n", args.policy_dir.c_str(), e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "g1_fsm: cannot load policy bundle %s: %s\n", args.policy_dir.c_str(),
                 e.what());
    return 2;
  }
  const int64_t period_us = static_cast<int64_t>(std::llround(bundle.timing.policy_dt_s * 1e6));
  if (period_us <= 0) {
    std::fprintf(stderr, "g1_fsm: bad policy bundle %s: bundle.json: timing.policy_dt_s: must be > 0\n",
                 args.policy_dir.c_str());
    return 2;
  }
  std::fprintf(stderr,
               "g1_fsm: bundle '%s' (%s), obs %d, policy %.1f Hz, selftest max error %.3g; %s mode\n",
               bundle.name.c_str(), bundle.dir.c_str(), bundle.observation.dim, 1e6 / period_us,
               policy->selftest_max_error(), args.sync ? "sync (one tick per low state)" : "wall-clock");

  std::FILE* log = nullptr;
  if (!args.log_file.empty()) {
    log = std::fopen(args.log_file.c_str(), "w");
    if (!log) {
      std::fprintf(stderr, "g1_fsm: --log %s: %s\n", args.log_file.c_str(), std::strerror(errno));
      return 2;
    }
  }

  lcm::LCM lcm(args.lcm_url);
  if (!lcm.good()) {
    std::fprintf(stderr, "g1_fsm: cannot open LCM (--lcm-url '%s')\n", args.lcm_url.c_str());
    if (log) std::fclose(log);
    return 2;
  }

  FsmOptions options;
  options.upright_timeout_s = args.upright_timeout_s;
  Fsm fsm(bundle, std::move(policy), options);

  InstallSignalHandlers();
  std::unique_ptr<RawTerminal> keyboard;
  if (!args.no_keyboard) {
    keyboard = std::make_unique<RawTerminal>(STDIN_FILENO);
    if (keyboard->ok()) {
      std::fprintf(stderr, "g1_fsm: %s\n", KeyHelp());
    } else {
      std::fprintf(stderr, "g1_fsm: stdin is not a terminal; keyboard off (G1_OPERATOR only)\n");
      keyboard.reset();
    }
  }

  MonotonicClock clock;
  Node node(&fsm, &lcm, &clock, period_us, options.stale_limit_us, args.sync, keyboard.get(), log);
  node.Run();
  keyboard.reset();
  if (log) std::fclose(log);
  return 0;
}

}  // namespace
}  // namespace g1::fsm

int main(int argc, char** argv) { return g1::fsm::Main(argc, argv); }
