// Quaternion helpers, w x y z order, Hamilton convention, q rotates body to world.
#pragma once

namespace g1::common {

// Normalizes q_wxyz in place and returns the old norm. A zero, infinite or NaN quaternion
// becomes all NaN, so everything computed from a broken IMU reading is NaN (the FSM's NaN
// check then forces damping) instead of silently "upright".
float NormalizeQuat(float q_wxyz[4]);

// v_b = R(q)^T v_w: a world-frame vector expressed in the body frame. q need not be unit
// (it is normalized internally; a zero-norm q gives NaN).
void RotateInverse(const float q_wxyz[4], const float v_w[3], float v_b[3]);

// R(q)^T [0, 0, -1]: unit gravity direction in the body frame.
void ProjectedGravity(const float q_wxyz[4], float g_b[3]);

}  // namespace g1::common
