// Plant parameters and start poses (sim_control_t RANDOMIZE and RESET_POSE), the truth the
// evaluation reads (joint torque, non-foot floor force), and their refusals.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "g1_motor_table.h"
#include "plant.h"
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

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

struct ModelCopy {
  explicit ModelCopy(const mjModel* m) : m(mj_copyModel(nullptr, m)) {}
  ~ModelCopy() { mj_deleteModel(m); }
  mjModel* m;
};

bool SameBuffer(const mjModel* a, const mjModel* b) {
  return a->nbuffer == b->nbuffer && std::memcmp(a->buffer, b->buffer, a->nbuffer) == 0 &&
         a->opt.timestep == b->opt.timestep;
}

bool SameSample(const Sample& a, const Sample& b) {
  return a.step == b.step && a.q == b.q && a.dq == b.dq && a.tau == b.tau && a.imu_gyro_b == b.imu_gyro_b &&
         a.imu_acc_b == b.imu_acc_b && a.base_pos_w == b.base_pos_w && a.base_quat_wxyz == b.base_quat_wxyz &&
         a.base_lin_vel_w == b.base_lin_vel_w && a.foot_force_n == b.foot_force_n;
}

int BodyId(const mjModel* m, const std::string& name) { return mj_name2id(m, mjOBJ_BODY, name.c_str()); }

// Toy: pelvis a 10 kg box of half sizes 0.15 x 0.1 x 0.05 m (inertia m/3 (b^2 + c^2), ...), 29
// links of 0.2 kg. Scales: pelvis 1.2, link_5 0.8, the world's entry (ignored) 7.
TEST(PlantParams, RandomizeScalesMassInertiaComAndFrictionAsSetBodyParams) {
  auto plant = LoadToy();
  const mjModel* m = plant->model();
  const int pelvis = BodyId(m, "pelvis"), link5 = BodyId(m, "link_5");
  ASSERT_GT(pelvis, 0);
  ASSERT_GT(link5, 0);
  ASSERT_DOUBLE_EQ(m->body_mass[pelvis], 10.0);
  ASSERT_NEAR(m->body_inertia[3 * pelvis + 0], 10.0 / 3 * (0.01 + 0.0025), 1e-12);
  ASSERT_NEAR(m->body_inertia[3 * pelvis + 1], 10.0 / 3 * (0.0225 + 0.0025), 1e-12);
  ASSERT_NEAR(m->body_inertia[3 * pelvis + 2], 10.0 / 3 * (0.0225 + 0.01), 1e-12);
  const ModelCopy nominal(m);

  PlantParams p;
  p.friction = 0.7;
  p.body_mass_scale.assign(m->nbody, 1.0);
  p.body_mass_scale[0] = 7.0;
  p.body_mass_scale[pelvis] = 1.2;
  p.body_mass_scale[link5] = 0.8;
  p.base_mass_add_kg = 1.5;
  p.base_com_offset_m = {0.01, -0.02, 0.03};
  std::string error;
  ASSERT_TRUE(plant->Randomize(p, &error)) << error;
  m = plant->model();

  // Pelvis: 10 * 1.2 + 1.5 = 13.5 kg; inertia x 1.2 x 13.5 / 12 = x 1.35.
  EXPECT_DOUBLE_EQ(m->body_mass[pelvis], 13.5);
  EXPECT_NEAR(m->body_inertia[3 * pelvis + 0], 0.05625, 1e-12);
  EXPECT_NEAR(m->body_inertia[3 * pelvis + 1], 0.1125, 1e-12);
  EXPECT_NEAR(m->body_inertia[3 * pelvis + 2], 0.14625, 1e-12);
  for (int k = 0; k < 3; ++k) EXPECT_EQ(m->body_ipos[3 * pelvis + k], p.base_com_offset_m[k]);  // nominal 0
  // link_5: 0.2 * 0.8 = 0.16 kg, inertia x 0.8; the others as loaded; the world massless.
  EXPECT_DOUBLE_EQ(m->body_mass[link5], 0.16);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(m->body_inertia[3 * link5 + k], nominal.m->body_inertia[3 * link5 + k] * 0.8);
  }
  for (int b = 0; b < m->nbody; ++b) {
    if (b == pelvis || b == link5) continue;
    EXPECT_EQ(m->body_mass[b], nominal.m->body_mass[b]) << b;
    EXPECT_EQ(m->body_ipos[3 * b], nominal.m->body_ipos[3 * b]) << b;
  }
  // mj_setConst ran: the world's subtree mass is 13.5 + 27 * 0.2 + 0.16 + 0.2 (link_0..28 but 5).
  EXPECT_NEAR(m->body_subtreemass[0], 13.5 + 28 * 0.2 + 0.16, 1e-12);
  for (int g = 0; g < m->ngeom; ++g) {
    EXPECT_EQ(m->geom_friction[3 * g], 0.7) << g;
    EXPECT_EQ(m->geom_friction[3 * g + 1], nominal.m->geom_friction[3 * g + 1]) << g;
    EXPECT_EQ(m->geom_friction[3 * g + 2], nominal.m->geom_friction[3 * g + 2]) << g;
  }

  // Resets keep the parameters.
  plant->ResetProne();
  plant->ResetStand();
  EXPECT_DOUBLE_EQ(plant->model()->body_mass[pelvis], 13.5);
  EXPECT_EQ(plant->model()->geom_friction[0], 0.7);

  // No scales (num_bodies 0): every body as loaded, the pelvis 10 + 2 kg; friction 0: the model's.
  PlantParams q;
  q.base_mass_add_kg = 2.0;
  ASSERT_TRUE(plant->Randomize(q, &error)) << error;
  m = plant->model();
  EXPECT_DOUBLE_EQ(m->body_mass[pelvis], 12.0);
  EXPECT_NEAR(m->body_inertia[3 * pelvis], 10.0 / 3 * 0.0125 * 1.2, 1e-12);
  EXPECT_EQ(m->body_mass[link5], 0.2);
  EXPECT_EQ(m->body_ipos[3 * pelvis + 2], nominal.m->body_ipos[3 * pelvis + 2]);
  for (int g = 0; g < m->ngeom; ++g) EXPECT_EQ(m->geom_friction[3 * g], nominal.m->geom_friction[3 * g]);
  EXPECT_EQ(plant->controls_refused(), 0);
}

