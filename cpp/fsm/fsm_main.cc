// g1_fsm: the deploy controller. One thread, one deadline-driven 50 Hz loop (docs/fsm.md):
// G1_LOW_STATE + G1_OPERATOR + keyboard in, G1_LOW_CMD + G1_FSM_STATUS out; the operator's
// status line on stderr (G1_SIM_TRUTH, when a plant sends it, only for its measured speed).
#include <poll.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <algorithm>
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
#include "g1lcm/sim_truth_t.hpp"
#include "messages.h"
#include "policy.h"
#include "status_line.h"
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
    "                        low_cmd seq echoes the low_state seq; staleness in the plant's time\n"
    "                        (low_state utime); a dead plant is caught on the wall clock\n"
    "  --upright-timeout S   in POLICY/FAST: not upright again within S seconds -> DAMP\n"
    "  --help                this text\n"
    "\n"
    "Status line (stderr): on a terminal one line redrawn in place at most 10 times a second;\n"
    "otherwise the same line every 5 s. state, fast/ramp flags, set point and the command given\n"
    "to the policy (vx m/s, vy m/s, wz rad/s), measured speed (from g1_sim's G1_SIM_TRUTH when\n"
    "it is there: display only, the controller never reads it; n/a on the robot), faults by\n"
    "name, tick count, period / nominal, latency, low state age, overruns.\n"
    "\n"
    "Keys (terminal on stdin; the same requests on LCM G1_OPERATOR):\n";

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
      std::fputs(KeyHelpBlock().c_str(), stdout);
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
        stale_limit_us_(stale_limit_us), sync_(sync), keyboard_(keyboard), log_(log),
        status_tty_(isatty(STDERR_FILENO) == 1) {
    lcm_->subscribe("G1_LOW_STATE", &Node::OnLowStateRaw, this);
    lcm_->subscribe("G1_OPERATOR", &Node::OnOperatorRaw, this);
    lcm_->subscribe("G1_SIM_TRUTH", &Node::OnTruthRaw, this);
    fsm_->SetEventLog([this](const std::string& line) { OnFsmEvent(line); });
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
    DrawStatus(now, true);
    if (status_tty_) std::fputc('\n', stderr);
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
      if (mapped) {
        fsm_->OnOperator(in);
      } else if (IsHelpKey(keys[i])) {
        PrintAboveStatus(KeyHelp());
      } else {
        const std::string hint = UnboundKeyHint(keys[i]);
        if (!hint.empty()) PrintAboveStatus(hint);
      }
    }
  }

  // G1_SIM_TRUTH: kept raw, decoded only when the status line is drawn (display only).
  void OnTruthRaw(const lcm::ReceiveBuffer* rbuf, const std::string& /*channel*/) {
    if (rbuf->data_size == 0 || rbuf->data_size > truth_raw_.size()) return;
    std::copy_n(static_cast<const uint8_t*>(rbuf->data), rbuf->data_size, truth_raw_.begin());
    truth_raw_size_ = static_cast<int>(rbuf->data_size);
  }

  MeasuredSpeed DecodeMeasured() {
    MeasuredSpeed m;
    if (truth_raw_size_ <= 0) return m;
    g1lcm::sim_truth_t t;
    if (t.decode(truth_raw_.data(), 0, truth_raw_size_) != truth_raw_size_) return m;
    const double w = t.base_quat_wxyz[0], x = t.base_quat_wxyz[1], y = t.base_quat_wxyz[2],
                 z = t.base_quat_wxyz[3];
    const double yaw = std::atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z));
    const double c = std::cos(yaw), s = std::sin(yaw);
    m.valid = true;
    m.vx = static_cast<float>(c * t.base_lin_vel_w[0] + s * t.base_lin_vel_w[1]);
    m.vy = static_cast<float>(-s * t.base_lin_vel_w[0] + c * t.base_lin_vel_w[1]);
    m.wz = static_cast<float>(t.base_ang_vel_b[2]);
    m.sim_time_s = t.sim_time_s;
    return m;
  }

  // On a terminal: redrawn in place, at most once every kRedrawUs of wall time (10 Hz);
  // otherwise one plain line every kPlainEveryUs.
  void DrawStatus(int64_t wall_us, bool force = false) {
    static constexpr int64_t kRedrawUs = 100000;
    static constexpr int64_t kPlainEveryUs = 5000000;
    const int64_t every = status_tty_ ? kRedrawUs : kPlainEveryUs;
    const bool due = last_draw_us_ < 0 || wall_us - last_draw_us_ >= every;
    if (!force && !due) return;
    last_draw_us_ = wall_us;
    StatusLineInput in;
    in.status = fsm_->status();
    in.set_point = fsm_->shaper().target();
    in.timing = timer_.timing();
    in.nominal_period_us = period_us_;
    in.dropped = drops_.low_state + drops_.op;
    in.measured = DecodeMeasured();
    std::string line = FormatStatusLine(in);
    if (status_tty_) {
      winsize ws{};
      if (ioctl(STDERR_FILENO, TIOCGWINSZ, &ws) == 0 && ws.ws_col > 1 && line.size() >= ws.ws_col) {
        line.resize(ws.ws_col - 1);  // a wrapped line cannot be redrawn in place
      }
      std::fprintf(stderr, "\r%s\x1b[K", line.c_str());
    } else {
      std::fprintf(stderr, "g1_fsm: status: %s\n", line.c_str());
    }
    std::fflush(stderr);
  }

  // A message line above the status line (which the next draw puts back).
  void PrintAboveStatus(const std::string& text) {
    if (status_tty_) std::fputs("\r\x1b[K", stderr);
    std::fprintf(stderr, "g1_fsm: %s\n", text.c_str());
  }

  // The FSM's transition and refusal lines; a refusal gets what would work.
  void OnFsmEvent(const std::string& line) {
    if (line.rfind("refused", 0) == 0) {
      const FsmStatus& st = fsm_->status();
      LogEvent(line + "; " +
               RefusalHint(static_cast<FsmState>(st.last_refused_from),
                           static_cast<FsmState>(st.last_refused_state), st.last_refused_reason));
    } else {
      LogEvent(line);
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
    // A repeated seq is not a new state (the sync watchdog counts from the newest fresh one).
    last_state_wall_us_ = fsm_->last_fresh_state_wall_us() > 0 ? fsm_->last_fresh_state_wall_us() : now;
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
    DrawStatus(clock_->NowUs());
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
    PrintAboveStatus(line);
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

  bool status_tty_;
  int64_t last_draw_us_ = -1;
  std::vector<uint8_t> truth_raw_ = std::vector<uint8_t>(4096);
  int truth_raw_size_ = 0;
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
  options.plant_clock = args.sync;
  Fsm fsm(bundle, std::move(policy), options);

  InstallSignalHandlers();
  std::unique_ptr<RawTerminal> keyboard;
  if (!args.no_keyboard) {
    keyboard = std::make_unique<RawTerminal>(STDIN_FILENO);
    if (keyboard->ok()) {
      std::fprintf(stderr, "g1_fsm: %s\n", KeyHelp().c_str());
    } else {
      std::fprintf(stderr, "g1_fsm: stdin is not a terminal; keyboard off (G1_OPERATOR only)\n");
      keyboard.reset();
    }
  }

  MonotonicClock clock;
  Node node(&fsm, &lcm, &clock, period_us,
            args.sync ? options.sync_wall_limit_us : options.stale_limit_us, args.sync,
            keyboard.get(), log);
  node.Run();
  keyboard.reset();
  if (log) std::fclose(log);
  return 0;
}

}  // namespace
}  // namespace g1::fsm

int main(int argc, char** argv) { return g1::fsm::Main(argc, argv); }
