// A small stand-in MJCF for the plant tests that do not need the G1: a free-floating box
// "pelvis" with kNumMotors single-hinge links hanging from it, every name the plant resolves
// (links 0 and 1 carry the foot sites and the G1's foot link names), distinct effort limits per
// motor (ctrlrange +-(5 + i) N m). Written to a temp file.
#pragma once

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <unistd.h>

#include "g1_motor_table.h"
#include "motor_pd.h"

namespace g1::sim::testing {

struct ToyOptions {
  double base_height_m = 0.4;      // keyframe pelvis height (links reach 0.12 m below it)
  std::string omit_sensor;         // leave this sensor out
  std::string omit_joint;          // leave this joint (and its actuator) out
  std::string omit_actuator;       // leave this actuator out
  bool wrong_gyro_type = false;    // imu_gyro declared as an accelerometer
  double armature = 0.01;          // kg m^2 per hinge
  double frictionloss = 0.1;       // N m per hinge
  bool name_feet = true;           // links 0 and 1 named common::kFootBodyNames (else link_0, link_1)
};

inline std::string ToyJointName(int i) { return "toy_joint_" + std::to_string(i); }

inline std::string ToyMjcf(const ToyOptions& o = {}) {
  std::ostringstream x;
  x << "<mujoco model='toy'>\n<option timestep='0.005'/>\n<worldbody>\n"
    << "<geom name='floor' type='plane' size='5 5 0.1'/>\n"
    << "<body name='pelvis' pos='0 0 " << o.base_height_m << "'>\n"
    << "<freejoint name='floating_base_joint'/>\n"
    << "<geom type='box' size='0.15 0.1 0.05' mass='10'/>\n<site name='imu_in_pelvis' pos='0 0 0.02'/>\n";
  for (int i = 0; i < kNumMotors; ++i) {
    const double px = -0.12 + 0.24 * (i % 6) / 5.0, py = -0.08 + 0.16 * (i / 6) / 4.0;
    const std::string axis = (i % 3 == 0) ? "1 0 0" : (i % 3 == 1) ? "0 1 0" : "0 0 1";
    const std::string body = (o.name_feet && i < 2) ? common::kFootBodyNames[i] : "link_" + std::to_string(i);
    x << "<body name='" << body << "' pos='" << px << " " << py << " -0.05'>\n";
    if (ToyJointName(i) != o.omit_joint) {
      x << "<joint name='" << ToyJointName(i) << "' type='hinge' axis='" << axis
        << "' limited='true' range='-1.5 1.5' armature='" << o.armature << "' frictionloss='"
        << o.frictionloss << "'/>\n";
    }
    x << "<geom type='capsule' fromto='0 0 0 0 0 -0.05' size='0.01' mass='0.2' contype='0' conaffinity='0'/>\n";
    if (i == 0) x << "<site name='left_foot' pos='0 0 -0.06' size='0.03'/>\n";
    if (i == 1) x << "<site name='right_foot' pos='0 0 -0.06' size='0.03'/>\n";
    x << "</body>\n";
  }
  x << "</body>\n</worldbody>\n<actuator>\n";
  for (int i = 0; i < kNumMotors; ++i) {
    const std::string n = ToyJointName(i);
    if (n == o.omit_joint || n == o.omit_actuator) continue;
    x << "<motor name='" << n << "' joint='" << n << "' ctrllimited='true' ctrlrange='" << -(5.0 + i)
      << " " << 5.0 + i << "'/>\n";
  }
  x << "</actuator>\n<sensor>\n";
  auto sensor = [&](const std::string& type, const std::string& name, const std::string& attrs) {
    if (name != o.omit_sensor) x << "<" << type << " name='" << name << "' " << attrs << "/>\n";
  };
  sensor("framequat", "imu_quat", "objtype='site' objname='imu_in_pelvis'");
  sensor(o.wrong_gyro_type ? "accelerometer" : "gyro", "imu_gyro", "site='imu_in_pelvis'");
  sensor("accelerometer", "imu_acc", "site='imu_in_pelvis'");
  sensor("touch", "left_foot_touch", "site='left_foot'");
  sensor("touch", "right_foot_touch", "site='right_foot'");
  x << "</sensor>\n<keyframe>\n<key name='stand' qpos='0 0 " << o.base_height_m << " 1 0 0 0";
  for (int i = 0; i < kNumMotors; ++i) {
    if (ToyJointName(i) != o.omit_joint) x << (i % 2 ? " 0.1" : " -0.1");
  }
  x << "'/>\n</keyframe>\n</mujoco>\n";
  return x.str();
}

// Writes the MJCF to a fresh temp file and returns its path.
inline std::string WriteToyMjcf(const ToyOptions& o = {}) {
  char path[] = "/tmp/g1_sim_toy_XXXXXX.xml";
  const int fd = mkstemps(path, 4);
  if (fd < 0) return "";
  close(fd);
  std::ofstream(path) << ToyMjcf(o);
  return path;
}

}  // namespace g1::sim::testing