void ExpectNominalRestoresTheModel(Plant* plant) {
  const ModelCopy loaded(plant->model());
  PlantParams p;
  p.friction = 0.4;
  p.body_mass_scale.assign(plant->model()->nbody, 1.1);
  p.base_mass_add_kg = 3.0;
  p.base_com_offset_m = {0.02, 0.0, -0.01};
  p.kp_scale = 0.9;
  p.kd_scale = 1.2;
  p.motor_strength = 1.3;
  std::string error;
  ASSERT_TRUE(plant->Randomize(p, &error)) << error;
  EXPECT_FALSE(SameBuffer(plant->model(), loaded.m));
  ASSERT_TRUE(plant->Randomize(PlantParams{}, &error)) << error;
  EXPECT_TRUE(SameBuffer(plant->model(), loaded.m));
  // Every scale given as 1 is nominal too.
  ASSERT_TRUE(plant->Randomize(p, &error)) << error;
  PlantParams ones;
  ones.body_mass_scale.assign(plant->model()->nbody, 1.0);
  ASSERT_TRUE(plant->Randomize(ones, &error)) << error;
  EXPECT_TRUE(SameBuffer(plant->model(), loaded.m));
}

TEST(PlantParams, NominalRandomizeRestoresTheLoadedModelBitForBit) {
  auto plant = LoadToy();
  ExpectNominalRestoresTheModel(plant.get());
  // ... and the same physics as a plant that was never randomized.
  auto fresh = LoadToy();
  std::mt19937_64 gen(5);
  for (int n = 0; n < 40; ++n) {
    const MotorCommand c = RandomCommand(&gen, 30.0, 1.0);
    plant->SetCommand(c);
    fresh->SetCommand(c);
    plant->Advance(5);
    fresh->Advance(5);
    ASSERT_TRUE(SameSample(plant->Truth(), fresh->Truth())) << n;
  }
}

