#include "dds_io.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "dds_link.h"
#include "dds_plant.h"

namespace g1::sim {
namespace {

class CycloneDdsPort : public DdsPort {
 public:
  explicit CycloneDdsPort(const DdsArgs& args)
      : mode_machine_(static_cast<uint8_t>(args.mode_machine)),
        participant_(args.domain, args.interface),
        state_writer_(participant_, &unitree_hg_msg_dds__LowState__desc, bridge::kTopicLowState),
        cmd_reader_(participant_, &unitree_hg_msg_dds__LowCmd__desc, bridge::kTopicLowCmd, 16) {}

  int fd() const override { return cmd_reader_.fd(); }

  void PublishState(const Sample& m, double time_s, bool limp) override {
    tick_ = static_cast<uint32_t>(std::llround(time_s * 1000.0));
    FillLowState(m, tick_, mode_machine_, limp, remote_, &state_);
    state_writer_.Write(&state_);
    ++states_out_;
  }

  void Republish() override { state_writer_.Write(&state_); }
  uint32_t tick() const override { return tick_; }

  bool Take(DdsCommand* out) override {
    cmd_reader_.ClearWake();
    bridge::LowCmd c;
    while (cmd_reader_.Take(&c)) {
      switch (CheckLowCmd(c, mode_machine_, out)) {
        case CmdCheck::kOk: ++taken_; return true;
        case CmdCheck::kBadCrc: Note(&bad_crc_, "a LowCmd_ with a wrong CRC"); break;
        case CmdCheck::kBadModeMachine: Note(&bad_mode_machine_, "a LowCmd_ with another mode_machine"); break;
        case CmdCheck::kBadModePr: Note(&bad_mode_pr_, "a LowCmd_ with mode_pr 1 (AB, not simulated)"); break;
      }
    }
    return false;
  }

  void SetRemote(const uint8_t* bytes, int n) override {
    std::memset(remote_, 0, sizeof(remote_));
    std::memcpy(remote_, bytes, static_cast<size_t>(std::min<int>(n, bridge::kRemoteBytes)));
  }

  int64_t dropped() const override { return bad_crc_ + bad_mode_machine_ + bad_mode_pr_; }

  std::string Summary() const override {
    char buf[256];
    std::snprintf(buf, sizeof(buf),
                  "states out %lld, commands taken %lld, dropped: bad CRC %lld, mode_machine %lld, "
                  "mode_pr %lld",
                  static_cast<long long>(states_out_), static_cast<long long>(taken_),
                  static_cast<long long>(bad_crc_), static_cast<long long>(bad_mode_machine_),
                  static_cast<long long>(bad_mode_pr_));
    return buf;
  }

 private:
  void Note(int64_t* counter, const char* what) {
    if (++*counter <= 3) std::fprintf(stderr, "g1_sim: dropped %s (the robot drops it too)\n", what);
  }

  uint8_t mode_machine_;
  bridge::DdsParticipant participant_;
  bridge::DdsWriter state_writer_;
  bridge::DdsReader cmd_reader_;
  bridge::LowState state_{};
  uint8_t remote_[bridge::kRemoteBytes] = {};
  uint32_t tick_ = 0;
  int64_t states_out_ = 0, taken_ = 0, bad_crc_ = 0, bad_mode_machine_ = 0, bad_mode_pr_ = 0;
};

}  // namespace

bool DdsPort::Built() { return true; }

std::unique_ptr<DdsPort> DdsPort::Open(const DdsArgs& args, std::string* error) {
  try {
    return std::make_unique<CycloneDdsPort>(args);
  } catch (const bridge::DdsError& e) {
    *error = e.what();
    return nullptr;
  }
}

}  // namespace g1::sim
