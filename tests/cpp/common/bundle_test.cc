#include "bundle.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "bundle_fixture.h"
#include "quat.h"
#include "sha256.h"

namespace g1::common {
namespace {

using nlohmann::json;

const std::string kOnnxBytes = "not parsed by the loader, only hashed";

std::string ErrorOf(const json& j, const std::string& onnx = kOnnxBytes) {
  const std::string dir = testing::MakeTempDir();
  testing::WriteBundleDir(dir, j, onnx);
  try {
    LoadBundle(dir);
  } catch (const BundleError& e) {
    return e.what();
  }
  return "";
}

TEST(Sha256, KnownDigests) {
  // FIPS 180-2 examples.
  EXPECT_EQ(Sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(Sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(Sha256Hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(Sha256Hex(std::string(1000000, 'a')),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST(Bundle, ValidBundleLoadsEveryField) {
  const std::string dir = testing::MakeTempDir();
  json j = testing::ValidBundleJson();
  j["motor_index"][0] = 1;
  j["motor_index"][1] = 0;
  std::swap(j["joint_names"][0], j["joint_names"][1]);
  j["action_clip"] = 5.0;
  j["observation"]["terms"][4]["clip"] = 10.0;
  j["observation"]["terms"][2]["scale"] = {2.0, 2.0, 0.25};
  testing::WriteBundleDir(dir, j, kOnnxBytes);
  const Bundle b = LoadBundle(dir);
  EXPECT_EQ(b.dir, dir);
  EXPECT_EQ(b.schema_version, 1);
  EXPECT_EQ(b.joint_names[0], "left_hip_roll_joint");
  EXPECT_EQ(b.motor_index[0], 1);
  EXPECT_EQ(b.motor_index[1], 0);
  EXPECT_EQ(b.motor_index[28], 28);
  EXPECT_EQ(b.timing.decimation, 4);
  EXPECT_DOUBLE_EQ(b.timing.policy_dt_s, 0.02);
  EXPECT_DOUBLE_EQ(b.joints.kp[3], 43.0);
  EXPECT_DOUBLE_EQ(b.joints.default_pos[28], 0.28);
  ASSERT_TRUE(b.action_clip.has_value());
  EXPECT_DOUBLE_EQ(*b.action_clip, 5.0);
  EXPECT_DOUBLE_EQ(b.stand.duration_s, 3.0);
  EXPECT_EQ(b.observation.history_layout, HistoryLayout::kFrameMajor);
  ASSERT_EQ(b.observation.terms.size(), 6u);
  EXPECT_EQ(b.observation.terms[3].name, "joint_pos_rel");
  EXPECT_EQ(b.observation.terms[3].dim, 29);
  EXPECT_FLOAT_EQ(b.observation.terms[2].scale[2], 0.25f);
  EXPECT_FALSE(b.observation.terms[0].clip.has_value());
  EXPECT_FLOAT_EQ(*b.observation.terms[4].clip, 10.0f);
  EXPECT_EQ(b.observation.dim, 384);
  EXPECT_DOUBLE_EQ(b.commands.fast.vx.hi, 3.0);
  EXPECT_DOUBLE_EQ(b.commands.normal.vy.lo, -0.3);
  EXPECT_EQ(b.onnx.path, dir + "/policy.onnx");
  EXPECT_EQ(b.onnx.sha256, Sha256Hex(kOnnxBytes));
  EXPECT_EQ(b.selftest.obs.size(), 384u);
  EXPECT_EQ(b.provenance.versions.at("torch"), "2.13.0");
}

TEST(Bundle, FloatsRoundTripExactly) {
  json j = testing::ValidBundleJson();
  j["joints"]["kp"][7] = 40.211915519999995;  // a value with 17 significant digits
  const std::string dir = testing::MakeTempDir();
  testing::WriteBundleDir(dir, j, kOnnxBytes);
  EXPECT_EQ(LoadBundle(dir).joints.kp[7], 40.211915519999995);
}

TEST(Bundle, TermMajorAllowsPerTermHistory) {
  json j = testing::ValidBundleJson();
  j["observation"]["history_layout"] = "term_major";
  j["observation"]["terms"][0]["history_length"] = 1;
  const int dim = 384 - 3 * 3;
  j["observation"]["dim"] = dim;
  j["onnx"]["input_dim"] = dim;
  j["selftest"]["obs"] = std::vector<double>(dim, 0.0);
  const std::string dir = testing::MakeTempDir();
  testing::WriteBundleDir(dir, j, kOnnxBytes);
  const Bundle b = LoadBundle(dir);
  EXPECT_EQ(b.observation.history_layout, HistoryLayout::kTermMajor);
  EXPECT_EQ(b.observation.dim, dim);
  EXPECT_EQ(b.observation.terms[0].history_length, 1);
}

struct FieldCase {
  const char* label;
  std::function<void(json&)> mutate;
  const char* expect;  // prefix of what()
};

std::vector<FieldCase> FieldCases() {
  auto set = [](const char* ptr, json v) { return [p = json::json_pointer(ptr), v](json& j) { j[p] = v; }; };
  auto erase_key = [](const char* parent, const char* key) {
    return [p = json::json_pointer(parent), k = std::string(key)](json& j) { j[p].erase(k); };
  };
  auto shorten = [](const char* ptr) { return [p = json::json_pointer(ptr)](json& j) { j[p].erase(j[p].size() - 1); }; };
  return {
      {"schema_version value", set("/schema_version", 2), "bundle.json: schema_version: expected 1, got 2"},
      {"schema_version type", set("/schema_version", "1"), "bundle.json: schema_version: expected an integer"},
      {"schema_version missing", erase_key("", "schema_version"), "bundle.json: schema_version: missing"},
      {"unknown top-level", set("/action_clp", 1.0), "bundle.json: action_clp: unknown field"},
      {"name empty", set("/name", ""), "bundle.json: name: empty string"},
      {"robot", set("/robot", "h1"), "bundle.json: robot: expected \"g1_29dof\""},
      {"joint_names size", shorten("/joint_names"), "bundle.json: joint_names: expected 29 strings, got 28"},
      {"joint_names unknown", set("/joint_names/3", "left_knee"), "bundle.json: joint_names[3]: \"left_knee\" is not a joint"},
      {"joint_names duplicate", set("/joint_names/1", "left_hip_pitch_joint"), "bundle.json: joint_names[1]: duplicate joint"},
      {"joint_names type", set("/joint_names/2", 5), "bundle.json: joint_names[2]: expected a string"},
      {"motor_index size", shorten("/motor_index"), "bundle.json: motor_index: expected 29 integers, got 28"},
      {"motor_index range", set("/motor_index/5", 29), "bundle.json: motor_index[5]: expected 0..28, got 29"},
      {"motor_index negative", set("/motor_index/5", -1), "bundle.json: motor_index[5]: expected 0..28, got -1"},
      {"motor_index duplicate", set("/motor_index/5", 4), "bundle.json: motor_index[5]: motor 4 used twice"},
      {"motor_index float", set("/motor_index/5", 5.0), "bundle.json: motor_index[5]: expected an integer"},
      {"motor_index vs names",
       [](json& j) {
         j["motor_index"][0] = 1;
         j["motor_index"][1] = 0;
       },
       "bundle.json: motor_index[0]: motor 1 drives \"left_hip_roll_joint\""},
      {"policy_dt_s", set("/timing/policy_dt_s", 0.0), "bundle.json: timing.policy_dt_s: expected > 0"},
      {"sim_dt_s type", set("/timing/sim_dt_s", nullptr), "bundle.json: timing.sim_dt_s: expected a number, got null"},
      {"decimation", set("/timing/decimation", 5), "bundle.json: timing.decimation: policy_dt_s"},
      {"decimation zero", set("/timing/decimation", 0), "bundle.json: timing.decimation: expected >= 1"},
      {"timing unknown", set("/timing/dt", 1.0), "bundle.json: timing.dt: unknown field"},
      {"kp size", shorten("/joints/kp"), "bundle.json: joints.kp: expected 29 numbers, got 28"},
      {"kp negative", set("/joints/kp/2", -1.0), "bundle.json: joints.kp[2]: expected >= 0"},
      {"kp string", set("/joints/kp/2", "40"), "bundle.json: joints.kp[2]: expected a number, got a string"},
      {"kd size", shorten("/joints/kd"), "bundle.json: joints.kd: expected 29 numbers, got 28"},
      {"kd not array", set("/joints/kd", 2.0), "bundle.json: joints.kd: expected 29 numbers, got a number"},
      {"effort_limit zero", set("/joints/effort_limit/0", 0.0), "bundle.json: joints.effort_limit[0]: expected > 0"},
      {"effort_limit above motor", set("/joints/effort_limit/0", 1000.0), "bundle.json: joints.effort_limit[0]: 1000.0 N m exceeds"},
      {"default_pos size", shorten("/joints/default_pos"), "bundle.json: joints.default_pos: expected 29 numbers, got 28"},
      {"default_pos outside", set("/joints/default_pos/4", 2.0), "bundle.json: joints.default_pos[4]: 2.0 outside"},
      {"action_scale size", shorten("/joints/action_scale"), "bundle.json: joints.action_scale: expected 29 numbers"},
      {"action_offset size", shorten("/joints/action_offset"), "bundle.json: joints.action_offset: expected 29 numbers"},
      {"pos_lower size", shorten("/joints/pos_lower"), "bundle.json: joints.pos_lower: expected 29 numbers"},
      {"pos_upper below lower", set("/joints/pos_upper/6", -1.0), "bundle.json: joints.pos_upper[6]: expected > pos_lower"},
      {"joints missing", erase_key("/joints", "kd"), "bundle.json: joints.kd: missing"},
      {"action_clip", set("/action_clip", -1.0), "bundle.json: action_clip: expected > 0"},
      {"action_clip type", set("/action_clip", "x"), "bundle.json: action_clip: expected a number"},
      {"stand.kp", shorten("/stand/kp"), "bundle.json: stand.kp: expected 29 numbers, got 28"},
      {"stand.kd", set("/stand/kd/0", -3.0), "bundle.json: stand.kd[0]: expected >= 0"},
      {"stand.duration_s", set("/stand/duration_s", 0.0), "bundle.json: stand.duration_s: expected > 0"},
      {"damping.kd", shorten("/damping/kd"), "bundle.json: damping.kd: expected 29 numbers, got 28"},
      {"damping not object", set("/damping", json::array()), "bundle.json: damping: expected an object"},
      {"history_layout", set("/observation/history_layout", "oldest_last"), "bundle.json: observation.history_layout: expected"},
      {"terms empty", set("/observation/terms", json::array()), "bundle.json: observation.terms: expected a non-empty array"},
      {"term name", set("/observation/terms/1/name", "gravity"), "bundle.json: observation.terms[1].name: unknown observation term"},
      {"term duplicate", set("/observation/terms/1/name", "base_ang_vel"), "bundle.json: observation.terms[1].name: duplicate term"},
      {"term dim", set("/observation/terms/3/dim", 28), "bundle.json: observation.terms[3].dim: term \"joint_pos_rel\" has dim 29, got 28"},
      {"term scale", shorten("/observation/terms/3/scale"), "bundle.json: observation.terms[3].scale: expected 29 numbers, got 28"},
      {"term clip", set("/observation/terms/0/clip", 0.0), "bundle.json: observation.terms[0].clip: expected > 0"},
      {"term history", set("/observation/terms/0/history_length", 0), "bundle.json: observation.terms[0].history_length: expected 1..1000"},
      {"frame_major one history", set("/observation/terms/2/history_length", 3),
       "bundle.json: observation.terms[2].history_length: frame_major needs one history length"},
      {"term unknown field", set("/observation/terms/0/noise", 0.1), "bundle.json: observation.terms[0].noise: unknown field"},
      {"observation.dim", set("/observation/dim", 383), "bundle.json: observation.dim: expected the sum"},
      {"commands range", set("/commands/normal/vx", {1.0, -0.5}), "bundle.json: commands.normal.vx: expected [lo, hi]"},
      {"commands size", set("/commands/fast/wz", {1.0}), "bundle.json: commands.fast.wz: expected 2 numbers, got 1"},
      {"commands missing", erase_key("/commands/fast", "vy"), "bundle.json: commands.fast.vy: missing"},
      {"onnx.file", set("/onnx/file", "../x.onnx"), "bundle.json: onnx.file: expected a file name inside"},
      {"onnx.sha256 format", set("/onnx/sha256", "ABC"), "bundle.json: onnx.sha256: expected 64 lowercase hex digits"},
      {"onnx.input_name", set("/onnx/input_name", ""), "bundle.json: onnx.input_name: empty string"},
      {"onnx.output_name", set("/onnx/output_name", 3), "bundle.json: onnx.output_name: expected a string"},
      {"onnx.input_dim", set("/onnx/input_dim", 96), "bundle.json: onnx.input_dim: expected observation.dim = 384, got 96"},
      {"onnx.output_dim", set("/onnx/output_dim", 12), "bundle.json: onnx.output_dim: expected 29, got 12"},
      {"selftest.obs", shorten("/selftest/obs"), "bundle.json: selftest.obs: expected 384 numbers, got 383"},
      {"selftest.actions", shorten("/selftest/actions"), "bundle.json: selftest.actions: expected 29 numbers, got 28"},
      {"selftest.obs float range", set("/selftest/obs/0", 1e300), "bundle.json: selftest.obs[0]: out of float32 range"},
      {"provenance missing", erase_key("/provenance", "git_commit"), "bundle.json: provenance.git_commit: missing"},
      {"provenance versions", set("/provenance/versions/torch", 2), "bundle.json: provenance.versions.torch: expected a string"},
  };
}

TEST(Bundle, EachWrongFieldIsNamed) {
  for (const FieldCase& c : FieldCases()) {
    json j = testing::ValidBundleJson();
    c.mutate(j);
    const std::string what = ErrorOf(j);
    EXPECT_EQ(what.rfind(c.expect, 0), 0u) << c.label << ": got \"" << what << "\", expected prefix \"" << c.expect << "\"";
  }
}

TEST(Bundle, ShaMismatchIsNamed) {
  json j = testing::ValidBundleJson();
  j["onnx"]["sha256"] = Sha256Hex("other bytes");
  const std::string what = ErrorOf(j);
  EXPECT_EQ(what.rfind("bundle.json: onnx.sha256: does not match policy.onnx", 0), 0u) << what;
}

TEST(Bundle, MissingFilesAreNamed) {
  const std::string empty = testing::MakeTempDir();
  try {
    LoadBundle(empty);
    FAIL() << "loaded an empty directory";
  } catch (const BundleError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("bundle.json: cannot read file " + empty + "/bundle.json", 0), 0u) << e.what();
  }
  const std::string dir = testing::MakeTempDir();
  testing::WriteBundleDir(dir, testing::ValidBundleJson(), kOnnxBytes);
  std::remove((dir + "/policy.onnx").c_str());
  try {
    LoadBundle(dir);
    FAIL() << "loaded without policy.onnx";
  } catch (const BundleError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("policy.onnx: cannot read file", 0), 0u) << e.what();
  }
}

TEST(Bundle, InvalidJsonIsNamed) {
  const std::string dir = testing::MakeTempDir();
  testing::WriteBundleDir(dir, testing::ValidBundleJson(), kOnnxBytes);
  const std::string text = testing::ValidBundleJson().dump();
  testing::WriteFile(dir + "/bundle.json", text.substr(0, text.size() / 2));
  try {
    LoadBundle(dir);
    FAIL() << "loaded a truncated bundle.json";
  } catch (const BundleError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("bundle.json: not valid JSON", 0), 0u) << e.what();
  }
}

// Bounded random-mutation fuzz of the JSON text and of the tree: every outcome is a Bundle or a
// BundleError naming a file; nothing else escapes (no crash, no other exception type).
TEST(BundleFuzz, RandomMutationsGiveOnlyCleanErrors) {
  const std::string onnx = kOnnxBytes;
  const std::string sha = Sha256Hex(onnx);
  json base = testing::ValidBundleJson();
  base["onnx"]["sha256"] = sha;
  const std::string text = base.dump();
  std::mt19937 rng(12345);
  int errors = 0, loaded = 0;
  const json junk[] = {nullptr, true, -1, 0, 29, 1e300, -0.0, "", "x", json::array(), json::object(), json::array({1, 2})};
  for (int it = 0; it < 3000; ++it) {
    std::string mutated;
    if (it % 2 == 0) {
      mutated = text;
      const int edits = 1 + static_cast<int>(rng() % 8);
      for (int e = 0; e < edits; ++e) {
        const size_t pos = rng() % mutated.size();
        switch (rng() % 4) {
          case 0: mutated[pos] = static_cast<char>(rng() % 256); break;
          case 1: mutated.erase(pos, 1 + rng() % 16); break;
          case 2: mutated.insert(pos, 1, "{}[],:\"0-e.9"[rng() % 12]); break;
          default: mutated.resize(pos); break;
        }
        if (mutated.empty()) break;
      }
    } else {
      json j = base;
      // Replace a random node of the tree with junk.
      json* node = &j;
      const int depth = 1 + static_cast<int>(rng() % 4);
      for (int d = 0; d < depth && (node->is_object() || node->is_array()) && !node->empty(); ++d) {
        const size_t k = rng() % node->size();
        if (node->is_object()) {
          auto itr = node->begin();
          std::advance(itr, k);
          node = &itr.value();
        } else {
          node = &(*node)[k];
        }
      }
      *node = junk[rng() % (sizeof(junk) / sizeof(junk[0]))];
      mutated = j.dump();
    }
    try {
      ParseBundle(mutated, onnx, "/fuzz");
      ++loaded;
    } catch (const BundleError& e) {
      const std::string what = e.what();
      EXPECT_EQ(what.rfind("bundle.json: ", 0), 0u) << what;
      ++errors;
    }
  }
  EXPECT_GT(errors, 2500);
  EXPECT_EQ(errors + loaded, 3000);
}

TEST(Quat, ProjectedGravityOfKnownRotations) {
  float g[3];
  const float identity[4] = {1, 0, 0, 0};
  ProjectedGravity(identity, g);
  EXPECT_FLOAT_EQ(g[0], 0.0f);
  EXPECT_FLOAT_EQ(g[1], 0.0f);
  EXPECT_FLOAT_EQ(g[2], -1.0f);
  // Pitched forward by 90 deg about body y (nose down): body x points down, gravity along +x.
  const float s = std::sqrt(0.5f);
  const float pitch[4] = {s, 0, s, 0};
  ProjectedGravity(pitch, g);
  EXPECT_NEAR(g[0], 1.0f, 1e-6f);
  EXPECT_NEAR(g[1], 0.0f, 1e-6f);
  EXPECT_NEAR(g[2], 0.0f, 1e-6f);
  // Rolled by +90 deg about x: body y points up, gravity along -y.
  const float roll[4] = {s, s, 0, 0};
  ProjectedGravity(roll, g);
  EXPECT_NEAR(g[0], 0.0f, 1e-6f);
  EXPECT_NEAR(g[1], -1.0f, 1e-6f);
  EXPECT_NEAR(g[2], 0.0f, 1e-6f);
  // Yaw does not change gravity; a non-unit quaternion is normalized.
  const float yaw_scaled[4] = {2.0f * std::cos(0.4f), 0, 0, 2.0f * std::sin(0.4f)};
  ProjectedGravity(yaw_scaled, g);
  EXPECT_NEAR(g[2], -1.0f, 1e-6f);
}

TEST(Quat, RotateInverseUndoesRotation) {
  // q = 90 deg about z maps body x to world y; so world y expressed in body is body x.
  const float s = std::sqrt(0.5f);
  const float q[4] = {s, 0, 0, s};
  const float v_w[3] = {0, 1, 0};
  float v_b[3];
  RotateInverse(q, v_w, v_b);
  EXPECT_NEAR(v_b[0], 1.0f, 1e-6f);
  EXPECT_NEAR(v_b[1], 0.0f, 1e-6f);
  EXPECT_NEAR(v_b[2], 0.0f, 1e-6f);
  float zero[4] = {0, 0, 0, 0};
  EXPECT_EQ(NormalizeQuat(zero), 0.0f);
  EXPECT_TRUE(std::isnan(zero[0]));
  const float broken[4] = {0, 0, 0, 0};
  ProjectedGravity(broken, v_b);
  EXPECT_TRUE(std::isnan(v_b[0]) && std::isnan(v_b[1]) && std::isnan(v_b[2]));
}

}  // namespace
}  // namespace g1::common

namespace g1::common {
namespace {

// Loads dir and returns the error ("" if it loaded).
std::string LoadError(const std::string& dir) {
  try {
    LoadBundle(dir);
  } catch (const BundleError& e) {
    return e.what();
  }
  return "";
}

std::string WithText(const std::string& text) {
  const std::string dir = testing::MakeTempDir();
  testing::WriteFile(dir + "/bundle.json", text);
  testing::WriteFile(dir + "/policy.onnx", kOnnxBytes);
  return LoadError(dir);
}

TEST(BundleFiles, OnnxFifoIsRefusedWithoutBlocking) {
  const std::string dir = testing::MakeTempDir();
  testing::WriteBundleDir(dir, testing::ValidBundleJson(), kOnnxBytes);
  std::remove((dir + "/policy.onnx").c_str());
  ASSERT_EQ(mkfifo((dir + "/policy.onnx").c_str(), 0600), 0);
  EXPECT_EQ(LoadError(dir), "policy.onnx: not a regular file (a FIFO)");
}

TEST(BundleFiles, SymlinksMustStayInsideTheBundleDirectory) {
  const std::string dir = testing::MakeTempDir();
  testing::WriteBundleDir(dir, testing::ValidBundleJson(), kOnnxBytes);
  std::rename((dir + "/policy.onnx").c_str(), (dir + "/real.onnx").c_str());
  ASSERT_EQ(symlink("real.onnx", (dir + "/policy.onnx").c_str()), 0);
  EXPECT_EQ(LoadError(dir), "");  // a link inside the directory is fine
  std::remove((dir + "/policy.onnx").c_str());
  ASSERT_EQ(symlink("/dev/zero", (dir + "/policy.onnx").c_str()), 0);
  EXPECT_EQ(LoadError(dir).rfind("policy.onnx: resolves to /dev/zero, outside the bundle directory ", 0), 0u)
      << LoadError(dir);
  const std::string other = testing::MakeTempDir();
  testing::WriteFile(other + "/policy.onnx", kOnnxBytes);
  std::remove((dir + "/policy.onnx").c_str());
  ASSERT_EQ(symlink((other + "/policy.onnx").c_str(), (dir + "/policy.onnx").c_str()), 0);
  EXPECT_NE(LoadError(dir).find("outside the bundle directory"), std::string::npos) << LoadError(dir);
}

TEST(BundleFiles, OversizeJsonIsRefusedBeforeParsing) {
  const std::string dir = testing::MakeTempDir();
  testing::WriteBundleDir(dir, testing::ValidBundleJson(), kOnnxBytes);
  ASSERT_EQ(truncate((dir + "/bundle.json").c_str(), kBundleJsonMaxBytes + 1), 0);
  EXPECT_EQ(LoadError(dir), "bundle.json: " + std::to_string(kBundleJsonMaxBytes + 1) +
                                " bytes is more than the limit of " + std::to_string(kBundleJsonMaxBytes) +
                                " bytes");
}

TEST(BundleFiles, NonFiniteNumbersAreNamedByField) {
  const std::string text = testing::ValidBundleJson().dump();
  // joints.kp[3] of the fixture: replace the 4th number of the kp array.
  auto with_kp3 = [&](const std::string& token) {
    json j = testing::ValidBundleJson();
    j["joints"]["kp"][3] = 12345.5;
    std::string t = j.dump();
    const size_t at = t.find("12345.5");
    return t.replace(at, 7, token);
  };
  EXPECT_EQ(WithText(with_kp3("NaN")), "bundle.json: joints.kp[3]: not finite (NaN)");
  EXPECT_EQ(WithText(with_kp3("1e999")), "bundle.json: joints.kp[3]: not finite (1e999)");
  EXPECT_EQ(WithText(with_kp3("-Infinity")), "bundle.json: joints.kp[3]: not finite (-Infinity)");
  EXPECT_EQ(WithText(text.substr(0, text.size() / 2)).rfind("bundle.json: not valid JSON: ", 0), 0u);
}

TEST(BundleFiles, DeepNestingIsRefusedWithoutRecursion) {
  json j = testing::ValidBundleJson();
  std::string t = j.dump();
  t.insert(t.size() - 1, ", \"deep\": " + std::string(100000, '[') + std::string(100000, ']'));
  EXPECT_EQ(WithText(t), "bundle.json: (top level): arrays and objects nested deeper than " +
                             std::to_string(kBundleJsonMaxDepth) + " levels");
}

}  // namespace
}  // namespace g1::common
