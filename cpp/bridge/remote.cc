#include "remote.h"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace g1::bridge {
namespace {

float ReadFloat(const uint8_t (&b)[kRemoteBytes], int off) {
  float v;
  std::memcpy(&v, b + off, sizeof(v));
  return v;
}

void WriteFloat(uint8_t (&b)[kRemoteBytes], int off, float v) { std::memcpy(b + off, &v, sizeof(v)); }

float Stick(float v) {
  if (!std::isfinite(v)) return 0.0f;
  v = std::clamp(v, -1.0f, 1.0f);
  return std::fabs(v) < kStickDeadzone ? 0.0f : v;
}

float Scale(float stick, const VelocityRange& r) { return stick >= 0 ? stick * r.hi : -stick * r.lo; }

bool Edge(uint16_t now, uint16_t prev, uint16_t combo) {
  return (now & combo) == combo && (prev & combo) != combo;
}

}  // namespace

RemoteSample DecodeRemote(const uint8_t (&b)[kRemoteBytes]) {
  RemoteSample s;
  s.buttons = static_cast<uint16_t>(b[kRemoteButtonsOffset] | (b[kRemoteButtonsOffset + 1] << 8));
  s.lx = ReadFloat(b, kRemoteLxOffset);
  s.rx = ReadFloat(b, kRemoteRxOffset);
  s.ry = ReadFloat(b, kRemoteRyOffset);
  s.l2 = ReadFloat(b, kRemoteL2Offset);
  s.ly = ReadFloat(b, kRemoteLyOffset);
  return s;
}

void EncodeRemote(const RemoteSample& s, uint8_t (&b)[kRemoteBytes]) {
  std::memset(b, 0, kRemoteBytes);
  b[kRemoteButtonsOffset] = static_cast<uint8_t>(s.buttons & 0xff);
  b[kRemoteButtonsOffset + 1] = static_cast<uint8_t>(s.buttons >> 8);
  WriteFloat(b, kRemoteLxOffset, s.lx);
  WriteFloat(b, kRemoteRxOffset, s.rx);
  WriteFloat(b, kRemoteRyOffset, s.ry);
  WriteFloat(b, kRemoteL2Offset, s.l2);
  WriteFloat(b, kRemoteLyOffset, s.ly);
}

bool RemoteOperator::Update(const RemoteSample& s, uint32_t tick_ms, bool fsm_fast, OperatorRequest* out) {
  // The first sample sets the reference: a combo held when the bridge starts does not fire
  // (the e-stop, which needs no edge, does).
  const bool first = !have_prev_;
  const uint16_t prev = first ? s.buttons : prev_buttons_;
  prev_buttons_ = s.buttons;
  have_prev_ = true;
  const bool repeat_due = !have_published_ || tick_ms - last_publish_tick_ >= kRemoteRepeatMs;
  auto publish = [&](const OperatorRequest& r) {
    *out = r;
    have_published_ = true;
    last_publish_tick_ = tick_ms;
    return true;
  };

  if ((s.buttons & kComboEstop) == kComboEstop) {
    const bool pressed = first || Edge(s.buttons, prev, kComboEstop);
    if (!pressed && !repeat_due) return false;
    if (pressed) ++estops_;
    OperatorRequest r;
    r.estop = true;
    r.request_state = 5;
    sticks_active_ = false;
    return publish(r);
  }

  const ModeRanges& range = fsm_fast ? fast_ : normal_;
  OperatorRequest r;
  r.vx = Scale(Stick(s.ly), range.vx);
  r.vy = Scale(-Stick(s.lx), range.vy);
  r.wz = Scale(-Stick(s.rx), range.wz);
  const bool deflected = r.vx != 0.0f || r.vy != 0.0f || r.wz != 0.0f;

  bool edge = true;
  if (Edge(s.buttons, prev, kComboPassive)) {
    r.request_state = 1;
  } else if (Edge(s.buttons, prev, kComboStand)) {
    r.request_state = 2;
  } else if (Edge(s.buttons, prev, kComboPolicy)) {
    r.request_state = 3;
  } else if (Edge(s.buttons, prev, kComboFast)) {
    r.fast_mode = fsm_fast ? 0 : 1;
  } else {
    edge = false;
  }
  if (edge) {
    ++requests_;
    sticks_active_ = deflected;
    return publish(r);
  }
  if (deflected) {
    if (!repeat_due && sticks_active_) return false;
    sticks_active_ = true;
    return publish(r);
  }
  if (sticks_active_) {  // released: one zero set point
    sticks_active_ = false;
    return publish(r);
  }
  return false;
}

}  // namespace g1::bridge