TEST(PlantParamsG1, NominalRandomizeRestoresTheLoadedModelBitForBit) {
  if (!HaveG1()) GTEST_SKIP() << kG1Scene << " not generated yet";
  auto plant = Plant::Load(kG1Scene, TestOptions(), G1MotorNames());
  ExpectNominalRestoresTheModel(plant.get());
}

// Each bad control is refused whole: false, the field named, counted; the plant then runs
// bit-identically to one that never got it (model, state, PD scales, noise stream, latency).
TEST(PlantParams, InvalidRandomizeOrResetPoseIsRefusedCountedAndChangesNothing) {
  PlantOptions o = TestOptions();
  o.noise.q = 0.01;
  o.noise.gyro = 0.02;
  o.latency_s = 0.004;
  o.seed = 4;
  auto plant = LoadToy(o);
  auto reference = LoadToy(o);
  const ModelCopy loaded(plant->model());
  const int nbody = plant->model()->nbody;
  using Mutate = std::function<void(PlantParams*)>;
  const std::vector<std::pair<std::string, Mutate>> bad_params = {
      {"friction", [](PlantParams* p) { p->friction = kNan; }},
      {"friction", [](PlantParams* p) { p->friction = -0.1; }},
      {"friction", [](PlantParams* p) { p->friction = kInf; }},
      {"num_bodies", [&](PlantParams* p) { p->body_mass_scale.assign(nbody - 1, 1.0); }},
      {"num_bodies", [&](PlantParams* p) { p->body_mass_scale.assign(nbody + 1, 1.0); }},
      {"body_mass_scale[3]", [&](PlantParams* p) { p->body_mass_scale.assign(nbody, 1.0); p->body_mass_scale[3] = 0.0; }},
      {"body_mass_scale[4]", [&](PlantParams* p) { p->body_mass_scale.assign(nbody, 1.0); p->body_mass_scale[4] = -1.0; }},
      {"body_mass_scale[1]", [&](PlantParams* p) { p->body_mass_scale.assign(nbody, 1.0); p->body_mass_scale[1] = kNan; }},
      {"base_mass_add_kg", [](PlantParams* p) { p->base_mass_add_kg = kNan; }},
      {"base_mass_add_kg", [](PlantParams* p) { p->base_mass_add_kg = -15.0; }},  // pelvis 10 x 1.5 kg -> 0
      {"base_com_offset_m[1]", [](PlantParams* p) { p->base_com_offset_m[1] = kInf; }},
      {"kp_scale", [](PlantParams* p) { p->kp_scale = 0.0; }},
      {"kp_scale", [](PlantParams* p) { p->kp_scale = -1.0; }},
      {"kp_scale", [](PlantParams* p) { p->kp_scale = kNan; }},
      {"kd_scale", [](PlantParams* p) { p->kd_scale = 0.0; }},
      {"motor_strength", [](PlantParams* p) { p->motor_strength = 0.0; }},
      {"motor_strength", [](PlantParams* p) { p->motor_strength = kInf; }},
      {"noise_q", [](PlantParams* p) { p->noise.q = -0.1; }},
      {"noise_dq", [](PlantParams* p) { p->noise.dq = kInf; }},
      {"noise_gyro", [](PlantParams* p) { p->noise.gyro = -1e-9; }},
      {"noise_acc", [](PlantParams* p) { p->noise.acc = kNan; }},
      {"latency_s", [](PlantParams* p) { p->latency_s = -0.002; }},
      {"latency_s", [](PlantParams* p) { p->latency_s = kNan; }},
      {"latency_s", [](PlantParams* p) { p->latency_s = kInf; }},
      {"latency_s", [](PlantParams* p) { p->latency_s = 1.5; }},
  };
  using MutatePose = std::function<void(Pose*)>;
  const std::vector<std::pair<std::string, MutatePose>> bad_poses = {
      {"pose_base_quat_wxyz", [](Pose* p) { p->base_quat_wxyz = {0.4, 0, 0, 0}; }},
      {"pose_base_quat_wxyz", [](Pose* p) { p->base_quat_wxyz = {0, 0, 0, 0}; }},
      {"pose_base_quat_wxyz[2]", [](Pose* p) { p->base_quat_wxyz[2] = kNan; }},
      {"pose_base_pos_w[0]", [](Pose* p) { p->base_pos_w[0] = kInf; }},
      {"pose_joint_pos[7]", [](Pose* p) { p->joint_pos[7] = kNan; }},
  };
  std::mt19937_64 gen(2);
  int64_t refused = 0;
  // "field: why, got value" or "field (name): ..."
  auto names = [](const std::string& error, const std::string& field) {
    return error.rfind(field, 0) == 0 && error.size() > field.size() &&
           (error[field.size()] == ':' || error[field.size()] == ' ');
  };
  auto run_both = [&](const std::string& what) {
    const MotorCommand c = RandomCommand(&gen, 20.0, 1.0);
    plant->SetCommand(c);
    reference->SetCommand(c);
    for (int k = 0; k < 4; ++k) {
      plant->Step();
      reference->Step();
      ASSERT_TRUE(SameSample(plant->Measure(), reference->Measure())) << what;
      ASSERT_TRUE(SameSample(plant->Truth(), reference->Truth())) << what;
    }
    ASSERT_TRUE(SameBuffer(plant->model(), loaded.m)) << what;
  };
  for (const auto& [field, mutate] : bad_params) {
    PlantParams p;
    p.body_mass_scale.assign(nbody, 1.5);
    p.kp_scale = 2.0;
    p.latency_s = 0.01;
    p.seed = 99;
    mutate(&p);
    std::string error;
    EXPECT_FALSE(plant->Randomize(p, &error)) << field;
    EXPECT_TRUE(names(error, field)) << "expected '" << field << ": ...', got '" << error << "'";
    EXPECT_EQ(plant->controls_refused(), ++refused);
    run_both(field);
  }
  for (const auto& [field, mutate] : bad_poses) {
    Pose pose;
    pose.base_pos_w = {0, 0, 1.0};
    mutate(&pose);
    std::string error;
    EXPECT_FALSE(plant->ResetPose(pose, &error)) << field;
    EXPECT_TRUE(names(error, field)) << "expected '" << field << ": ...', got '" << error << "'";
    EXPECT_EQ(plant->controls_refused(), ++refused);
    run_both(field);
  }
  EXPECT_EQ(reference->controls_refused(), 0);
}

