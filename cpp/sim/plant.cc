#include "plant.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <utility>

namespace g1::sim {
namespace {

// Height added above the floor after the prone, supine, side and pose resets' placement, m.
constexpr double kFloorClearanceM = 0.02;

std::string Name(const mjModel* m, mjtObj type, int id) {
  const char* n = mj_id2name(m, type, id);
  return n ? std::string(n) : std::string("#") + std::to_string(id);
}

// Quaternion product a * b, w x y z.
std::array<double, 4> QuatMul(const std::array<double, 4>& a, const std::array<double, 4>& b) {
  return {a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
          a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
          a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
          a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]};
}

std::array<double, 4> AxisAngle(double x, double y, double z, double angle) {
  const double s = std::sin(0.5 * angle);
  return {std::cos(0.5 * angle), x * s, y * s, z * s};
}

int SensorAdr(const mjModel* m, const std::string& name, int type, int dim, int site,
              const char* what, std::vector<std::string>* errors) {
  const int id = mj_name2id(m, mjOBJ_SENSOR, name.c_str());
  if (id < 0) {
    errors->push_back("missing sensor '" + name + "' (" + what + ")");
    return -1;
  }
  if (m->sensor_type[id] != type || m->sensor_dim[id] != dim) {
    errors->push_back("sensor '" + name + "' is not a " + what);
    return -1;
  }
  if (site >= 0 && (m->sensor_objtype[id] != mjOBJ_SITE || m->sensor_objid[id] != site)) {
    errors->push_back("sensor '" + name + "' is not on site '" + Name(m, mjOBJ_SITE, site) + "'");
    return -1;
  }
  return m->sensor_adr[id];
}

std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.17g", v);
  return buf;
}

// One check of a control's field: ok, else "field: why (got value)".
struct FieldCheck {
  std::string field;
  bool ok;
  const char* why;
  double value;
};

// The first failed check as "field: why, got value"; empty when all pass.
std::string FirstFailure(const std::vector<FieldCheck>& checks) {
  for (const FieldCheck& c : checks) {
    if (!c.ok) return c.field + ": " + c.why + ", got " + Num(c.value);
  }
  return "";
}

bool Positive(double x) { return std::isfinite(x) && x > 0.0; }
bool NonNegative(double x) { return std::isfinite(x) && x >= 0.0; }

std::string CheckParams(const mjModel* nominal, int base_body, const PlantParams& p) {
  const int nb = static_cast<int>(p.body_mass_scale.size());
  if (nb != 0 && nb != nominal->nbody) {
    return "num_bodies: must be 0 (every mass scale 1) or the model's " +
           std::to_string(nominal->nbody) + " bodies (world included), got " + std::to_string(nb);
  }
  std::vector<FieldCheck> checks = {
      {"friction", NonNegative(p.friction), "must be 0 (the model's own) or a finite number > 0", p.friction},
  };
  for (int b = 1; b < nb; ++b) {
    checks.push_back({"body_mass_scale[" + std::to_string(b) + "] (" + Name(nominal, mjOBJ_BODY, b) + ")",
                      Positive(p.body_mass_scale[b]), "must be a finite number > 0", p.body_mass_scale[b]});
  }
  const double base_scale = nb ? p.body_mass_scale[base_body] : 1.0;
  const double base_mass = nominal->body_mass[base_body] * base_scale + p.base_mass_add_kg;
  checks.push_back({"base_mass_add_kg", std::isfinite(p.base_mass_add_kg), "must be finite", p.base_mass_add_kg});
  checks.push_back({"base_mass_add_kg", !std::isfinite(base_mass) || base_mass > 0.0,
                    "leaves the pelvis a mass <= 0 kg", p.base_mass_add_kg});
  for (int k = 0; k < 3; ++k) {
    checks.push_back({"base_com_offset_m[" + std::to_string(k) + "]", std::isfinite(p.base_com_offset_m[k]),
                      "must be finite", p.base_com_offset_m[k]});
  }
  checks.insert(checks.end(), {
      {"kp_scale", Positive(p.kp_scale), "must be a finite number > 0", p.kp_scale},
      {"kd_scale", Positive(p.kd_scale), "must be a finite number > 0", p.kd_scale},
      {"motor_strength", Positive(p.motor_strength), "must be a finite number > 0", p.motor_strength},
      {"noise_q", NonNegative(p.noise.q), "must be a finite std >= 0", p.noise.q},
      {"noise_dq", NonNegative(p.noise.dq), "must be a finite std >= 0", p.noise.dq},
      {"noise_gyro", NonNegative(p.noise.gyro), "must be a finite std >= 0", p.noise.gyro},
      {"noise_acc", NonNegative(p.noise.acc), "must be a finite std >= 0", p.noise.acc},
      {"latency_s", NonNegative(p.latency_s) && p.latency_s <= kMaxLatencyS,
       "must be a number of seconds in [0, 1]", p.latency_s},
  });
  return FirstFailure(checks);
}

