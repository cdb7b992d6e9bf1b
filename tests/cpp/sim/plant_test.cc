#include "plant.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>

#include <nlohmann/json.hpp>

#include "g1_motor_table.h"
#include "plant_test_util.h"
#include "toy_model.h"

namespace g1::sim {
namespace {

using testing::G1MotorNames;
using testing::HaveG1;
using testing::kG1Scene;
using testing::LoadToy;
using testing::RandomCommand;
using testing::TestOptions;
using testing::ToyJointName;
using testing::ToyOptions;
using testing::WriteToyMjcf;

std::string LoadError(const ToyOptions& t) {
  const std::string path = WriteToyMjcf(t);
  std::string what;
  try {
    Plant::Load(path, TestOptions());
  } catch (const ModelError& e) {
    what = e.what();
  }
  unlink(path.c_str());
  return what;
}

TEST(Plant, EffortLimitsComeFromActuatorCtrlrange) {
  auto plant = LoadToy();
  for (int i = 0; i < kNumMotors; ++i) {
    EXPECT_EQ(plant->index().motor_names[i], ToyJointName(i));
    EXPECT_DOUBLE_EQ(plant->index().tau_max[i], 5.0 + i);
    EXPECT_DOUBLE_EQ(plant->index().tau_min[i], -(5.0 + i));
  }
}

TEST(Plant, AppliedTorqueEqualsPdFormulaAtRandomStates) {
  auto plant = LoadToy();
  std::mt19937_64 gen(3);
  int clamped = 0, inside = 0;
  for (int trial = 0; trial < 200; ++trial) {
    if (trial % 20 == 0) plant->ResetFallen(trial);
    const MotorCommand c = RandomCommand(&gen, 40.0, 2.0);
    ASSERT_TRUE(plant->SetCommand(c));
    const Sample s = plant->Truth();  // the state the substep's PD acts on
    plant->Step();
    const ModelIndex& ix = plant->index();
    for (int i = 0; i < kNumMotors; ++i) {
      const double raw = c.tau_ff[i] + c.kp[i] * (c.q_des[i] - s.q[i]) + c.kd[i] * (c.dq_des[i] - s.dq[i]);
      const double want = std::min(std::max(raw, -(5.0 + i)), 5.0 + i);
      ASSERT_DOUBLE_EQ(plant->Truth().tau[i], want) << "trial " << trial << " motor " << i;
      ASSERT_DOUBLE_EQ(plant->data()->actuator_force[ix.actuator[i]], want);
      (std::fabs(raw) > 5.0 + i ? clamped : inside) += 1;
    }
  }
  EXPECT_GT(clamped, 100);
  EXPECT_GT(inside, 100);
}

TEST(Plant, NoCommandYetIsLimp) {
  auto plant = LoadToy();
  plant->Advance(5);
  EXPECT_TRUE(plant->motors_limp());
  for (double t : plant->Truth().tau) EXPECT_EQ(t, 0.0);
}

TEST(Plant, StaleCommandMakesMotorsLimp) {
  PlantOptions o = TestOptions();  // dt 2 ms, timeout 50 ms: substeps 0..25 after the command apply it
  auto plant = LoadToy(o);
  MotorCommand c;
  c.tau_ff.fill(1.0);
  ASSERT_TRUE(plant->SetCommand(c));
  for (int k = 0; k <= 25; ++k) {
    plant->Step();
    ASSERT_FALSE(plant->motors_limp()) << "substep " << k;
    ASSERT_DOUBLE_EQ(plant->Truth().tau[3], 1.0);
  }
  plant->Step();
  EXPECT_TRUE(plant->motors_limp());
  for (int i = 0; i < kNumMotors; ++i) {
    EXPECT_EQ(plant->Truth().tau[i], 0.0);
    EXPECT_EQ(plant->data()->actuator_force[plant->index().actuator[i]], 0.0);
  }
  ASSERT_TRUE(plant->SetCommand(c));
  plant->Step();
  EXPECT_FALSE(plant->motors_limp());
}

TEST(Plant, NonFiniteCommandIsDroppedCountedAndMotorsGoLimp) {
  auto plant = LoadToy();
  MotorCommand good;
  good.tau_ff.fill(2.0);
  ASSERT_TRUE(plant->SetCommand(good));
  plant->Step();
  ASSERT_FALSE(plant->motors_limp());
  MotorCommand nan = good;
  nan.kp[4] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(plant->SetCommand(nan));
  EXPECT_EQ(plant->commands_dropped_nonfinite(), 1);
  plant->Step();
  EXPECT_TRUE(plant->motors_limp());
  for (double t : plant->Truth().tau) EXPECT_EQ(t, 0.0);
  MotorCommand inf = good;
  inf.q_des[0] = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(plant->SetCommand(inf));
  EXPECT_EQ(plant->commands_dropped_nonfinite(), 2);
  EXPECT_EQ(plant->commands_applied(), 1);
  ASSERT_TRUE(plant->SetCommand(good));
  plant->Step();
  EXPECT_FALSE(plant->motors_limp());
  for (double t : plant->Truth().tau) EXPECT_EQ(t, 2.0);
}

TEST(Plant, MissingSensorJointOrActuatorIsAClearError) {
  for (const char* sensor : {"imu_quat", "imu_gyro", "imu_acc", "left_foot_touch", "right_foot_touch"}) {
    ToyOptions t;
    t.omit_sensor = sensor;
    const std::string err = LoadError(t);
    EXPECT_NE(err.find(std::string("missing sensor '") + sensor + "'"), std::string::npos) << err;
  }
  ToyOptions j;
  j.omit_joint = ToyJointName(7);
  auto path = WriteToyMjcf(j);
  std::vector<std::string> names;
  for (int i = 0; i < kNumMotors; ++i) names.push_back(ToyJointName(i));
  std::string err;
  try {
    Plant::Load(path, TestOptions(), names);
  } catch (const ModelError& e) {
    err = e.what();
  }
  unlink(path.c_str());
  EXPECT_NE(err.find("missing joint 'toy_joint_7'"), std::string::npos) << err;
  ToyOptions a;
  a.omit_actuator = ToyJointName(3);
  err = LoadError(a);
  EXPECT_NE(err.find("28 actuators"), std::string::npos) << err;
  ToyOptions g;
  g.wrong_gyro_type = true;
  err = LoadError(g);
  EXPECT_NE(err.find("sensor 'imu_gyro' is not a gyro"), std::string::npos) << err;
  EXPECT_THROW(Plant::Load("/nonexistent/scene.xml", TestOptions()), ModelError);
}

// At rest, M Jcom(q0) (v1 - v0) = dt * (sum of external forces): joint torques, joint friction
// and limits are internal. So with the Jacobian of the start configuration, the linear momentum
// after one substep changes by the impulse plus gravity's m g dt, and by gravity alone without it.
TEST(Plant, PushChangesMomentumByTheImpulse) {
  ToyOptions t;
  t.base_height_m = 2.0;  // in the air: only gravity and the push act from outside
  t.armature = 0.0;       // rotor inertia is not link momentum: leave it out for this oracle
  const std::array<double, 3> j = {12.0, -5.0, 3.0};
  for (bool push : {true, false}) {
    auto plant = LoadToy(TestOptions(), t);
    const mjModel* m = plant->model();
    mjData* probe = mj_makeData(m);
    mj_copyData(probe, m, plant->data());
    std::vector<mjtNum> q0(probe->qpos, probe->qpos + m->nq);
    auto momentum = [&] {
      mj_forward(m, probe);
      mj_subtreeVel(m, probe);
      std::array<double, 3> p;
      for (int k = 0; k < 3; ++k) p[k] = m->body_subtreemass[0] * probe->subtree_linvel[k];
      return p;
    };
    const std::array<double, 3> p0 = momentum();
    if (push) plant->Push(j);
    plant->Step();
    mj_copyData(probe, m, plant->data());
    std::copy(q0.begin(), q0.end(), probe->qpos);
    const std::array<double, 3> p1 = momentum();
    for (int k = 0; k < 3; ++k) {
      const double want = (push ? j[k] : 0.0) + m->body_subtreemass[0] * m->opt.gravity[k] * plant->dt_s();
      EXPECT_NEAR(p1[k] - p0[k], want, 1e-9) << "axis " << k << " push " << push;
    }
    mj_deleteData(probe);
  }
}

TEST(Plant, BandHoldsTheLimpRobotAtItsHangHeightAndLowers) {
  auto plant = LoadToy();
  const double stand_z = plant->Truth().base_pos_w[2];
  plant->BandOn();
  plant->Advance(1500);  // 3 s, limp
  const BandOptions band;
  EXPECT_NEAR(plant->Truth().base_pos_w[2], stand_z + band.hang_clearance_m, 0.01);
  plant->BandLower(0.05);
  plant->Advance(1500);
  EXPECT_NEAR(plant->Truth().base_pos_w[2], stand_z + band.hang_clearance_m - 0.05, 0.01);
  plant->BandOff();
  plant->Advance(1000);
  EXPECT_LT(plant->Truth().base_pos_w[2], 0.2);  // fell to the floor
}

TEST(PlantG1, SupportTallyCountsEveryPhysicsStepsContactAndRestartsWhenTaken) {
  // Parity: the tally equals the count of Truth().foot_force_n > 0 taken after each Step, over a
  // limp start from the stand keyframe (feet on the floor), then a hang on the band (feet off).
  // The G1 model: the toy's feet never touch.
  if (!HaveG1()) GTEST_SKIP() << kG1Scene << " not generated yet";
  auto plant = Plant::Load(kG1Scene, TestOptions(), G1MotorNames());
  plant->ResetStand();
  const SupportTally reset = plant->TakeSupport();
  EXPECT_EQ(reset.steps, 0);
  SupportTally want;
  for (int k = 0; k < 2500; ++k) {
    if (k == 500) plant->BandOn();
    plant->Step();
    const bool l = plant->Truth().foot_force_n[0] > 0.0, r = plant->Truth().foot_force_n[1] > 0.0;
    ++want.steps;
    want.left += l;
    want.right += r;
    want.both += l && r;
  }
  const SupportTally got = plant->TakeSupport();
  EXPECT_EQ(got.steps, 2500);
  EXPECT_EQ(got.left, want.left);
  EXPECT_EQ(got.right, want.right);
  EXPECT_EQ(got.both, want.both);
  EXPECT_GT(want.left, 0);
  EXPECT_GT(want.both, 0);
  EXPECT_LT(want.left, 2500);  // the hang had none
  EXPECT_EQ(plant->TakeSupport().steps, 0);  // taken: a new tally
  plant->Advance(3);
  plant->ResetSupine();
  EXPECT_EQ(plant->TakeSupport().steps, 0);  // a reset starts a new tally
}

TEST(Plant, ResetsPlaceTheRobotOnTheFloorWithoutPenetration) {
  auto plant = LoadToy();
  for (int which = 0; which < 4; ++which) {
    if (which == 0) plant->ResetProne();
    if (which == 1) plant->ResetSupine();
    if (which >= 2) plant->ResetFallen(which);
    const mjData* d = plant->data();
    for (int c = 0; c < d->ncon; ++c) EXPECT_GT(d->contact[c].dist, -1e-6) << which;
    EXPECT_LT(plant->Truth().base_pos_w[2], 0.3) << which;
  }
  plant->ResetProne();
  const auto q = plant->Truth().base_quat_wxyz;
  const double body_x_world_z = 2 * (q[1] * q[3] - q[0] * q[2]);  // R[2][0]
  EXPECT_NEAR(body_x_world_z, -1.0, 1e-9);  // face down: the front points at the floor
  plant->ResetFallen(5);
  const auto a = plant->Truth();
  plant->ResetFallen(5);
  EXPECT_EQ(std::memcmp(a.q.data(), plant->Truth().q.data(), sizeof(a.q)), 0);
}

// R(q)[2][1]: the world z component of the body y axis (the robot's left).
double BodyYWorldZ(const std::array<double, 4>& q) { return 2 * (q[2] * q[3] + q[0] * q[1]); }

TEST(Plant, SideResetLiesOnTheFlankItsSeedPicksAtDefaultJointsOnTheFloor) {
  auto plant = LoadToy();
  const auto stand_q = plant->Truth().q;
  for (uint64_t seed : {0u, 1u, 2u, 7u}) {
    plant->ResetSide(seed);
    const mjData* d = plant->data();
    for (int c = 0; c < d->ncon; ++c) EXPECT_GT(d->contact[c].dist, -1e-6) << seed;
    // The toy pelvis box (half width 0.1 m, the only colliding geom) on its side, +2 cm.
    EXPECT_NEAR(plant->Truth().base_pos_w[2], 0.1 + 0.02, 1e-6) << seed;
    // Even seed: rolled +90 deg about the pelvis x axis, the left side up (on the right flank).
    EXPECT_NEAR(BodyYWorldZ(plant->Truth().base_quat_wxyz), seed % 2 == 0 ? 1.0 : -1.0, 1e-9) << seed;
    EXPECT_EQ(std::memcmp(stand_q.data(), plant->Truth().q.data(), sizeof(stand_q)), 0) << seed;
  }
}

TEST(Plant, LatencyDelaysTheMeasurementByWholeSubstepsAndNoiseHasItsStd) {
  PlantOptions o = TestOptions();
  o.latency_s = 0.006;  // 3 substeps of 2 ms
  o.noise.q = 0.02;
  o.seed = 1;
  auto plant = LoadToy(o);
  plant->BandOn();
  std::vector<Sample> truth;
  double sum = 0.0, sum2 = 0.0;
  int n = 0;
  for (int k = 0; k < 4000; ++k) {
    plant->Step();
    truth.push_back(plant->Truth());
    const Sample m = plant->Measure();
    if (k >= 3) {
      const Sample& old = truth[k - 3];
      ASSERT_DOUBLE_EQ(m.time_s, old.time_s);
      ASSERT_EQ(std::memcmp(m.dq.data(), old.dq.data(), sizeof(m.dq)), 0);  // no dq noise
      for (int i = 0; i < kNumMotors; ++i) {
        const double e = m.q[i] - old.q[i];
        sum += e;
        sum2 += e * e;
        ++n;
      }
    }
  }
  const double mean = sum / n, std_dev = std::sqrt(sum2 / n - mean * mean);
  EXPECT_NEAR(mean, 0.0, 5.0 * 0.02 / std::sqrt(n));
  EXPECT_NEAR(std_dev, 0.02, 0.02 * 0.01);  // n = 115913: relative std error 0.2 %
}

void ExpectBitIdenticalRuns(const std::string& path, const std::vector<std::string>& names) {
  PlantOptions o = TestOptions();
  o.noise.q = 0.01;
  o.noise.gyro = 0.02;
  o.latency_s = 0.004;
  o.seed = 11;
  auto run = [&](std::vector<Sample>* out) {
    auto plant = Plant::Load(path, o, names);
    std::mt19937_64 gen(5);
    plant->BandOn();
    for (int period = 0; period < 150; ++period) {
      if (period == 20) plant->BandLower(0.05);
      if (period == 40) plant->BandOff();
      if (period == 60) plant->Push({20.0, 5.0, 0.0});
      if (period == 100) plant->ResetFallen(9);
      plant->SetCommand(RandomCommand(&gen, 30.0, 1.0));
      plant->Advance(10);
      out->push_back(plant->Measure());
    }
    out->push_back(plant->Truth());
  };
  std::vector<Sample> a, b;
  run(&a);
  run(&b);
  ASSERT_EQ(a.size(), b.size());
  for (size_t k = 0; k < a.size(); ++k) {
    ASSERT_EQ(std::memcmp(a[k].q.data(), b[k].q.data(), sizeof(a[k].q)), 0) << k;
    ASSERT_EQ(std::memcmp(a[k].dq.data(), b[k].dq.data(), sizeof(a[k].dq)), 0) << k;
    ASSERT_EQ(std::memcmp(a[k].imu_gyro_b.data(), b[k].imu_gyro_b.data(), sizeof(a[k].imu_gyro_b)), 0) << k;
    ASSERT_EQ(std::memcmp(a[k].imu_acc_b.data(), b[k].imu_acc_b.data(), sizeof(a[k].imu_acc_b)), 0) << k;
    ASSERT_EQ(std::memcmp(a[k].base_pos_w.data(), b[k].base_pos_w.data(), sizeof(a[k].base_pos_w)), 0) << k;
  }
}

TEST(Plant, TwoLockstepRunsAreBitIdentical) {
  const std::string path = WriteToyMjcf();
  EXPECT_NO_THROW(ExpectBitIdenticalRuns(path, {}));
  unlink(path.c_str());
}

TEST(PlantG1, TwoLockstepRunsAreBitIdentical) {
  if (!HaveG1()) GTEST_SKIP() << kG1Scene << " not generated yet";
  ExpectBitIdenticalRuns(kG1Scene, G1MotorNames());
}

TEST(PlantG1, LoadsWithTheMotorTableOrder) {
  if (!HaveG1()) GTEST_SKIP() << kG1Scene << " not generated yet";
  auto by_table = Plant::Load(kG1Scene, TestOptions(), G1MotorNames());
  auto by_actuator = Plant::Load(kG1Scene, TestOptions());
  for (int i = 0; i < kNumMotors; ++i) {
    EXPECT_EQ(by_table->index().motor_names[i], by_actuator->index().motor_names[i]) << i;
    EXPECT_GT(by_table->index().tau_max[i], 0.0);
    EXPECT_DOUBLE_EQ(by_table->index().tau_min[i], -by_table->index().tau_max[i]);
  }
}

// Stand gains and default pose from a fixture policy bundle (stand.kp, stand.kd,
// joints.default_pos, in joint_names order, motor_index maps them to motor slots): the C++ side
// never retypes the robot's gains. ctest writes the bundle with tools/make_fixture_bundle.py and
// passes its folder in G1_SIM_TEST_BUNDLE.
TEST(PlantG1, StandsTenSecondsWithStandGainsAtTheDefaultPose) {
  if (!HaveG1()) GTEST_SKIP() << kG1Scene << " not generated yet";
  const char* bundle_dir = std::getenv("G1_SIM_TEST_BUNDLE");
  if (!bundle_dir) GTEST_SKIP() << "G1_SIM_TEST_BUNDLE unset (ctest sets it to a fixture bundle)";
  std::ifstream in(std::string(bundle_dir) + "/bundle.json");
  ASSERT_TRUE(in.good()) << bundle_dir << "/bundle.json";
  const nlohmann::json b = nlohmann::json::parse(in);
  auto plant = Plant::Load(kG1Scene, TestOptions(), G1MotorNames());
  MotorCommand c;
  const auto& motor_index = b.at("motor_index");
  ASSERT_EQ(motor_index.size(), static_cast<size_t>(kNumMotors));
  for (int i = 0; i < kNumMotors; ++i) {
    const int slot = motor_index.at(i).get<int>();
    ASSERT_EQ(b.at("joint_names").at(i).get<std::string>(), plant->index().motor_names[slot]);
    c.kp[slot] = b.at("stand").at("kp").at(i).get<double>();
    c.kd[slot] = b.at("stand").at("kd").at(i).get<double>();
    c.q_des[slot] = b.at("joints").at("default_pos").at(i).get<double>();
  }
  double min_z = 1e9;
  for (int period = 0; period < 500; ++period) {  // 10 s, the command refreshed at 50 Hz
    ASSERT_TRUE(plant->SetCommand(c));
    plant->Advance(10);
    min_z = std::min(min_z, plant->Truth().base_pos_w[2]);
  }
  const auto& q = plant->Truth().base_quat_wxyz;
  const double up_z = 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2]);  // R[2][2]
  std::printf("G1 stand (MuJoCo %s): pelvis height after 10 s %.4f m (min %.4f m), up.z %.5f\n",
              mj_versionString(), plant->Truth().base_pos_w[2], min_z, up_z);
  RecordProperty("pelvis_height_after_10s", std::to_string(plant->Truth().base_pos_w[2]));
  EXPECT_GE(min_z, 0.7);
  EXPECT_GT(up_z, 0.95);
  EXPECT_FALSE(plant->motors_limp());
}

}  // namespace
}  // namespace g1::sim
