// Loads the generated G1 scene (assets/g1/scene.xml) with the MuJoCo the C++ plant links
// (Debian's 2.2) and checks what the C++ side relies on: 7 + 29 qpos, 6 + 29 dofs, 29 motors
// named like their joints in joint order, the IMU and foot sensors, the "stand" keyframe with the
// feet on the floor, and that it steps without blowing up.
#include <mujoco/mujoco.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <string>

namespace {

struct ModelDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
};
struct DataDeleter {
  void operator()(mjData* d) const { mj_deleteData(d); }
};
using ModelPtr = std::unique_ptr<mjModel, ModelDeleter>;
using DataPtr = std::unique_ptr<mjData, DataDeleter>;

class G1Model : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    char error[1000] = "";
    model_.reset(mj_loadXML(SDAMP_G1_SCENE, nullptr, error, sizeof(error)));
    ASSERT_NE(model_, nullptr) << SDAMP_G1_SCENE << ": " << error;
  }
  static void TearDownTestSuite() { model_.reset(); }

  int Id(mjtObj type, const std::string& name) const {
    return mj_name2id(model_.get(), type, name.c_str());
  }

  static ModelPtr model_;
};
ModelPtr G1Model::model_;

TEST_F(G1Model, SizesAreFloatingBasePlus29Hinges) {
  const mjModel* m = model_.get();
  EXPECT_EQ(m->nq, 36);
  EXPECT_EQ(m->nv, 35);
  EXPECT_EQ(m->nu, 29);
  const int base = Id(mjOBJ_JOINT, "floating_base_joint");
  ASSERT_EQ(base, 0);
  EXPECT_EQ(m->jnt_type[base], mjJNT_FREE);
  EXPECT_EQ(m->jnt_bodyid[base], Id(mjOBJ_BODY, "pelvis"));
  for (int j = 1; j < m->njnt; ++j) EXPECT_EQ(m->jnt_type[j], mjJNT_HINGE) << j;
  EXPECT_DOUBLE_EQ(m->opt.timestep, 0.005);
  EXPECT_EQ(m->opt.integrator, mjINT_EULER);
}

TEST_F(G1Model, MotorsAreNamedLikeTheirJointsInJointOrder) {
  const mjModel* m = model_.get();
  for (int i = 0; i < m->nu; ++i) {
    const int joint = m->actuator_trnid[2 * i];
    ASSERT_EQ(joint, i + 1) << "actuator " << i;
    EXPECT_STREQ(mj_id2name(m, mjOBJ_ACTUATOR, i), mj_id2name(m, mjOBJ_JOINT, joint));
    EXPECT_EQ(m->actuator_trntype[i], mjTRN_JOINT);
    EXPECT_EQ(m->actuator_gainprm[i * mjNGAIN], 1.0);
    EXPECT_TRUE(m->actuator_ctrllimited[i]);
    EXPECT_GT(m->actuator_ctrlrange[2 * i + 1], 0.0);
    EXPECT_EQ(m->actuator_ctrlrange[2 * i], -m->actuator_ctrlrange[2 * i + 1]);
  }
  EXPECT_STREQ(mj_id2name(m, mjOBJ_ACTUATOR, 0), "left_hip_pitch_joint");
  EXPECT_STREQ(mj_id2name(m, mjOBJ_ACTUATOR, 28), "right_wrist_yaw_joint");
  EXPECT_EQ(m->actuator_ctrlrange[2 * 3 + 1], 139.0);  // left knee, N7520-22.5
}

TEST_F(G1Model, SensorsExistByNameOnTheirSites) {
  const mjModel* m = model_.get();
  struct Expected {
    const char* name;
    mjtSensor type;
    int dim;
    const char* site;
  };
  const Expected expected[] = {
      {"imu_quat", mjSENS_FRAMEQUAT, 4, "imu_in_pelvis"},
      {"imu_gyro", mjSENS_GYRO, 3, "imu_in_pelvis"},
      {"imu_acc", mjSENS_ACCELEROMETER, 3, "imu_in_pelvis"},
      {"left_foot_touch", mjSENS_TOUCH, 1, "left_foot"},
      {"right_foot_touch", mjSENS_TOUCH, 1, "right_foot"},
  };
  for (const Expected& e : expected) {
    const int id = Id(mjOBJ_SENSOR, e.name);
    ASSERT_GE(id, 0) << e.name;
    EXPECT_EQ(m->sensor_type[id], e.type) << e.name;
    EXPECT_EQ(m->sensor_dim[id], e.dim) << e.name;
    EXPECT_EQ(m->sensor_objtype[id], mjOBJ_SITE) << e.name;
    EXPECT_EQ(m->sensor_objid[id], Id(mjOBJ_SITE, e.site)) << e.name;
  }
}

TEST_F(G1Model, StandKeyframePutsTheLowestFootPointOnTheFloor) {
  const mjModel* m = model_.get();
  const int key = Id(mjOBJ_KEY, "stand");
  ASSERT_GE(key, 0);
  DataPtr d(mj_makeData(m));
  mj_resetDataKeyframe(m, d.get(), key);
  mj_kinematics(m, d.get());
  double lowest = std::numeric_limits<double>::infinity();
  const int feet[] = {Id(mjOBJ_BODY, "left_ankle_roll_link"), Id(mjOBJ_BODY, "right_ankle_roll_link")};
  for (int g = 0; g < m->ngeom; ++g) {
    if (m->geom_bodyid[g] != feet[0] && m->geom_bodyid[g] != feet[1]) continue;
    ASSERT_EQ(m->geom_type[g], mjGEOM_CAPSULE) << "foot geom " << g;
    const double* axis_z = d->geom_xmat + 9 * g;  // row-major: column 2 is (m[2], m[5], m[8])
    const double half = m->geom_size[3 * g + 1];
    const double low = d->geom_xpos[3 * g + 2] - std::fabs(axis_z[8]) * half - m->geom_size[3 * g];
    lowest = std::min(lowest, low);
  }
  EXPECT_NEAR(lowest, 0.0, 1e-9);
}

TEST_F(G1Model, StepsFromStandWithFiniteStateAndFootContact) {
  const mjModel* m = model_.get();
  DataPtr d(mj_makeData(m));
  mj_resetDataKeyframe(m, d.get(), Id(mjOBJ_KEY, "stand"));
  for (int i = 0; i < 40; ++i) mj_step(m, d.get());  // 0.2 s with zero torque: the robot starts to sag
  for (int i = 0; i < m->nq; ++i) ASSERT_TRUE(std::isfinite(d->qpos[i])) << i;
  const double touch = d->sensordata[m->sensor_adr[Id(mjOBJ_SENSOR, "left_foot_touch")]] +
                       d->sensordata[m->sensor_adr[Id(mjOBJ_SENSOR, "right_foot_touch")]];
  EXPECT_GT(touch, 0.0);
  EXPECT_GT(d->qpos[2], 0.5);
  EXPECT_NEAR(d->time, 0.2, 1e-12);
}

}  // namespace
