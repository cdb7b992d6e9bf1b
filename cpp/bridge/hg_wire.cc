#include "hg_wire.h"

#include <cstring>

namespace g1::bridge {
namespace {

// Appends fields at their natural alignment, as a C compiler lays the struct out.
template <size_t N>
class Packer {
 public:
  explicit Packer(std::array<uint8_t, N>* out) : out_(out) { out_->fill(0); }
  template <typename T>
  void Put(T v) {
    off_ = (off_ + alignof(T) - 1) / alignof(T) * alignof(T);
    std::memcpy(out_->data() + off_, &v, sizeof(T));
    off_ += sizeof(T);
  }
  template <typename T, size_t K>
  void PutArray(const T (&a)[K]) {
    for (size_t i = 0; i < K; ++i) Put(a[i]);
  }
  void Align(size_t a) { off_ = (off_ + a - 1) / a * a; }
  size_t offset() const { return off_; }

 private:
  std::array<uint8_t, N>* out_;
  size_t off_ = 0;
};

template <size_t N>
uint32_t CrcOfImage(const std::array<uint8_t, N>& image) {
  static_assert(N % 4 == 0, "the CRC runs over whole 32-bit words");
  std::array<uint32_t, N / 4> words;
  std::memcpy(words.data(), image.data(), N);
  return Crc32Words(words.data(), N / 4 - 1);
}

}  // namespace

uint32_t Crc32Words(const uint32_t* words, size_t n) {
  constexpr uint32_t kPoly = 0x04C11DB7u;
  uint32_t crc = 0xFFFFFFFFu;
  for (size_t i = 0; i < n; ++i) {
    const uint32_t data = words[i];
    for (int bit = 31; bit >= 0; --bit) {
      const bool top = (crc & 0x80000000u) != 0;
      crc <<= 1;
      if (top) crc ^= kPoly;
      if ((data >> bit) & 1u) crc ^= kPoly;
    }
  }
  return crc;
}

std::array<uint8_t, kLowCmdBytes> PackLowCmd(const LowCmd& cmd) {
  std::array<uint8_t, kLowCmdBytes> out;
  Packer<kLowCmdBytes> p(&out);
  p.Put(cmd.mode_pr);
  p.Put(cmd.mode_machine);
  for (const MotorCmd& m : cmd.motor_cmd) {
    p.Align(alignof(MotorCmd));
    p.Put(m.mode);
    p.Put(m.q);
    p.Put(m.dq);
    p.Put(m.tau);
    p.Put(m.kp);
    p.Put(m.kd);
    p.Put(m.reserve);
  }
  p.PutArray(cmd.reserve);
  p.Put(cmd.crc);
  return out;
}

std::array<uint8_t, kLowStateBytes> PackLowState(const LowState& s) {
  std::array<uint8_t, kLowStateBytes> out;
  Packer<kLowStateBytes> p(&out);
  p.PutArray(s.version);
  p.Put(s.mode_pr);
  p.Put(s.mode_machine);
  p.Put(s.tick);
  const ImuState& imu = s.imu_state;
  p.Align(alignof(ImuState));
  p.PutArray(imu.quaternion);
  p.PutArray(imu.gyroscope);
  p.PutArray(imu.accelerometer);
  p.PutArray(imu.rpy);
  p.Put(imu.temperature);
  for (const MotorState& m : s.motor_state) {
    p.Align(alignof(MotorState));
    p.Put(m.mode);
    p.Put(m.q);
    p.Put(m.dq);
    p.Put(m.ddq);
    p.Put(m.tau_est);
    p.PutArray(m.temperature);
    p.Put(m.vol);
    p.PutArray(m.sensor);
    p.Put(m.motorstate);
    p.PutArray(m.reserve);
  }
  p.PutArray(s.wireless_remote);
  p.PutArray(s.reserve);
  p.Put(s.crc);
  return out;
}

uint32_t LowCmdCrc(const LowCmd& cmd) { return CrcOfImage(PackLowCmd(cmd)); }
uint32_t LowStateCrc(const LowState& state) { return CrcOfImage(PackLowState(state)); }

}  // namespace g1::bridge