std::string CheckPose(const Pose& pose) {
  std::vector<FieldCheck> checks;
  for (int k = 0; k < 3; ++k) {
    checks.push_back({"pose_base_pos_w[" + std::to_string(k) + "]", std::isfinite(pose.base_pos_w[k]),
                      "must be finite", pose.base_pos_w[k]});
  }
  double norm2 = 0.0;
  for (int k = 0; k < 4; ++k) {
    checks.push_back({"pose_base_quat_wxyz[" + std::to_string(k) + "]", std::isfinite(pose.base_quat_wxyz[k]),
                      "must be finite", pose.base_quat_wxyz[k]});
    norm2 += pose.base_quat_wxyz[k] * pose.base_quat_wxyz[k];
  }
  checks.push_back({"pose_base_quat_wxyz", !std::isfinite(norm2) || norm2 >= 0.25,
                    "norm must be >= 0.5 (the plant normalizes it)", std::sqrt(norm2)});
  for (int i = 0; i < kNumMotors; ++i) {
    checks.push_back({"pose_joint_pos[" + std::to_string(i) + "]", std::isfinite(pose.joint_pos[i]),
                      "must be finite", pose.joint_pos[i]});
  }
  return FirstFailure(checks);
}

bool NominalBody(const PlantParams& p) {
  if (p.friction != 0.0 || p.base_mass_add_kg != 0.0) return false;
  for (double x : p.base_com_offset_m) {
    if (x != 0.0) return false;
  }
  for (size_t b = 1; b < p.body_mass_scale.size(); ++b) {
    if (p.body_mass_scale[b] != 1.0) return false;
  }
  return true;
}

}  // namespace

