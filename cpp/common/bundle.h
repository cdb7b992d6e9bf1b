// Policy bundle (docs/bundle.md, schema version 1): typed structs and the one loader.
//
// LoadBundle() parses <dir>/bundle.json once, validates every field and the ONNX file's
// sha256, and returns plain structs; nothing is looked up by name after start-up. Every
// failure throws BundleError whose what() names the file and the field, e.g.
//   "bundle.json: joints.kp: expected 29 numbers, got 28".
// The ONNX graph itself (operators, I/O dims) and the selftest pair are checked when a
// g1::policy::PolicyRunner is built from the Bundle; it throws the same BundleError, so a
// binary catches one type and exits with status 2.
//
// Units: SI (rad, rad/s, N m, s). Every per-joint array is in joint_names order (the
// policy's action order); motor_index[i] is the motor (LCM array slot) of action entry i.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "g1_deploy_defaults.h"
#include "g1_motor_table.h"

namespace g1::common {

inline constexpr int kSchemaVersion = 1;
inline constexpr int kNumJoints = kNumMotors;

// Bad bundle: what() is "<file>: <field>: <problem>".
class BundleError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

using JointArray = std::array<double, kNumJoints>;

enum class HistoryLayout {
  kFrameMajor,  // [frame_0 | frame_1 | ... ], oldest first; every term has the same history
  kTermMajor,   // [term_0 h_0..h_{H0-1} | term_1 h_0.. | ...], each term oldest first
};

// One observation term: value = clip(scale .* raw, -clip, clip) (clip optional).
struct ObsTerm {
  std::string name;          // registry key, see KnownObsTermDim()
  int dim = 0;               // values per frame
  std::vector<float> scale;  // [dim]
  std::optional<float> clip; // symmetric clip after scaling; nullopt = none
  int history_length = 1;    // frames kept, >= 1
  double period_s = 0.0;     // "gait_phase" only: the gait clock's period, s (> 0)
  // "gait_phase" only, optional (period_fast_s 0 = none): the period from a command speed
  // |v_cmd,xy| of period_speed_hi_mps on, linear from period_s at period_speed_lo_mps.
  double period_fast_s = 0.0;
  double period_speed_lo_mps = 0.0;
  double period_speed_hi_mps = 0.0;
};

// Returns the per-frame dim of a known term name (kKnownObsTerms of the generated
// g1_obs_terms.h, the schema's TERM_DIMS), or -1.
int KnownObsTermDim(const std::string& name);

struct Range {
  double lo = 0.0;
  double hi = 0.0;
};

struct CommandRanges {
  Range vx;  // m/s, body frame
  Range vy;  // m/s, body frame
  Range wz;  // rad/s
};

struct Bundle {
  std::string dir;  // the directory it was loaded from

  int schema_version = 0;
  std::string name;
  std::string robot;  // "g1_29dof"

  std::array<std::string, kNumJoints> joint_names;
  std::array<int, kNumJoints> motor_index{};  // a permutation of 0..28

  struct Timing {
    double policy_dt_s = 0.0;
    double sim_dt_s = 0.0;
    int decimation = 0;  // policy_dt_s / sim_dt_s
  } timing;

  struct Joints {
    JointArray kp{};            // N m / rad
    JointArray kd{};            // N m s / rad
    JointArray effort_limit{};  // N m
    JointArray default_pos{};   // rad
    JointArray action_scale{};  // rad per unit action
    JointArray action_offset{}; // rad; q_des = action_offset + action_scale * action
    JointArray pos_lower{};     // rad
    JointArray pos_upper{};     // rad
  } joints;

  std::optional<double> action_clip;  // symmetric clip of the raw action before scaling

  struct Stand {
    JointArray kp{};
    JointArray kd{};
    double duration_s = 0.0;
  } stand;

  struct Damping {
    JointArray kd{};  // kp = 0 in PASSIVE and DAMP
  } damping;

  struct Observation {
    HistoryLayout history_layout = HistoryLayout::kFrameMajor;
    std::vector<ObsTerm> terms;  // in frame order
    int dim = 0;                 // sum of dim * history_length
  } observation;

  struct Commands {
    CommandRanges normal;
    CommandRanges fast;
  } commands;

  struct Onnx {
    std::string file;         // relative to dir, "policy.onnx"
    std::string path;         // dir + "/" + file
    std::string sha256;       // lowercase hex, verified against the file by LoadBundle
    std::string input_name;   // "obs"
    std::string output_name;  // "actions"
    int input_dim = 0;        // == observation.dim
    int output_dim = 0;       // == kNumJoints
  } onnx;

  struct Selftest {
    std::vector<float> obs;      // [observation.dim]
    std::vector<float> actions;  // [kNumJoints], from Python onnxruntime
  } selftest;

  struct Provenance {
    std::string git_commit;
    std::string created_utc;
    std::string source;
    std::map<std::string, std::string> versions;
  } provenance;
};

// Loads and validates <dir>/bundle.json and the sha256 of <dir>/<onnx.file>.
// Throws BundleError naming the file and the field.
Bundle LoadBundle(const std::string& dir);

// The bytes of <dir>/<name>, read the way both loaders read a bundle's files: the path with its
// symlinks resolved must lie inside the resolved bundle directory, be a regular file (never a
// FIFO or a device: nothing blocks or streams) and hold at most max_bytes
// (kBundleJsonMaxBytes, kBundleOnnxMaxBytes of the generated g1_deploy_defaults.h). Throws
// BundleError "<name>: <problem>" (a missing file: "<name>: cannot read file <dir>/<name>").
std::string ReadBundleFile(const std::string& dir, const std::string& name, int64_t max_bytes);

// Same validation on an in-memory bundle.json text; onnx_bytes is the ONNX file's content
// (its sha256 is checked). dir is only recorded (Bundle::dir, Bundle::onnx.path). The text is
// parsed strictly: arrays and objects nested deeper than kBundleJsonMaxDepth, and a NaN,
// Infinity or a number beyond the double range (1e999), are refused naming the field
// ("bundle.json: joints.kp[3]: not finite").
Bundle ParseBundle(const std::string& json_text, const std::string& onnx_bytes,
                   const std::string& dir);

}  // namespace g1::common