// Rest at the toy keyframe (dq = 0): q_des = q + 0.1, dq_des = 0.5, kp 20, kd 2, tau_ff 0.3 with
// kp x 0.8 and kd x 1.25: 0.3 + 16 * 0.1 + 2.5 * 0.5 = 3.15 N m, clamped to +-0.5 (5 + i).
TEST(PlantParams, KpKdScalesAndMotorStrengthEnterThePdTorque) {
  auto plant = LoadToy();
  PlantParams p;
  p.kp_scale = 0.8;
  p.kd_scale = 1.25;
  p.motor_strength = 0.5;
  std::string error;
  ASSERT_TRUE(plant->Randomize(p, &error)) << error;
  const Sample s = plant->Truth();
  MotorCommand c;
  for (int i = 0; i < kNumMotors; ++i) {
    c.q_des[i] = s.q[i] + 0.1;
    c.dq_des[i] = 0.5;
    c.kp[i] = 20.0;
    c.kd[i] = 2.0;
    c.tau_ff[i] = 0.3;
  }
  ASSERT_TRUE(plant->SetCommand(c));
  plant->Step();
  const ModelIndex& ix = plant->index();
  for (int i = 0; i < kNumMotors; ++i) {
    const double want = i == 0 ? 2.5 : i == 1 ? 3.0 : 3.15;
    EXPECT_NEAR(plant->Truth().tau[i], want, 1e-12) << i;
    EXPECT_EQ(plant->data()->actuator_force[ix.actuator[i]], plant->Truth().tau[i]) << i;
  }
  // Stronger motors: tau_ff 12 -> 14.85 N m against +-2 (5 + i): MuJoCo applies past the model's
  // own ctrlrange (the plant scales it too).
  p.motor_strength = 2.0;
  ASSERT_TRUE(plant->Randomize(p, &error)) << error;
  plant->ResetStand();
  for (int i = 0; i < kNumMotors; ++i) {
    c.q_des[i] = plant->Truth().q[i] + 0.1;
    c.tau_ff[i] = 12.0;
  }
  ASSERT_TRUE(plant->SetCommand(c));
  plant->Step();
  for (int i = 0; i < kNumMotors; ++i) {
    const double want = std::min(14.85, 2.0 * (5.0 + i));
    EXPECT_NEAR(plant->Truth().tau[i], want, 1e-12) << i;
    EXPECT_EQ(plant->data()->actuator_force[ix.actuator[i]], plant->Truth().tau[i]) << i;
  }
}

