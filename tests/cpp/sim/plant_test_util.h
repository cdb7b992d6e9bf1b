// What the plant tests share: the G1 scene, the options their hand-derived numbers assume, the
// motor names, and a toy plant loaded from a temporary MJCF.
#pragma once

#include <unistd.h>

#include <iterator>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "g1_motor_table.h"
#include "plant.h"
#include "toy_model.h"

namespace g1::sim::testing {

inline const std::string kG1Scene = std::string(SDAMP_SOURCE_DIR) + "/assets/g1/scene.xml";

inline bool HaveG1() { return access(kG1Scene.c_str(), R_OK) == 0; }

// The options the tests' hand-derived numbers are worked out for: a 2 ms substep and a 50 ms
// command timeout. Set here, not taken from the generated deploy defaults, so the tests check the
// plant whatever g1_sim's defaults are.
inline PlantOptions TestOptions() {
  PlantOptions o;
  o.dt_s = 0.002;
  o.command_timeout_s = 0.05;
  return o;
}

inline std::vector<std::string> G1MotorNames() {
  return {std::begin(common::kMotorJointNames), std::end(common::kMotorJointNames)};
}

// The toy model (toy_model.h) as a plant; `names` as Plant::Load's motor names (empty: the toy's).
inline std::unique_ptr<Plant> LoadToy(const PlantOptions& o = TestOptions(), const ToyOptions& t = {},
                                      const std::vector<std::string>& names = {}) {
  const std::string path = WriteToyMjcf(t);
  std::unique_ptr<Plant> plant;
  try {
    plant = Plant::Load(path, o, names);
  } catch (...) {
    unlink(path.c_str());
    throw;
  }
  unlink(path.c_str());
  return plant;
}

// A command with every field drawn around (kp, kd): targets within +-0.8 rad, +-2 rad/s, gains in
// [0, 2) x kp / kd, feed-forward within +-3 N m.
inline MotorCommand RandomCommand(std::mt19937_64* gen, double kp, double kd) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  MotorCommand c;
  for (int i = 0; i < kNumMotors; ++i) {
    c.q_des[i] = 0.8 * u(*gen);
    c.dq_des[i] = 2.0 * u(*gen);
    c.kp[i] = kp * (1.0 + u(*gen));
    c.kd[i] = kd * (1.0 + u(*gen));
    c.tau_ff[i] = 3.0 * u(*gen);
  }
  return c;
}

}  // namespace g1::sim::testing
