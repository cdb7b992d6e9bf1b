#include "quat.h"

#include <cmath>
#include <limits>

namespace g1::common {

float NormalizeQuat(float q[4]) {
  const float n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (!(n > 0.0f) || !std::isfinite(n)) {
    q[0] = q[1] = q[2] = q[3] = std::numeric_limits<float>::quiet_NaN();
    return n;
  }
  for (int i = 0; i < 4; ++i) q[i] /= n;
  return n;
}

void RotateInverse(const float q_in[4], const float v[3], float out[3]) {
  float q[4] = {q_in[0], q_in[1], q_in[2], q_in[3]};
  NormalizeQuat(q);
  // R(q)^T v rotates v by conj(q) = (w, u) with u = -(x, y, z): t = 2 u x v, v' = v + w t + u x t.
  const float w = q[0], ux = -q[1], uy = -q[2], uz = -q[3];
  const float tx = 2.0f * (uy * v[2] - uz * v[1]);
  const float ty = 2.0f * (uz * v[0] - ux * v[2]);
  const float tz = 2.0f * (ux * v[1] - uy * v[0]);
  out[0] = v[0] + w * tx + (uy * tz - uz * ty);
  out[1] = v[1] + w * ty + (uz * tx - ux * tz);
  out[2] = v[2] + w * tz + (ux * ty - uy * tx);
}

void ProjectedGravity(const float q_wxyz[4], float g_b[3]) {
  static const float kDown[3] = {0.0f, 0.0f, -1.0f};
  RotateInverse(q_wxyz, kDown, g_b);
}

}  // namespace g1::common