// The sampled torque (sim_truth_t.joint_tau) is the PD law with the scaled gains and limits on
// the state the substep started from, at random states and commands, both clamps hit.
TEST(PlantParams, JointTauIsThePdFormulaWithTheScales) {
  auto plant = LoadToy();
  PlantParams p;
  p.kp_scale = 1.3;
  p.kd_scale = 0.7;
  p.motor_strength = 0.8;
  std::string error;
  ASSERT_TRUE(plant->Randomize(p, &error)) << error;
  std::mt19937_64 gen(11);
  int clamped = 0, inside = 0;
  for (int trial = 0; trial < 200; ++trial) {
    if (trial % 20 == 0) plant->ResetFallen(trial);
    const MotorCommand c = RandomCommand(&gen, 40.0, 2.0);
    ASSERT_TRUE(plant->SetCommand(c));
    const Sample s = plant->Truth();
    plant->Step();
    for (int i = 0; i < kNumMotors; ++i) {
      const double raw = c.tau_ff[i] + c.kp[i] * 1.3 * (c.q_des[i] - s.q[i]) + c.kd[i] * 0.7 * (c.dq_des[i] - s.dq[i]);
      const double limit = 0.8 * (5.0 + i);
      ASSERT_DOUBLE_EQ(plant->Truth().tau[i], std::clamp(raw, -limit, limit)) << trial << " " << i;
      (std::fabs(raw) > limit ? clamped : inside) += 1;
    }
  }
  EXPECT_GT(clamped, 100);
  EXPECT_GT(inside, 100);
  plant->SetCommand(MotorCommand{});
  plant->Advance(30);  // stale: limp
  EXPECT_TRUE(plant->motors_limp());
  for (double t : plant->Truth().tau) EXPECT_EQ(t, 0.0);
}