ModelIndex ResolveModel(const mjModel* m, const std::vector<std::string>& motor_joint_names,
                        const ModelNames& names) {
  std::vector<std::string> errors;
  ModelIndex ix;

  ix.base_body = mj_name2id(m, mjOBJ_BODY, names.base_body.c_str());
  if (ix.base_body < 0) errors.push_back("missing body '" + names.base_body + "'");
  const int base_joint = mj_name2id(m, mjOBJ_JOINT, names.base_joint.c_str());
  if (base_joint < 0) {
    errors.push_back("missing joint '" + names.base_joint + "' (free joint of the base)");
  } else if (m->jnt_type[base_joint] != mjJNT_FREE) {
    errors.push_back("joint '" + names.base_joint + "' is not a free joint");
  } else if (ix.base_body >= 0 && m->jnt_bodyid[base_joint] != ix.base_body) {
    errors.push_back("joint '" + names.base_joint + "' is not on body '" + names.base_body + "'");
  } else {
    ix.base_qpos = m->jnt_qposadr[base_joint];
    ix.base_dof = m->jnt_dofadr[base_joint];
  }

  std::vector<std::string> joints = motor_joint_names;
  if (joints.empty()) {
    if (m->nu != kNumMotors) {
      errors.push_back("model has " + std::to_string(m->nu) + " actuators, the plant drives " +
                       std::to_string(kNumMotors) + " motors (one per LCM joint slot)");
    }
    for (int a = 0; a < std::min<int>(m->nu, kNumMotors); ++a) joints.push_back(Name(m, mjOBJ_ACTUATOR, a));
  } else if (static_cast<int>(joints.size()) != kNumMotors) {
    errors.push_back("motor table has " + std::to_string(joints.size()) + " joints, expected " +
                     std::to_string(kNumMotors));
  }
  for (int i = 0; i < static_cast<int>(joints.size()) && i < kNumMotors; ++i) {
    const std::string& jn = joints[i];
    ix.motor_names[i] = jn;
    const int j = mj_name2id(m, mjOBJ_JOINT, jn.c_str());
    const int a = mj_name2id(m, mjOBJ_ACTUATOR, jn.c_str());
    if (j < 0) {
      errors.push_back("missing joint '" + jn + "' (motor " + std::to_string(i) + ")");
      continue;
    }
    if (m->jnt_type[j] != mjJNT_HINGE) {
      errors.push_back("joint '" + jn + "' is not a hinge");
      continue;
    }
    if (a < 0) {
      errors.push_back("missing actuator '" + jn + "' (motor " + std::to_string(i) + ")");
      continue;
    }
    if (m->actuator_trntype[a] != mjTRN_JOINT || m->actuator_trnid[2 * a] != j) {
      errors.push_back("actuator '" + jn + "' does not drive joint '" + jn + "'");
      continue;
    }
    const mjtNum* gain = m->actuator_gainprm + a * mjNGAIN;
    const mjtNum* bias = m->actuator_biasprm + a * mjNBIAS;
    if (m->actuator_gaintype[a] != mjGAIN_FIXED || m->actuator_biastype[a] != mjBIAS_NONE ||
        gain[0] != 1.0 || bias[0] != 0.0 || bias[1] != 0.0 || bias[2] != 0.0 ||
        m->actuator_gear[6 * a] != 1.0 || m->actuator_dyntype[a] != mjDYN_NONE) {
      errors.push_back("actuator '" + jn + "' is not a direct torque motor (gain 1, gear 1, no bias)");
      continue;
    }
    if (!m->actuator_ctrllimited[a] || !(m->actuator_ctrlrange[2 * a] < m->actuator_ctrlrange[2 * a + 1])) {
      errors.push_back("actuator '" + jn + "' has no ctrlrange (the effort limit)");
      continue;
    }
    ix.joint[i] = j;
    ix.actuator[i] = a;
    ix.qpos[i] = m->jnt_qposadr[j];
    ix.dof[i] = m->jnt_dofadr[j];
    ix.tau_min[i] = m->actuator_ctrlrange[2 * a];
    ix.tau_max[i] = m->actuator_ctrlrange[2 * a + 1];
  }

  const int site = mj_name2id(m, mjOBJ_SITE, names.imu_site.c_str());
  if (site < 0) errors.push_back("missing site '" + names.imu_site + "' (IMU)");
  ix.imu_quat_adr = SensorAdr(m, names.imu_quat, mjSENS_FRAMEQUAT, 4, site, "framequat", &errors);
  ix.imu_gyro_adr = SensorAdr(m, names.imu_gyro, mjSENS_GYRO, 3, site, "gyro", &errors);
  ix.imu_acc_adr = SensorAdr(m, names.imu_acc, mjSENS_ACCELEROMETER, 3, site, "accelerometer", &errors);
  for (int f = 0; f < 2; ++f) {
    ix.foot_touch_adr[f] = SensorAdr(m, names.foot_touch[f], mjSENS_TOUCH, 1, -1, "touch sensor", &errors);
  }
  ix.stand_key = mj_name2id(m, mjOBJ_KEY, names.stand_key.c_str());
  if (ix.stand_key < 0) errors.push_back("missing keyframe '" + names.stand_key + "'");
  for (int f = 0; f < 2; ++f) {
    ix.foot_body[f] = mj_name2id(m, mjOBJ_BODY, names.foot_bodies[f].c_str());
    if (ix.foot_body[f] < 0) {
      errors.push_back("missing body '" + names.foot_bodies[f] + "' (foot link)");
    } else if (ix.base_body >= 0 && m->body_rootid[ix.foot_body[f]] != m->body_rootid[ix.base_body]) {
      errors.push_back("body '" + names.foot_bodies[f] + "' (foot link) is not on the robot of '" +
                       names.base_body + "'");
    }
  }
  if (ix.base_body >= 0) {
    ix.geom_kind.assign(m->ngeom, GeomKind::kOther);
    for (int g = 0; g < m->ngeom; ++g) {
      const int b = m->geom_bodyid[g];
      if (b == 0) {
        ix.geom_kind[g] = GeomKind::kFloor;
      } else if (m->body_rootid[b] == m->body_rootid[ix.base_body] && b != ix.foot_body[0] &&
                 b != ix.foot_body[1]) {
        ix.geom_kind[g] = GeomKind::kRobotNonFoot;
      }
    }
  }

  if (!errors.empty()) {
    std::ostringstream msg;
    for (size_t k = 0; k < errors.size(); ++k) msg << (k ? "; " : "") << errors[k];
    throw ModelError(msg.str());
  }
  return ix;
}

