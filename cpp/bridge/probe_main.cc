// g1_bridge_probe: plays the robot's DDS side of g1_bridge for tests and tools/bench_bridge.py.
// Never run against a robot. One thread: poll() on LCM and the DDS reader's eventfd.
//   --bench N            latency of state in -> LCM out and LCM in -> DDS out through g1_bridge,
//                        and of one LCM hop (the LCM-only path), interleaved, N messages each;
//                        one line per message on stdout: "<path> <microseconds>"
//   --send-lowcmd N      wait for a LowState_ (its mode_machine), then write N LowCmd_ every
//                        --period-ms with slots 0..28 enabled at --q, --kp, --kd; --bad-crc
//                        corrupts each CRC
#include <poll.h>
#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <climits>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "bridge_core.h"
#include "dds_link.h"

namespace g1::bridge {
namespace {

int64_t NowNs() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

struct Args {
  int domain = 1;
  std::string iface = "lo";
  std::string lcm_url;
  long bench = 0;
  long send = 0;
  bool bad_crc = false;
  double q = 0.0, kp = 0.0, kd = 0.0, period_ms = 2.0;
};

int Bad(const std::string& why) {
  std::fprintf(stderr, "g1_bridge_probe: %s (see the header of cpp/bridge/probe_main.cc)\n", why.c_str());
  return 2;
}

bool Number(const char* s, double* out) {
  char* end = nullptr;
  const double v = std::strtod(s, &end);
  if (end == s || *end != '\0' || !std::isfinite(v)) return false;
  *out = v;
  return true;
}

class Probe {
 public:
  Probe(const Args& a, lcm::LCM* lcm, DdsParticipant* dds)
      : a_(a), lcm_(lcm),
        state_writer_(*dds, &unitree_hg_msg_dds__LowState__desc, kTopicLowState),
        cmd_reader_(*dds, &unitree_hg_msg_dds__LowCmd__desc, kTopicLowCmd, 64) {}

  // Polls LCM and DDS until done() or timeout; on_cmd gets every LowCmd_ taken.
  bool Spin(const std::function<bool()>& done, double timeout_s) {
    const int64_t end = NowNs() + static_cast<int64_t>(timeout_s * 1e9);
    while (!done()) {
      const int64_t left_ms = (end - NowNs()) / 1000000;
      if (left_ms < 0) return false;
      pollfd fds[2] = {{lcm_->getFileno(), POLLIN, 0}, {cmd_reader_.fd(), POLLIN, 0}};
      const int r = poll(fds, 2, static_cast<int>(std::min<int64_t>(left_ms + 1, 50)));
      if (r < 0 && errno != EINTR) return false;
      if (r > 0 && (fds[0].revents & POLLIN)) lcm_->handleTimeout(0);
      if (r > 0 && (fds[1].revents & POLLIN)) {
        cmd_reader_.ClearWake();
        LowCmd c;
        while (cmd_reader_.Take(&c)) {
          last_cmd_ = c;
          ++cmds_taken_;
          if (on_cmd_) on_cmd_(c);
        }
      }
    }
    return true;
  }

  void WriteState(uint32_t tick, uint8_t mode_machine) {
    LowState s;
    std::memset(&s, 0, sizeof(s));
    s.tick = tick;
    s.mode_machine = mode_machine;
    s.imu_state.quaternion[0] = 1.0f;
    s.crc = LowStateCrc(s);
    state_writer_.Write(&s);
  }

  void OnState(const lcm::ReceiveBuffer* rb, const std::string&) {
    g1lcm::low_state_t m;
    if (m.decode(rb->data, 0, static_cast<int>(rb->data_size)) > 0) {
      got_tick_ = m.tick;
      t_recv_ = NowNs();
    }
  }
  void OnRefState(const lcm::ReceiveBuffer* rb, const std::string&) {
    g1lcm::low_state_t m;
    if (m.decode(rb->data, 0, static_cast<int>(rb->data_size)) > 0) {
      got_ref_seq_ = m.seq;
      t_recv_ = NowNs();
    }
  }
  void OnRefCmd(const lcm::ReceiveBuffer* rb, const std::string&) {
    g1lcm::low_cmd_t m;
    if (m.decode(rb->data, 0, static_cast<int>(rb->data_size)) > 0) {
      got_ref_cmd_ = m.seq;
      t_recv_ = NowNs();
    }
  }