// Motor i = toy joint 28 - i: pose value i lands on that joint, by name.
TEST(PlantParams, ResetPoseSetsTheJointsByNameClampedWithANormalizedQuaternion) {
  std::vector<std::string> reversed;
  for (int i = 0; i < kNumMotors; ++i) reversed.push_back(ToyJointName(kNumMotors - 1 - i));
  auto plant = LoadToy(TestOptions(), {}, reversed);
  const mjModel* m = plant->model();
  plant->SetCommand(MotorCommand{});
  plant->Advance(3);  // moving: the reset must zero the velocity
  Pose pose;
  pose.base_pos_w = {0.3, -0.2, 1.0};  // the links reach 0.12 m below the pelvis: clear of the floor
  pose.base_quat_wxyz = {0.0, 0.0, 0.0, 2.0};
  // The toy's range='-1.5 1.5' is in MJCF's default unit, degrees: +-0.0262 rad.
  const double range = m->jnt_range[2 * mj_name2id(m, mjOBJ_JOINT, ToyJointName(0).c_str()) + 1];
  ASSERT_NEAR(range, 1.5 * M_PI / 180.0, 1e-15);
  std::array<double, kNumMotors> want;
  for (int i = 0; i < kNumMotors; ++i) {
    pose.joint_pos[i] = 0.002 * (i - 14);  // inside the range for motors 1 .. 27
    want[i] = std::clamp(pose.joint_pos[i], -range, range);
  }
  pose.joint_pos[5] = 9.0;
  want[5] = range;
  pose.joint_pos[6] = -9.0;
  want[6] = -range;
  std::string error;
  ASSERT_TRUE(plant->ResetPose(pose, &error)) << error;
  const mjData* d = plant->data();
  for (int i = 0; i < kNumMotors; ++i) {
    const int j = mj_name2id(m, mjOBJ_JOINT, ToyJointName(kNumMotors - 1 - i).c_str());
    EXPECT_EQ(d->qpos[m->jnt_qposadr[j]], want[i]) << i;
    EXPECT_EQ(plant->Truth().q[i], want[i]) << i;
  }
  for (int v = 0; v < m->nv; ++v) EXPECT_EQ(d->qvel[v], 0.0) << v;
  const Sample& t = plant->Truth();
  EXPECT_EQ(t.base_pos_w, pose.base_pos_w);  // clear of the floor: left where it is
  const std::array<double, 4> unit = {0.0, 0.0, 0.0, 1.0};
  EXPECT_EQ(t.base_quat_wxyz, unit);
  // Below the floor: raised until the box (half height 0.05 m) touches, +2 cm.
  pose.base_pos_w = {0.0, 0.0, -0.3};
  ASSERT_TRUE(plant->ResetPose(pose, &error)) << error;
  EXPECT_NEAR(plant->Truth().base_pos_w[2], 0.07, 1e-6);
  for (int c = 0; c < d->ncon; ++c) EXPECT_GT(d->contact[c].dist, -1e-6);
  EXPECT_EQ(plant->TakeSupport().steps, 0);  // a reset restarts the tallies
}

// The G1 at its keyframe joints except one motor: only the joint of that motor's name moves.
TEST(PlantParamsG1, ResetPoseMovesTheJointOfTheMotorsName) {
  if (!HaveG1()) GTEST_SKIP() << kG1Scene << " not generated yet";
  auto plant = Plant::Load(kG1Scene, TestOptions(), G1MotorNames());
  const mjModel* m = plant->model();
  const int key = mj_name2id(m, mjOBJ_KEY, "stand");
  ASSERT_GE(key, 0);
  auto adr = [&](int motor) {
    return m->jnt_qposadr[mj_name2id(m, mjOBJ_JOINT, common::kMotorJointNames[motor])];
  };
  Pose pose;
  pose.base_pos_w = {0.0, 0.0, 2.0};
  for (int i = 0; i < kNumMotors; ++i) pose.joint_pos[i] = m->key_qpos[key * m->nq + adr(i)];
  const int moved = 18;  // left_elbow_joint in g1.JOINT_NAMES
  ASSERT_STREQ(common::kMotorJointNames[moved], "left_elbow_joint");
  pose.joint_pos[moved] += 0.5;
  std::string error;
  ASSERT_TRUE(plant->ResetPose(pose, &error)) << error;
  for (int i = 0; i < kNumMotors; ++i) {
    const double key_q = m->key_qpos[key * m->nq + adr(i)];
    EXPECT_EQ(plant->data()->qpos[adr(i)], i == moved ? key_q + 0.5 : key_q) << common::kMotorJointNames[i];
  }
  EXPECT_EQ(plant->Truth().base_pos_w[2], 2.0);
}