std::unique_ptr<Plant> Plant::Load(const std::string& mjcf_path, const PlantOptions& options,
                                   const std::vector<std::string>& motor_joint_names) {
  if (!(options.dt_s > 0.0) || !std::isfinite(options.dt_s)) {
    throw std::invalid_argument("dt must be a positive number of seconds");
  }
  if (!(options.command_timeout_s > 0.0) || !std::isfinite(options.command_timeout_s)) {
    throw std::invalid_argument("command timeout must be a positive number of seconds");
  }
  if (!(options.latency_s >= 0.0) || !(options.latency_s <= kMaxLatencyS)) {
    throw std::invalid_argument("latency must be a number of seconds in [0, 1]");
  }
  for (double s : {options.noise.q, options.noise.dq, options.noise.gyro, options.noise.acc}) {
    if (!(s >= 0.0) || !std::isfinite(s)) throw std::invalid_argument("noise std must be >= 0");
  }
  char err[1024] = "";
  mjModel* m = mj_loadXML(mjcf_path.c_str(), nullptr, err, sizeof(err));
  if (!m) throw ModelError("cannot load MJCF '" + mjcf_path + "': " + err);
  if (m->opt.integrator == mjINT_RK4) {
    mj_deleteModel(m);
    throw ModelError("MJCF '" + mjcf_path + "': integrator RK4 is not supported (mj_step1/2 split)");
  }
  ModelIndex ix;
  try {
    ix = ResolveModel(m, motor_joint_names, options.names);
  } catch (const ModelError& e) {
    mj_deleteModel(m);
    throw ModelError("MJCF '" + mjcf_path + "': " + e.what());
  }
  return std::unique_ptr<Plant>(new Plant(m, options, std::move(ix)));
}

Plant::Plant(mjModel* m, const PlantOptions& options, ModelIndex index)
    : m_(m), options_(options), index_(std::move(index)), dt_(options.dt_s), rng_(options.seed) {
  m_->opt.timestep = dt_;
  nominal_ = mj_copyModel(nullptr, m_);
  d_ = mj_makeData(m_);
  scratch_ = mj_makeData(m_);
  params_.noise = options_.noise;
  params_.latency_s = options_.latency_s;
  params_.seed = options_.seed;
  tau_lo_ = index_.tau_min;
  tau_hi_ = index_.tau_max;
  timeout_steps_ = static_cast<int64_t>(std::floor(options_.command_timeout_s / dt_ + 1e-9));
  latency_steps_ = static_cast<int>(std::llround(options_.latency_s / dt_));
  history_.resize(latency_steps_ + 1);
  robot_mass_kg_ = m_->body_subtreemass[index_.base_body];
  ResetStand();  // fills the history with the first sample
}

Plant::~Plant() {
  mj_deleteData(scratch_);
  mj_deleteData(d_);
  mj_deleteModel(nominal_);
  mj_deleteModel(m_);
}

bool Plant::SetCommand(const MotorCommand& cmd) {
  if (!IsFinite(cmd)) {
    ++commands_dropped_;
    has_cmd_ = false;
    limp_ = true;
    return false;
  }
  cmd_ = cmd;
  UpdatePd();
  has_cmd_ = true;
  cmd_step_ = step_;
  ++commands_applied_;
  return true;
}

