// Test helpers: a valid bundle.json (as nlohmann::json) and writing a bundle directory.
// The joint names come from the generated motor table; the numbers are arbitrary valid values.
#pragma once

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "bundle.h"
#include "sha256.h"

namespace g1::testing {

inline nlohmann::json JointArrayJson(double base, double step) {
  nlohmann::json a = nlohmann::json::array();
  for (int i = 0; i < common::kNumJoints; ++i) a.push_back(base + step * i);
  return a;
}

// The paper's 6 terms x `history` frames, frame-major, unit scales, no clip.
inline nlohmann::json ValidBundleJson(int history = 4) {
  using nlohmann::json;
  json j;
  j["schema_version"] = 1;
  j["name"] = "test";
  j["robot"] = "g1_29dof";
  json names = json::array(), motors = json::array();
  for (int i = 0; i < common::kNumJoints; ++i) {
    names.push_back(common::kMotorJointNames[i]);
    motors.push_back(i);
  }
  j["joint_names"] = names;
  j["motor_index"] = motors;
  j["timing"] = {{"policy_dt_s", 0.02}, {"sim_dt_s", 0.005}, {"decimation", 4}};
  j["joints"] = {{"kp", JointArrayJson(40.0, 1.0)},       {"kd", JointArrayJson(2.0, 0.1)},
                 {"effort_limit", JointArrayJson(5.0, 0.0)}, {"default_pos", JointArrayJson(0.0, 0.01)},
                 {"action_scale", JointArrayJson(0.25, 0.0)}, {"action_offset", JointArrayJson(0.0, 0.01)},
                 {"pos_lower", JointArrayJson(-1.0, 0.0)},   {"pos_upper", JointArrayJson(1.0, 0.0)}};
  j["action_clip"] = nullptr;
  j["stand"] = {{"kp", JointArrayJson(100.0, 0.0)}, {"kd", JointArrayJson(3.0, 0.0)}, {"duration_s", 3.0}};
  j["damping"] = {{"kd", JointArrayJson(2.0, 0.0)}};
  const std::pair<const char*, int> terms[] = {{"base_ang_vel", 3},   {"projected_gravity", 3}, {"velocity_commands", 3},
                                               {"joint_pos_rel", 29}, {"joint_vel", 29},        {"last_action", 29}};
  json jt = json::array();
  int dim = 0;
  for (const auto& [name, d] : terms) {
    jt.push_back({{"name", name}, {"dim", d}, {"scale", std::vector<double>(d, 1.0)}, {"clip", nullptr},
                  {"history_length", history}});
    dim += d * history;
  }
  j["observation"] = {{"history_layout", "frame_major"}, {"terms", jt}, {"dim", dim}};
  const json range = {{"vx", {-0.5, 1.0}}, {"vy", {-0.3, 0.3}}, {"wz", {-1.0, 1.0}}};
  j["commands"] = {{"normal", range}, {"fast", {{"vx", {-1.5, 3.0}}, {"vy", {-0.5, 0.5}}, {"wz", {-1.0, 1.0}}}}};
  j["onnx"] = {{"file", "policy.onnx"}, {"sha256", std::string(64, '0')}, {"input_name", "obs"},
               {"output_name", "actions"}, {"input_dim", dim}, {"output_dim", 29}};
  j["selftest"] = {{"obs", std::vector<double>(dim, 0.0)}, {"actions", std::vector<double>(29, 0.0)}};
  j["provenance"] = {{"git_commit", "abc"}, {"created_utc", "2026-01-01T00:00:00Z"},
                     {"versions", {{"torch", "2.13.0"}}}, {"source", "test"}};
  return j;
}

// A fresh empty directory under $TMPDIR, removed when the test binary exits.
inline std::string MakeTempDir() {
  struct Cleaner {
    std::vector<std::string> dirs;
    ~Cleaner() {
      std::error_code ec;
      for (const auto& d : dirs) std::filesystem::remove_all(d, ec);
    }
  };
  static Cleaner cleaner;
  const char* base = std::getenv("TMPDIR");
  std::string templ = std::string(base != nullptr ? base : "/tmp") + "/g1_bundle_test_XXXXXX";
  if (mkdtemp(templ.data()) == nullptr) std::abort();
  cleaner.dirs.push_back(templ);
  return templ;
}

inline void WriteFile(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f << bytes;
}

// Writes dir/bundle.json and dir/policy.onnx; onnx.sha256 is set to the sha256 of onnx_bytes
// when it is still ValidBundleJson()'s placeholder (64 zeros), else kept as given.
inline void WriteBundleDir(const std::string& dir, nlohmann::json j, const std::string& onnx_bytes) {
  if (j["onnx"]["sha256"] == std::string(64, '0')) j["onnx"]["sha256"] = common::Sha256Hex(onnx_bytes);
  WriteFile(dir + "/bundle.json", j.dump(1));
  WriteFile(dir + "/policy.onnx", onnx_bytes);
}

}  // namespace g1::testing