TEST(PlantParams, RandomizeSetsTheLatencyAndTheNoise) {
  PlantOptions o = TestOptions();
  o.noise.q = 0.05;  // the startup noise, replaced below
  o.noise.acc = 0.1;
  o.seed = 1;
  auto plant = LoadToy(o);
  std::mt19937_64 gen(1);
  plant->SetCommand(RandomCommand(&gen, 10.0, 0.5));
  plant->Advance(3);
  std::string error;
  PlantParams p;  // noise 0, latency 0: the measurement is the truth
  ASSERT_TRUE(plant->Randomize(p, &error)) << error;
  plant->Advance(2);
  EXPECT_TRUE(SameSample(plant->Measure(), plant->Truth()));

  // Latency 3 substeps: once 3 substeps have passed, the sample of 3 substeps earlier.
  p.latency_s = 0.006;
  ASSERT_TRUE(plant->Randomize(p, &error)) << error;
  std::vector<Sample> truth;
  for (int k = 0; k < 12; ++k) {
    plant->Step();
    truth.push_back(plant->Truth());
    if (k >= 3) {
      ASSERT_TRUE(SameSample(plant->Measure(), truth[k - 3])) << k;
    }
  }
  // Down to 1 substep: at once (the ring keeps what it had).
  p.latency_s = 0.002;
  ASSERT_TRUE(plant->Randomize(p, &error)) << error;
  EXPECT_TRUE(SameSample(plant->Measure(), truth[truth.size() - 2]));
  plant->Step();
  EXPECT_TRUE(SameSample(plant->Measure(), truth.back()));

  // Noise std 0.02 on q from seed 9: sample std within 5 %; the seed restarts the stream.
  p.latency_s = 0.0;
  p.noise.q = 0.02;
  p.seed = 9;
  ASSERT_TRUE(plant->Randomize(p, &error)) << error;
  const Sample first = plant->Measure();
  double sum = 0.0, sum2 = 0.0;
  int n = 0;
  for (int draw = 0; draw < 400; ++draw) {
    const Sample s = draw == 0 ? first : plant->Measure();
    for (int i = 0; i < kNumMotors; ++i, ++n) {
      const double e = s.q[i] - plant->Truth().q[i];
      sum += e;
      sum2 += e * e;
    }
    EXPECT_EQ(s.dq, plant->Truth().dq);
    EXPECT_EQ(s.imu_acc_b, plant->Truth().imu_acc_b);
  }
  const double mean = sum / n, std_dev = std::sqrt(sum2 / n - mean * mean);
  EXPECT_NEAR(std_dev, 0.02, 0.001);
  EXPECT_NEAR(mean, 0.0, 0.001);
  ASSERT_TRUE(plant->Randomize(p, &error)) << error;
  EXPECT_TRUE(SameSample(plant->Measure(), first));

  // A latency past kMaxLatencyS is refused at load as well.
  o.latency_s = 1.5;
  EXPECT_THROW(LoadToy(o), std::invalid_argument);
}

// Latency 3 substeps: after a reset the sensors show the reset state until it is 3 substeps old,
// then the state 3 substeps back; never the state before the reset (as the python backend).
TEST(PlantParams, AResetRestartsTheSensorHistory) {
  PlantOptions o = TestOptions();
  o.latency_s = 0.006;
  auto plant = LoadToy(o);
  std::mt19937_64 gen(3);
  plant->SetCommand(RandomCommand(&gen, 20.0, 1.0));
  plant->Advance(10);
  Pose pose;
  pose.base_pos_w = {0.0, 0.0, 1.0};
  std::string error;
  ASSERT_TRUE(plant->ResetPose(pose, &error)) << error;
  std::vector<Sample> truth = {plant->Truth()};
  EXPECT_TRUE(SameSample(plant->Measure(), truth[0]));
  for (int k = 1; k <= 6; ++k) {
    plant->Step();
    truth.push_back(plant->Truth());
    EXPECT_TRUE(SameSample(plant->Measure(), truth[std::max(0, k - 3)])) << k;
  }
  plant->ResetProne();  // the other resets alike
  EXPECT_TRUE(SameSample(plant->Measure(), plant->Truth()));
}