void Plant::UpdatePd() {
  pd_cmd_ = cmd_;
  for (int i = 0; i < kNumMotors; ++i) {
    pd_cmd_.kp[i] = cmd_.kp[i] * params_.kp_scale;
    pd_cmd_.kd[i] = cmd_.kd[i] * params_.kd_scale;
  }
}

void Plant::Step() {
  // Invariant: mjData holds the current state with mj_step1 (or mj_forward) done on it, and
  // truth_ is its sample, so the PD below sees exactly the state that was last published.
  limp_ = !has_cmd_ || (step_ - cmd_step_) > timeout_steps_;
  if (limp_) {
    tau_.fill(0.0);
  } else {
    ComputeMotorTorque(pd_cmd_, truth_.q.data(), truth_.dq.data(), tau_lo_.data(), tau_hi_.data(),
                       tau_.data());
  }
  for (int i = 0; i < kNumMotors; ++i) d_->ctrl[index_.actuator[i]] = tau_[i];

  mjtNum* f = d_->xfrc_applied + 6 * index_.base_body;
  for (int k = 0; k < 6; ++k) f[k] = 0.0;
  if (band_on_) {
    // Harness point r_w = R r_b from the pelvis origin; its velocity v + w_w x r_w.
    const mjtNum* xmat = d_->xmat + 9 * index_.base_body;
    const double h = options_.band.attach_height_m;
    const double r_w[3] = {xmat[2] * h, xmat[5] * h, xmat[8] * h};
    const double* w_b = truth_.base_ang_vel_b.data();
    double w_w[3];
    for (int k = 0; k < 3; ++k) w_w[k] = xmat[3 * k] * w_b[0] + xmat[3 * k + 1] * w_b[1] + xmat[3 * k + 2] * w_b[2];
    const double v_w[3] = {truth_.base_lin_vel_w[0] + w_w[1] * r_w[2] - w_w[2] * r_w[1],
                           truth_.base_lin_vel_w[1] + w_w[2] * r_w[0] - w_w[0] * r_w[2],
                           truth_.base_lin_vel_w[2] + w_w[0] * r_w[1] - w_w[1] * r_w[0]};
    double p_w[3], dvec[3], dist = 0.0;
    for (int k = 0; k < 3; ++k) {
      p_w[k] = d_->xpos[3 * index_.base_body + k] + r_w[k];
      dvec[k] = band_anchor_w_[k] - p_w[k];
      dist += dvec[k] * dvec[k];
    }
    dist = std::sqrt(dist);
    if (dist > band_length_m_ && dist > 1e-9) {
      double v_along = 0.0;
      for (int k = 0; k < 3; ++k) v_along += v_w[k] * dvec[k] / dist;
      const double tension = std::max(
          0.0, options_.band.stiffness * (dist - band_length_m_) - options_.band.damping * v_along);
      double force[3], arm[3];
      for (int k = 0; k < 3; ++k) {
        force[k] = tension * dvec[k] / dist;
        arm[k] = p_w[k] - d_->xipos[3 * index_.base_body + k];
        f[k] += force[k];
      }
      f[3] += arm[1] * force[2] - arm[2] * force[1];
      f[4] += arm[2] * force[0] - arm[0] * force[2];
      f[5] += arm[0] * force[1] - arm[1] * force[0];
    }
  }
  if (push_pending_) {
    for (int k = 0; k < 3; ++k) f[k] += pending_push_w_[k] / dt_;
    push_pending_ = false;
  }

  mj_step2(m_, d_);  // actuation, contacts, acceleration-stage sensors of this state; integrate
  // The contacts and constraint forces of the substep that just ended (mj_step1 replaces them).
  support_.nonfoot_force_max_n = std::max(support_.nonfoot_force_max_n, NonfootForceMax());
  ++step_;
  d_->time = sim_time_s();
  mj_step1(m_, d_);  // kinematics and position/velocity sensors of the new state
  RecordSample();
  const bool left = truth_.foot_force_n[0] > 0.0, right = truth_.foot_force_n[1] > 0.0;
  ++support_.steps;
  support_.left += left;
  support_.right += right;
  support_.both += left && right;
}