  int Bench() {
    int64_t& got_tick = got_tick_;
    int64_t& got_ref_seq = got_ref_seq_;
    int64_t& got_ref_cmd = got_ref_cmd_;
    int64_t& t_recv = t_recv_;
    lcm_->subscribe("G1_LOW_STATE", &Probe::OnState, this);
    lcm_->subscribe("BENCH_LOW_STATE", &Probe::OnRefState, this);
    lcm_->subscribe("BENCH_LOW_CMD", &Probe::OnRefCmd, this);
    int64_t got_cmd_marker = -1;
    on_cmd_ = [&](const LowCmd& c) {
      if (c.crc == LowCmdCrc(c) && c.motor_cmd[0].dq > 0.5f) {
        got_cmd_marker = static_cast<int64_t>(c.motor_cmd[0].dq);
        t_recv = NowNs();
      }
    };
    // Until the bridge forwards a state.
    uint32_t tick = 1;
    bool up = false;
    for (int k = 0; k < 200 && !up; ++k) {
      WriteState(tick, 5);
      up = Spin([&] { return got_tick == tick; }, 0.1);
      ++tick;
    }
    if (!up) {
      std::fprintf(stderr, "g1_bridge_probe: no G1_LOW_STATE from g1_bridge within 20 s\n");
      return 1;
    }
    long lost = 0;
    g1lcm::low_state_t ref_state{};
    g1lcm::low_cmd_t cmd{};
    for (long i = 1; i <= a_.bench; ++i) {
      // DDS state -> g1_bridge -> LCM.
      ++tick;
      int64_t t0 = NowNs();
      WriteState(tick, 5);
      if (Spin([&] { return got_tick == tick; }, 1.0)) {
        std::printf("state_bridge %.3f\n", (t_recv - t0) * 1e-3);
      } else {
        ++lost;
      }
      // One LCM hop, the same message type.
      ref_state.seq = i;
      t0 = NowNs();
      Publish("BENCH_LOW_STATE", ref_state);
      if (Spin([&] { return got_ref_seq == i; }, 1.0)) {
        std::printf("state_lcm %.3f\n", (t_recv - t0) * 1e-3);
      } else {
        ++lost;
      }
      // LCM command -> g1_bridge -> DDS.
      cmd.seq = i;
      cmd.dq_des[0] = static_cast<float>(i);
      t0 = NowNs();
      cmd.utime = t0 / 1000;
      Publish("G1_LOW_CMD", cmd);
      if (Spin([&] { return got_cmd_marker == i; }, 1.0)) {
        std::printf("cmd_bridge %.3f\n", (t_recv - t0) * 1e-3);
      } else {
        ++lost;
      }
      t0 = NowNs();
      Publish("BENCH_LOW_CMD", cmd);
      if (Spin([&] { return got_ref_cmd == i; }, 1.0)) {
        std::printf("cmd_lcm %.3f\n", (t_recv - t0) * 1e-3);
      } else {
        ++lost;
      }
    }
    std::fflush(stdout);
    std::fprintf(stderr, "g1_bridge_probe: bench: %ld rounds, %ld lost\n", a_.bench, lost);
    return lost == 0 ? 0 : 1;
  }

  int SendLowCmd() {
    int mode_machine = -1;
    DdsReader state_reader(*dds_for_states_, &unitree_hg_msg_dds__LowState__desc, kTopicLowState, 8);
    const int64_t end = NowNs() + 20 * 1000000000LL;
    while (mode_machine < 0 && NowNs() < end) {
      pollfd fd = {state_reader.fd(), POLLIN, 0};
      if (poll(&fd, 1, 100) > 0) {
        state_reader.ClearWake();
        LowState s;
        while (state_reader.Take(&s)) {
          if (s.crc == LowStateCrc(s)) mode_machine = s.mode_machine;
        }
      }
    }
    if (mode_machine < 0) {
      std::fprintf(stderr, "g1_bridge_probe: no valid LowState_ within 20 s\n");
      return 1;
    }
    DdsWriter writer(*dds_for_states_, &unitree_hg_msg_dds__LowCmd__desc, kTopicLowCmd);
    for (int k = 0; k < 200 && writer.matched() == 0; ++k) {
      timespec ts{0, 10000000};
      nanosleep(&ts, nullptr);
    }
    timespec settle{0, 200000000};  // the reader's side of the match may come a little later
    nanosleep(&settle, nullptr);
    for (long i = 0; i < a_.send; ++i) {
      LowCmd c;
      std::memset(&c, 0, sizeof(c));
      c.mode_machine = static_cast<uint8_t>(mode_machine);
      for (int m = 0; m < kNumMotors; ++m) {
        c.motor_cmd[m].mode = kMotorEnabled;
        c.motor_cmd[m].q = static_cast<float>(a_.q);
        c.motor_cmd[m].kp = static_cast<float>(a_.kp);
        c.motor_cmd[m].kd = static_cast<float>(a_.kd);
      }
      c.crc = LowCmdCrc(c);
      if (a_.bad_crc) c.crc ^= 0x5A5A5A5Au;
      writer.Write(&c);
      const long ns = static_cast<long>(a_.period_ms * 1e6);
      timespec ts{ns / 1000000000, ns % 1000000000};
      nanosleep(&ts, nullptr);
    }
    std::fprintf(stderr, "g1_bridge_probe: sent %ld LowCmd_ (%s CRC), mode_machine %d\n", a_.send,
                 a_.bad_crc ? "bad" : "valid", mode_machine);
    return 0;
  }