TEST(PlantParams, LoadFailsWithoutTheFootLinks) {
  ToyOptions t;
  t.name_feet = false;
  const std::string path = WriteToyMjcf(t);
  std::string what;
  try {
    Plant::Load(path, TestOptions());
  } catch (const ModelError& e) {
    what = e.what();
  }
  unlink(path.c_str());
  EXPECT_NE(what.find("missing body 'left_ankle_roll_link' (foot link)"), std::string::npos) << what;
  EXPECT_NE(what.find("missing body 'right_ankle_roll_link' (foot link)"), std::string::npos) << what;
}

// Stand gains and default pose of the fixture bundle (ctest's G1_SIM_TEST_BUNDLE), in motor order.
bool BundleStandCommand(const Plant& plant, MotorCommand* c) {
  const char* dir = std::getenv("G1_SIM_TEST_BUNDLE");
  if (!dir) return false;
  std::ifstream in(std::string(dir) + "/bundle.json");
  if (!in.good()) return false;
  const nlohmann::json b = nlohmann::json::parse(in);
  for (int i = 0; i < kNumMotors; ++i) {
    const int slot = b.at("motor_index").at(i).get<int>();
    if (b.at("joint_names").at(i).get<std::string>() != plant.index().motor_names[slot]) return false;
    c->kp[slot] = b.at("stand").at("kp").at(i).get<double>();
    c->kd[slot] = b.at("stand").at("kd").at(i).get<double>();
    c->q_des[slot] = b.at("joints").at("default_pos").at(i).get<double>();
  }
  return true;
}

TEST(PlantParamsG1, NonfootForceIsZeroStandingOnTheFeet) {
  if (!HaveG1()) GTEST_SKIP() << kG1Scene << " not generated yet";
  auto plant = Plant::Load(kG1Scene, TestOptions(), G1MotorNames());
  MotorCommand c;
  if (!BundleStandCommand(*plant, &c)) GTEST_SKIP() << "G1_SIM_TEST_BUNDLE unset or unreadable";
  for (int period = 0; period < 100; ++period) {  // 2 s
    ASSERT_TRUE(plant->SetCommand(c));
    plant->Advance(10);
    const SupportTally t = plant->TakeSupport();
    ASSERT_EQ(t.both, 10) << period;
    ASSERT_EQ(t.nonfoot_force_max_n, 0.0) << period;
  }
}

// Lying face down, settled: a non-foot contact carries weight, no single contact more than the
// whole weight (the normal forces on the flat floor sum to m g at rest).
TEST(PlantParamsG1, NonfootForceIsPositiveLyingProneAndZeroAfterAReset) {
  if (!HaveG1()) GTEST_SKIP() << kG1Scene << " not generated yet";
  auto plant = Plant::Load(kG1Scene, TestOptions(), G1MotorNames());
  plant->ResetProne();
  EXPECT_EQ(plant->TakeSupport().nonfoot_force_max_n, 0.0);
  plant->Advance(1000);  // 2 s limp
  plant->TakeSupport();
  plant->Advance(100);
  const SupportTally t = plant->TakeSupport();
  const mjModel* m = plant->model();
  const double weight = m->body_subtreemass[plant->index().base_body] * -m->opt.gravity[2];
  std::printf("G1 prone, settled: largest non-foot floor force %.2f N (weight %.2f N)\n",
              t.nonfoot_force_max_n, weight);
  EXPECT_GT(t.nonfoot_force_max_n, 1.0);
  EXPECT_LT(t.nonfoot_force_max_n, 1.05 * weight);
  plant->Advance(10);
  plant->ResetStand();
  EXPECT_EQ(plant->TakeSupport().nonfoot_force_max_n, 0.0);
}

}  // namespace
}  // namespace g1::sim