double Plant::NonfootForceMax() const {
  double out = 0.0;
  mjtNum f[6];
  for (int c = 0; c < d_->ncon; ++c) {
    const mjContact& con = d_->contact[c];
    const GeomKind a = index_.geom_kind[con.geom1], b = index_.geom_kind[con.geom2];
    if (!((a == GeomKind::kFloor && b == GeomKind::kRobotNonFoot) ||
          (a == GeomKind::kRobotNonFoot && b == GeomKind::kFloor))) {
      continue;
    }
    mj_contactForce(m_, d_, c, f);  // contact frame: f[0] is the normal force
    out = std::max(out, static_cast<double>(f[0]));
  }
  return out;
}

SupportTally Plant::TakeSupport() {
  const SupportTally t = support_;
  support_ = SupportTally{};
  return t;
}

void Plant::RecordSample() {
  Sample& s = truth_;
  s.step = step_;
  s.time_s = sim_time_s();
  for (int i = 0; i < kNumMotors; ++i) {
    s.q[i] = d_->qpos[index_.qpos[i]];
    s.dq[i] = d_->qvel[index_.dof[i]];
  }
  s.tau = tau_;
  for (int k = 0; k < 3; ++k) {
    s.base_pos_w[k] = d_->qpos[index_.base_qpos + k];
    s.base_lin_vel_w[k] = d_->qvel[index_.base_dof + k];
    s.base_ang_vel_b[k] = d_->qvel[index_.base_dof + 3 + k];
    s.imu_gyro_b[k] = d_->sensordata[index_.imu_gyro_adr + k];
    s.imu_acc_b[k] = d_->sensordata[index_.imu_acc_adr + k];
  }
  for (int k = 0; k < 4; ++k) {
    s.base_quat_wxyz[k] = d_->qpos[index_.base_qpos + 3 + k];
    s.imu_quat_wxyz[k] = d_->sensordata[index_.imu_quat_adr + k];
  }
  for (int k = 0; k < 2; ++k) s.foot_force_n[k] = d_->sensordata[index_.foot_touch_adr[k]];
  history_[static_cast<size_t>(s.step) % history_.size()] = s;
}

void Plant::Advance(int substeps) {
  for (int k = 0; k < substeps; ++k) Step();
}

Sample Plant::Measure() {
  Sample s = truth_;
  if (latency_steps_ > 0) {
    // The slot holds the sample of step `want`, or the oldest one kept when fewer were taken
    // (at the start, after a reset, right after a latency increase).
    const int64_t want = std::max<int64_t>(0, truth_.step - latency_steps_);
    s = history_[static_cast<size_t>(want) % history_.size()];
  }
  std::normal_distribution<double> n01(0.0, 1.0);
  auto add = [&](double std_dev, double* x, int count) {
    if (std_dev <= 0.0) return;
    for (int k = 0; k < count; ++k) x[k] += std_dev * n01(rng_);
  };
  add(params_.noise.q, s.q.data(), kNumMotors);
  add(params_.noise.dq, s.dq.data(), kNumMotors);
  add(params_.noise.gyro, s.imu_gyro_b.data(), 3);
  add(params_.noise.acc, s.imu_acc_b.data(), 3);
  return s;
}

void Plant::AfterReset() {
  d_->time = sim_time_s();
  mj_forward(m_, d_);
  RecordSample();
  std::fill(history_.begin(), history_.end(), truth_);  // the sensors never show the pre-reset state
  support_ = SupportTally{};
}

void Plant::ResetStand() {
  mj_resetDataKeyframe(m_, d_, index_.stand_key);
  AfterReset();
}

void Plant::SetBasePoseDefaultJoints(const std::array<double, 4>& quat_wxyz) {
  mj_resetDataKeyframe(m_, d_, index_.stand_key);
  for (int k = 0; k < 4; ++k) d_->qpos[index_.base_qpos + 3 + k] = quat_wxyz[k];
  d_->qpos[index_.base_qpos + 2] = 0.0;
}