  DdsParticipant* dds_for_states_ = nullptr;

 private:
  template <typename Msg>
  void Publish(const char* channel, const Msg& msg) {
    std::vector<uint8_t> buf(static_cast<size_t>(msg.getEncodedSize()));
    msg.encode(buf.data(), 0, static_cast<int>(buf.size()));
    lcm_->publish(channel, buf.data(), static_cast<unsigned>(buf.size()));
  }

  const Args& a_;
  lcm::LCM* lcm_;
  DdsWriter state_writer_;
  DdsReader cmd_reader_;
  std::function<void(const LowCmd&)> on_cmd_;
  LowCmd last_cmd_{};
  int64_t cmds_taken_ = 0;
  int64_t got_tick_ = -1, got_ref_seq_ = -1, got_ref_cmd_ = -1, t_recv_ = 0;
};

int Main(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string f = argv[i];
    const char* v = i + 1 < argc ? argv[i + 1] : nullptr;
    double x = 0;
    auto need = [&](const char* what) -> bool {
      if (!v || !Number(v, &x)) {
        Bad(f + ": expected " + what + ", got '" + (v ? v : "") + "'");
        return false;
      }
      ++i;
      return true;
    };
    if (f == "--domain") {
      if (!need("an integer")) return 2;
      a.domain = static_cast<int>(x);
    } else if (f == "--network-interface") {
      if (!v) return Bad("--network-interface: missing IF");
      a.iface = argv[++i];
    } else if (f == "--lcm-url") {
      if (!v) return Bad("--lcm-url: missing URL");
      a.lcm_url = argv[++i];
    } else if (f == "--bench") {
      if (!need("a count") || x < 1) return 2;
      a.bench = static_cast<long>(x);
    } else if (f == "--send-lowcmd") {
      if (!need("a count") || x < 1) return 2;
      a.send = static_cast<long>(x);
    } else if (f == "--bad-crc") {
      a.bad_crc = true;
    } else if (f == "--q") {
      if (!need("rad")) return 2;
      a.q = x;
    } else if (f == "--kp") {
      if (!need("N m/rad")) return 2;
      a.kp = x;
    } else if (f == "--kd") {
      if (!need("N m s/rad")) return 2;
      a.kd = x;
    } else if (f == "--period-ms") {
      if (!need("ms") || x <= 0) return 2;
      a.period_ms = x;
    } else {
      return Bad("unknown argument '" + f + "'");
    }
  }
  if ((a.bench > 0) == (a.send > 0)) return Bad("give one of --bench N, --send-lowcmd N");
  lcm::LCM lcm(a.lcm_url);
  if (!lcm.good()) return Bad("cannot open LCM '" + a.lcm_url + "'");
  try {
    DdsParticipant dds(a.domain, a.iface);
    Probe probe(a, &lcm, &dds);
    probe.dds_for_states_ = &dds;
    return a.bench > 0 ? probe.Bench() : probe.SendLowCmd();
  } catch (const DdsError& e) {
    std::fprintf(stderr, "g1_bridge_probe: %s\n", e.what());
    return 1;
  }
}

}  // namespace
}  // namespace g1::bridge

int main(int argc, char** argv) { return g1::bridge::Main(argc, argv); }
