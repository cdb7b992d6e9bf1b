// The G1 plant: MuJoCo model + motor PD + IMU/joint sampling + scenarios. No LCM, one thread.
//
// Clock: the plant's own simulated time, sim_time_s() = substeps * dt, monotonic over resets.
// Frames: world z up; base velocities as MuJoCo's free joint (linear in world, angular in body).
// Motor order: motor i is the hinge joint motor_joint_names[i] (given at load) driven by the
// motor actuator named like that joint; with no names given, the model's actuator order.
// Parameters: the model as loaded until Randomize; resets keep the current parameters.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <mujoco/mujoco.h>

#include "g1_deploy_defaults.h"
#include "g1_motor_table.h"
#include "motor_pd.h"

namespace g1::sim {

// The model is missing something the plant needs; what() names every missing or wrong item.
class ModelError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Names the plant resolves in the MJCF (the team's fixed names, assets/g1/*.xml).
struct ModelNames {
  std::string base_joint = "floating_base_joint";
  std::string base_body = "pelvis";
  std::string imu_site = "imu_in_pelvis";
  std::string imu_quat = "imu_quat";
  std::string imu_gyro = "imu_gyro";
  std::string imu_acc = "imu_acc";
  std::array<std::string, 2> foot_touch = {"left_foot_touch", "right_foot_touch"};
  // The foot links, left then right (g1.FEET_BODIES through the generated motor table).
  std::array<std::string, 2> foot_bodies = {common::kFootBodyNames[0], common::kFootBodyNames[1]};
  std::string stand_key = "stand";
};
static_assert(common::kNumFeet == 2, "ModelNames::foot_bodies holds a left and a right foot");

// What a geom is to the contact measures: on the world body (the floor), on a robot body (the
// subtree of the base) other than the foot links, or neither (a foot, another free body).
enum class GeomKind : int8_t { kOther, kFloor, kRobotNonFoot };

// Indices into mjModel/mjData, resolved once at load.
struct ModelIndex {
  int base_body = -1;
  int base_qpos = -1;  // free joint: pos (3), quat wxyz (4)
  int base_dof = -1;   // free joint: lin vel world (3), ang vel body (3)
  std::array<std::string, kNumMotors> motor_names;
  std::array<int, kNumMotors> joint = {};
  std::array<int, kNumMotors> qpos = {};
  std::array<int, kNumMotors> dof = {};
  std::array<int, kNumMotors> actuator = {};
  std::array<double, kNumMotors> tau_min = {};  // N m, actuator ctrlrange
  std::array<double, kNumMotors> tau_max = {};  // N m
  int imu_quat_adr = -1;
  int imu_gyro_adr = -1;
  int imu_acc_adr = -1;
  std::array<int, 2> foot_touch_adr = {-1, -1};
  std::array<int, 2> foot_body = {-1, -1};
  std::vector<GeomKind> geom_kind;  // per geom (ngeom)
  int stand_key = -1;
};

// Resolves every name; throws ModelError listing all that are missing or of the wrong kind.
ModelIndex ResolveModel(const mjModel* m, const std::vector<std::string>& motor_joint_names,
                        const ModelNames& names = {});

// One sample of the robot at time_s (a substep boundary): positions, velocities, orientation and
// gyro of that instant (the state the next substep's motor PD acts on); the accelerometer and
// the foot touch forces, which need the contact forces, are those of the substep that ended
// at time_s; tau is the torque applied during that substep.
struct Sample {
  double time_s = 0.0;
  int64_t step = 0;                        // substep index of the sample
  std::array<double, kNumMotors> q = {};   // rad
  std::array<double, kNumMotors> dq = {};  // rad/s
  std::array<double, kNumMotors> tau = {}; // N m applied during that substep
  std::array<double, 4> imu_quat_wxyz = {1, 0, 0, 0};  // imu site to world
  std::array<double, 3> imu_gyro_b = {};   // rad/s, imu site frame
  std::array<double, 3> imu_acc_b = {};    // specific force, m/s^2, imu site frame
  std::array<double, 3> base_pos_w = {};   // m
  std::array<double, 4> base_quat_wxyz = {1, 0, 0, 0};
  std::array<double, 3> base_lin_vel_w = {};  // m/s
  std::array<double, 3> base_ang_vel_b = {};  // rad/s
  std::array<double, 2> foot_force_n = {};    // touch sensors, N
};

// Foot contact at the physics rate: physics steps, and of those the steps with the left foot,
// the right foot, both feet in contact (touch sensor > 0, as Sample::foot_force_n); and the
// largest normal force of one floor contact on a robot body other than the feet over those steps
// (mj_contactForce, the forces of each step that just ended), N.
struct SupportTally {
  int64_t steps = 0;
  int64_t left = 0;
  int64_t right = 0;
  int64_t both = 0;
  double nonfoot_force_max_n = 0.0;
};

// Standard deviations of zero-mean Gaussian noise added to published measurements.
struct NoiseOptions {
  double q = 0.0;     // rad
  double dq = 0.0;    // rad/s
  double gyro = 0.0;  // rad/s
  double acc = 0.0;   // m/s^2
};

// Elastic band (gantry rope) from an anchor above the pelvis to a harness point fixed on the
// pelvis, attach_height_m above its origin (pelvis frame z), as the gantry's harness holds the
// robot above its centre of mass so that it hangs upright. Pulls only when stretched:
// F = (k (|d| - L) - c v.u) u, u = d / |d|, d = anchor - harness point, v its velocity; applied
// at the harness point (force and moment about the pelvis CoM).
struct BandOptions {
  double stiffness = 1000.0;      // N/m
  double damping = 200.0;         // N s/m, along the rope
  double rope_length_m = 1.0;     // anchor height above the harness point when hanging
  double attach_height_m = 0.4;   // harness point above the pelvis origin, pelvis frame
  double hang_clearance_m = 0.1;  // band on: the pelvis hangs this much above its keyframe height
  double lower_step_m = 0.05;     // default step of BandLower (keyboard)
};

// Longest measurement latency (--latency, Randomize), s: the history ring holds latency / dt
// samples.
inline constexpr double kMaxLatencyS = 1.0;

// The plant's per-trial parameters (sim_control_t RANDOMIZE). The defaults are nominal: with
// them (and noise 0, latency 0) the plant is the model as loaded. Body parameters follow
// sdamp.envs.sim.set_body_params: mass and inertia of every body x its scale; the pelvis then
// gains base_mass_add_kg with its inertia scaled by the same factor, computed from the already
// scaled mass; its centre of mass moves by base_com_offset_m; then mj_setConst.
struct PlantParams {
  double friction = 0.0;                 // sliding friction of every geom; 0 = the model's own
  std::vector<double> body_mass_scale;   // per body, model order, world first (ignored); empty = all 1
  double base_mass_add_kg = 0.0;         // kg
  std::array<double, 3> base_com_offset_m = {};  // pelvis frame, m
  double kp_scale = 1.0;                 // PD kp = commanded kp x this
  double kd_scale = 1.0;                 // PD kd = commanded kd x this
  double motor_strength = 1.0;           // effort limits (PD clamp and ctrlrange) x this
  NoiseOptions noise;
  double latency_s = 0.0;                // measurement delay, rounded to whole substeps
  uint64_t seed = 0;                     // the noise generator restarts from this seed
};

// A start pose (sim_control_t RESET_POSE).
struct Pose {
  std::array<double, 3> base_pos_w = {};               // pelvis origin, world, m
  std::array<double, 4> base_quat_wxyz = {1, 0, 0, 0};  // body to world; normalized by the plant
  std::array<double, kNumMotors> joint_pos = {};       // rad, motor order
};

struct PlantOptions {
  double dt_s = common::kSimDtS;  // physics substep, replaces the MJCF timestep
  double command_timeout_s = common::kSimCommandTimeoutS;  // older command (simulated time) -> limp
  double latency_s = 0.0;            // measurement delay, rounded to whole substeps
  NoiseOptions noise;
  uint64_t seed = 0;                 // noise generator
  BandOptions band;
  ModelNames names;
};

class Plant {
 public:
  // Loads an MJCF file; throws ModelError (load error or missing names), std::invalid_argument
  // for bad options. Starts at keyframe `stand`, limp, band off.
  static std::unique_ptr<Plant> Load(const std::string& mjcf_path, const PlantOptions& options,
                                     const std::vector<std::string>& motor_joint_names = {});
  ~Plant();
  Plant(const Plant&) = delete;
  Plant& operator=(const Plant&) = delete;

  // Takes in a command now (simulated time). A non-finite command is dropped, counted, and
  // releases the held command (limp) until the next valid one. Returns whether it was taken.
  bool SetCommand(const MotorCommand& cmd);

  // One physics substep of dt: PD torque from the held command (zero if none or stale) on the
  // current sample, band, pending push, mj_step2, then mj_step1 and the sample of the new state.
  void Step();
  void Advance(int substeps);

  // Scenarios. Resets keep the clock, the held command, the band state and the parameters
  // (Randomize); they restart the sensor history (Measure shows the reset state until it is
  // `latency` old) and the contact tally.
  void ResetStand();                   // keyframe `stand`, zero velocity
  void ResetProne();                   // default joints, face down, on the floor
  void ResetSupine();                  // default joints, face up, on the floor
  // Default joints, rolled 90 deg about the pelvis x axis, on the floor: on the right flank
  // (body +y up) for an even seed, on the left flank (body +y down) for an odd one.
  void ResetSide(uint64_t seed);
  void ResetFallen(uint64_t seed);     // random tilt and joints (a function of seed), on the floor
  // The pose at zero velocity: base pose (quaternion normalized), motor i's joint at
  // joint_pos[i] clamped into its range, the rest of qpos from keyframe `stand`; then raised
  // until no robot-floor contact penetrates, +2 cm, as the other resets (a pose clear of the
  // floor stays where it is). Refused (false, *error names the field, nothing changes,
  // controls_refused() + 1) for a non-finite value or a quaternion of norm < 0.5.
  bool ResetPose(const Pose& pose, std::string* error);
  // Replaces the plant's parameters (see PlantParams; the noise and latency replace the
  // startup options). Refused as a whole like ResetPose for a non-finite value, friction < 0,
  // a mass scale, kp/kd scale or strength <= 0, a scale count other than 0 or nbody, a pelvis
  // mass <= 0, a noise std < 0, or a latency outside [0, kMaxLatencyS].
  bool Randomize(const PlantParams& params, std::string* error);
  void Push(const std::array<double, 3>& impulse_w);  // N s on the pelvis, next substep
  void BandOn();                       // anchor above the pelvis, hang height from BandOptions
  void BandLower(double dz_m);         // hang height down by dz (> 0)
  void BandOff();

  // Latest sample (the current state, no latency, no noise).
  const Sample& Truth() const { return truth_; }
  // The contact tally (and largest non-foot floor force) of the physics steps since the last
  // call (or the last reset), and a new one started.
  SupportTally TakeSupport();
  // What the sensors report: the sample `latency` ago plus fresh noise (draws the generator).
  Sample Measure();

  double sim_time_s() const { return static_cast<double>(step_) * dt_; }
  int64_t step_count() const { return step_; }
  double dt_s() const { return dt_; }
  bool motors_limp() const { return limp_; }
  bool band_active() const { return band_on_; }
  int64_t commands_applied() const { return commands_applied_; }
  int64_t commands_dropped_nonfinite() const { return commands_dropped_; }
  int64_t controls_refused() const { return controls_refused_; }  // ResetPose, Randomize
  const PlantParams& params() const { return params_; }
  const ModelIndex& index() const { return index_; }
  const mjModel* model() const { return m_; }
  const mjData* data() const { return d_; }

 private:
  Plant(mjModel* m, const PlantOptions& options, ModelIndex index);
  void AfterReset();
  void PlaceOnFloor(double clearance_m, bool keep_if_clear = false);
  void SetBasePoseDefaultJoints(const std::array<double, 4>& quat_wxyz);
  void RecordSample();
  double NonfootForceMax() const;
  void SetBodyParams(const PlantParams& p);
  void SetLatencySteps(int steps);
  void UpdatePd();

  mjModel* m_ = nullptr;
  mjModel* nominal_ = nullptr;  // the model as loaded (with dt): Randomize starts from it
  mjData* d_ = nullptr;
  mjData* scratch_ = nullptr;   // mj_setConst's workspace, so that d_ keeps its state
  PlantOptions options_;
  PlantParams params_;
  MotorCommand pd_cmd_;         // the held command with kp, kd x the scales
  std::array<double, kNumMotors> tau_lo_ = {};  // N m, ctrlrange x motor_strength
  std::array<double, kNumMotors> tau_hi_ = {};
  int64_t controls_refused_ = 0;
  ModelIndex index_;
  double dt_;
  int64_t step_ = 0;
  MotorCommand cmd_;
  bool has_cmd_ = false;
  int64_t cmd_step_ = 0;
  int64_t timeout_steps_;
  bool limp_ = true;
  int64_t commands_applied_ = 0;
  int64_t commands_dropped_ = 0;
  std::array<double, kNumMotors> tau_ = {};
  SupportTally support_;
  std::array<double, 3> pending_push_w_ = {};
  bool push_pending_ = false;
  bool band_on_ = false;
  std::array<double, 3> band_anchor_w_ = {};
  double band_length_m_ = 0.0;
  double robot_mass_kg_ = 0.0;
  Sample truth_;
  std::vector<Sample> history_;  // ring of latency_steps_ + 1 samples
  int latency_steps_ = 0;
  std::mt19937_64 rng_;
};

}  // namespace g1::sim