void Plant::PlaceOnFloor(double clearance_m, bool keep_if_clear) {
  bool raised = false;
  for (int iter = 0; iter < 50; ++iter) {
    mj_forward(m_, d_);
    double depth = 0.0;
    for (int c = 0; c < d_->ncon; ++c) {
      const mjContact& con = d_->contact[c];
      if (m_->geom_bodyid[con.geom1] != 0 && m_->geom_bodyid[con.geom2] != 0) continue;
      depth = std::max(depth, -con.dist);
    }
    if (depth <= 1e-6) break;
    d_->qpos[index_.base_qpos + 2] += depth;
    raised = true;
  }
  if (raised || !keep_if_clear) d_->qpos[index_.base_qpos + 2] += clearance_m;
}

void Plant::ResetProne() {
  SetBasePoseDefaultJoints(AxisAngle(0, 1, 0, 0.5 * M_PI));
  PlaceOnFloor(kFloorClearanceM);
  AfterReset();
}

void Plant::ResetSupine() {
  SetBasePoseDefaultJoints(AxisAngle(0, 1, 0, -0.5 * M_PI));
  PlaceOnFloor(kFloorClearanceM);
  AfterReset();
}

void Plant::ResetSide(uint64_t seed) {
  SetBasePoseDefaultJoints(AxisAngle(1, 0, 0, (seed % 2 == 0 ? 0.5 : -0.5) * M_PI));
  PlaceOnFloor(kFloorClearanceM);
  AfterReset();
}

void Plant::ResetFallen(uint64_t seed) {
  std::mt19937_64 gen(seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const double yaw = (2.0 * u01(gen) - 1.0) * M_PI;
  const double axis = 2.0 * M_PI * u01(gen);
  const double tilt = M_PI / 3.0 + u01(gen) * (M_PI - M_PI / 3.0);
  SetBasePoseDefaultJoints(
      QuatMul(AxisAngle(std::cos(axis), std::sin(axis), 0.0, tilt), AxisAngle(0, 0, 1, yaw)));
  for (int i = 0; i < kNumMotors; ++i) {
    const int j = index_.joint[i];
    const double q0 = d_->qpos[index_.qpos[i]];
    double lo = q0 - 0.5, hi = q0 + 0.5;
    if (m_->jnt_limited[j]) {
      lo = m_->jnt_range[2 * j];
      hi = m_->jnt_range[2 * j + 1];
    }
    const double target = lo + u01(gen) * (hi - lo);
    d_->qpos[index_.qpos[i]] = std::clamp(q0 + 0.5 * (target - q0), lo, hi);
  }
  PlaceOnFloor(0.05);
  AfterReset();
}

bool Plant::ResetPose(const Pose& pose, std::string* error) {
  const std::string why = CheckPose(pose);
  if (!why.empty()) {
    ++controls_refused_;
    if (error) *error = why;
    return false;
  }
  mj_resetDataKeyframe(m_, d_, index_.stand_key);
  mju_zero(d_->qvel, m_->nv);
  double norm = 0.0;
  for (double x : pose.base_quat_wxyz) norm += x * x;
  norm = std::sqrt(norm);
  for (int k = 0; k < 3; ++k) d_->qpos[index_.base_qpos + k] = pose.base_pos_w[k];
  for (int k = 0; k < 4; ++k) d_->qpos[index_.base_qpos + 3 + k] = pose.base_quat_wxyz[k] / norm;
  for (int i = 0; i < kNumMotors; ++i) {
    const int j = index_.joint[i];
    double q = pose.joint_pos[i];
    if (m_->jnt_limited[j]) q = std::clamp(q, m_->jnt_range[2 * j], m_->jnt_range[2 * j + 1]);
    d_->qpos[index_.qpos[i]] = q;
  }
  PlaceOnFloor(kFloorClearanceM, /*keep_if_clear=*/true);
  AfterReset();
  return true;
}

bool Plant::Randomize(const PlantParams& params, std::string* error) {
  const std::string why = CheckParams(nominal_, index_.base_body, params);
  if (!why.empty()) {
    ++controls_refused_;
    if (error) *error = why;
    return false;
  }
  params_ = params;
  SetBodyParams(params_);
  UpdatePd();
  SetLatencySteps(static_cast<int>(std::llround(params_.latency_s / dt_)));
  rng_.seed(params_.seed);
  return true;
}

void Plant::SetBodyParams(const PlantParams& p) {
  mj_copyModel(m_, nominal_);  // the loaded model (dt included), bit for bit
  for (int i = 0; i < kNumMotors; ++i) {
    const int a = index_.actuator[i];
    tau_lo_[i] = index_.tau_min[i] * p.motor_strength;
    tau_hi_[i] = index_.tau_max[i] * p.motor_strength;
    m_->actuator_ctrlrange[2 * a] = tau_lo_[i];  // MuJoCo clamps ctrl to it as well
    m_->actuator_ctrlrange[2 * a + 1] = tau_hi_[i];
  }
  if (!NominalBody(p)) {
    // As sdamp.envs.sim.set_body_params, operation for operation.
    if (p.friction > 0.0) {
      for (int g = 0; g < m_->ngeom; ++g) m_->geom_friction[3 * g] = p.friction;
    }
    const int base = index_.base_body;
    for (int b = 1; b < m_->nbody && !p.body_mass_scale.empty(); ++b) {
      const double s = p.body_mass_scale[b];
      m_->body_mass[b] = nominal_->body_mass[b] * s;
      for (int k = 0; k < 3; ++k) m_->body_inertia[3 * b + k] = nominal_->body_inertia[3 * b + k] * s;
    }
    const double s_base = p.body_mass_scale.empty() ? 1.0 : p.body_mass_scale[base];
    const double base_scale =
        (nominal_->body_mass[base] * s_base + p.base_mass_add_kg) / std::max(m_->body_mass[base], 1e-9);
    m_->body_mass[base] *= base_scale;
    for (int k = 0; k < 3; ++k) {
      m_->body_inertia[3 * base + k] *= base_scale;
      m_->body_ipos[3 * base + k] = nominal_->body_ipos[3 * base + k] + p.base_com_offset_m[k];
    }
    mj_setConst(m_, scratch_);
  }
  robot_mass_kg_ = m_->body_subtreemass[index_.base_body];
  mj_step1(m_, d_);  // the current state's kinematics, inertia and contacts under the new model
}

void Plant::SetLatencySteps(int steps) {
  if (steps == latency_steps_) return;
  // Keep what the ring holds: slot t mod (steps + 1) gets the sample of step t, or the oldest
  // kept one for steps the old ring no longer holds.
  const int64_t oldest = std::max<int64_t>(0, step_ - latency_steps_);
  const int64_t n = steps + 1;
  std::vector<Sample> ring(static_cast<size_t>(n));
  for (int64_t t = step_ - steps; t <= step_; ++t) {
    const int64_t src = std::max(t, oldest);
    ring[static_cast<size_t>(((t % n) + n) % n)] = history_[static_cast<size_t>(src) % history_.size()];
  }
  history_ = std::move(ring);
  latency_steps_ = steps;
}

void Plant::Push(const std::array<double, 3>& impulse_w) {
  for (int k = 0; k < 3; ++k) pending_push_w_[k] = (push_pending_ ? pending_push_w_[k] : 0.0) + impulse_w[k];
  push_pending_ = true;
}

void Plant::BandOn() {
  const double stand_z = m_->key_qpos[index_.stand_key * m_->nq + index_.base_qpos + 2];
  const double hang_z = stand_z + options_.band.hang_clearance_m + options_.band.attach_height_m;
  const double g = std::sqrt(m_->opt.gravity[0] * m_->opt.gravity[0] +
                             m_->opt.gravity[1] * m_->opt.gravity[1] +
                             m_->opt.gravity[2] * m_->opt.gravity[2]);
  band_anchor_w_ = {truth_.base_pos_w[0], truth_.base_pos_w[1], hang_z + options_.band.rope_length_m};
  band_length_m_ = std::max(0.0, options_.band.rope_length_m - robot_mass_kg_ * g / options_.band.stiffness);
  band_on_ = true;
}

void Plant::BandLower(double dz_m) {
  if (band_on_ && dz_m > 0.0) band_length_m_ += dz_m;
}

void Plant::BandOff() { band_on_ = false; }

}  // namespace g1::sim
