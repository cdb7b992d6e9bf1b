#include "bundle.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <set>
#include <vector>

#include <nlohmann/json.hpp>

#include "g1_obs_terms.h"
#include "sha256.h"

namespace g1::common {
namespace {

using nlohmann::json;

constexpr const char* kJsonFile = "bundle.json";

[[noreturn]] void Fail(const std::string& field, const std::string& problem) {
  throw BundleError(std::string(kJsonFile) + ": " + field + ": " + problem);
}

std::string TypeName(const json& j) {
  if (j.is_null()) return "null";
  if (j.is_boolean()) return "a boolean";
  if (j.is_number_integer()) return "an integer";
  if (j.is_number()) return "a number";
  if (j.is_string()) return "a string";
  if (j.is_array()) return "an array of " + std::to_string(j.size());
  return "an object";
}

std::string Join(const std::string& path, const std::string& key) {
  return path.empty() ? key : path + "." + key;
}

// An object whose keys are exactly `keys`: the first missing key in `keys` order, else the
// first unknown key in sorted order, is an error (sdamp.export.bundle checks in the same order).
const json& Object(const json& j, const std::string& path, const std::vector<std::string>& keys) {
  if (!j.is_object()) Fail(path.empty() ? "(top level)" : path, "expected an object, got " + TypeName(j));
  for (const auto& key : keys) {
    if (!j.contains(key)) Fail(Join(path, key), "missing");
  }
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (std::find(keys.begin(), keys.end(), it.key()) == keys.end()) Fail(Join(path, it.key()), "unknown field");
  }
  return j;
}

double Number(const json& j, const std::string& field) {
  if (!j.is_number()) Fail(field, "expected a number, got " + TypeName(j));
  const double v = j.get<double>();
  if (!std::isfinite(v)) Fail(field, "not finite");
  return v;
}

double Positive(const json& j, const std::string& field) {
  const double v = Number(j, field);
  if (!(v > 0.0)) Fail(field, "expected > 0, got " + json(v).dump());
  return v;
}

long long Integer(const json& j, const std::string& field) {
  if (!j.is_number_integer()) Fail(field, "expected an integer, got " + TypeName(j));
  return j.get<long long>();
}

std::string String(const json& j, const std::string& field, bool allow_empty = false) {
  if (!j.is_string()) Fail(field, "expected a string, got " + TypeName(j));
  std::string s = j.get<std::string>();
  if (!allow_empty && s.empty()) Fail(field, "empty string");
  return s;
}

std::vector<double> Numbers(const json& j, const std::string& field, size_t n) {
  if (!j.is_array() || j.size() != n) {
    Fail(field, "expected " + std::to_string(n) + " numbers, got " +
                    (j.is_array() ? std::to_string(j.size()) : TypeName(j)));
  }
  std::vector<double> out(n);
  for (size_t i = 0; i < n; ++i) out[i] = Number(j[i], field + "[" + std::to_string(i) + "]");
  return out;
}

std::vector<float> Floats(const json& j, const std::string& field, size_t n) {
  const auto d = Numbers(j, field, n);
  std::vector<float> out(n);
  for (size_t i = 0; i < n; ++i) {
    out[i] = static_cast<float>(d[i]);
    if (!std::isfinite(out[i])) Fail(field + "[" + std::to_string(i) + "]", "out of float32 range");
  }
  return out;
}

enum class Sign { kAny, kNonNegative, kPositive };

JointArray Joints(const json& j, const std::string& field, Sign sign) {
  const auto v = Numbers(j, field, kNumJoints);
  JointArray out{};
  for (int i = 0; i < kNumJoints; ++i) {
    const std::string at = field + "[" + std::to_string(i) + "]";
    if (sign == Sign::kNonNegative && v[i] < 0.0) Fail(at, "expected >= 0, got " + json(v[i]).dump());
    if (sign == Sign::kPositive && !(v[i] > 0.0)) Fail(at, "expected > 0, got " + json(v[i]).dump());
    out[i] = v[i];
  }
  return out;
}

std::optional<double> OptionalPositive(const json& j, const std::string& field) {
  if (j.is_null()) return std::nullopt;
  return Positive(j, field);
}

Range ParseRange(const json& j, const std::string& field) {
  const auto v = Numbers(j, field, 2);
  if (v[0] > v[1]) Fail(field, "expected [lo, hi] with lo <= hi, got " + json(v).dump());
  return Range{v[0], v[1]};
}

CommandRanges ParseCommands(const json& j, const std::string& path) {
  Object(j, path, {"vx", "vy", "wz"});
  return CommandRanges{ParseRange(j["vx"], path + ".vx"), ParseRange(j["vy"], path + ".vy"),
                       ParseRange(j["wz"], path + ".wz")};
}

int MotorOf(const std::string& joint) {
  for (int m = 0; m < kNumMotors; ++m) {
    if (joint == kMotorJointNames[m]) return m;
  }
  return -1;
}

bool IsLowerHex(const std::string& s) {
  for (char c : s) {
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  }
  return true;
}

void ParseObservation(const json& j, Bundle::Observation& obs) {
  Object(j, "observation", {"history_layout", "terms", "dim"});
  const std::string layout = String(j["history_layout"], "observation.history_layout");
  if (layout == "frame_major") {
    obs.history_layout = HistoryLayout::kFrameMajor;
  } else if (layout == "term_major") {
    obs.history_layout = HistoryLayout::kTermMajor;
  } else {
    Fail("observation.history_layout", "expected \"frame_major\" or \"term_major\", got \"" + layout + "\"");
  }
  const json& terms = j["terms"];
  if (!terms.is_array() || terms.empty()) Fail("observation.terms", "expected a non-empty array, got " + TypeName(terms));
  std::set<std::string> seen;
  long long total = 0;
  for (size_t t = 0; t < terms.size(); ++t) {
    const std::string path = "observation.terms[" + std::to_string(t) + "]";
    // The gait clock term carries its period (docs/bundle.md); every other term has the five keys.
    const bool clock = terms[t].is_object() && terms[t].contains("name") && terms[t]["name"] == "gait_phase";
    // Optionally the pair period_fast_s, period_speeds_mps: the speed-dependent clock.
    const bool fast = clock && (terms[t].contains("period_fast_s") || terms[t].contains("period_speeds_mps"));
    std::vector<std::string> keys = {"name", "dim", "scale", "clip", "history_length"};
    if (clock) keys.push_back("period_s");
    if (fast) {
      keys.push_back("period_fast_s");
      keys.push_back("period_speeds_mps");
    }
    Object(terms[t], path, keys);
    ObsTerm term;
    term.name = String(terms[t]["name"], path + ".name");
    const int known = KnownObsTermDim(term.name);
    if (known < 0) Fail(path + ".name", "unknown observation term \"" + term.name + "\"");
    if (!seen.insert(term.name).second) Fail(path + ".name", "duplicate term \"" + term.name + "\"");
    const long long dim = Integer(terms[t]["dim"], path + ".dim");
    if (dim != known) {
      Fail(path + ".dim", "term \"" + term.name + "\" has dim " + std::to_string(known) + ", got " + std::to_string(dim));
    }
    term.dim = known;
    term.scale = Floats(terms[t]["scale"], path + ".scale", term.dim);
    if (terms[t]["clip"].is_null()) {
      term.clip = std::nullopt;
    } else {
      term.clip = static_cast<float>(Positive(terms[t]["clip"], path + ".clip"));
      if (!std::isfinite(*term.clip)) Fail(path + ".clip", "out of float32 range");
    }
    const long long h = Integer(terms[t]["history_length"], path + ".history_length");
    if (h < 1 || h > 1000) Fail(path + ".history_length", "expected 1..1000, got " + std::to_string(h));
    term.history_length = static_cast<int>(h);
    if (obs.history_layout == HistoryLayout::kFrameMajor && !obs.terms.empty() &&
        term.history_length != obs.terms.front().history_length) {
      Fail(path + ".history_length",
           "frame_major needs one history length for all terms: " + std::to_string(term.history_length) +
               " != " + std::to_string(obs.terms.front().history_length));
    }
    if (clock) term.period_s = Positive(terms[t]["period_s"], path + ".period_s");
    if (fast) {
      term.period_fast_s = Positive(terms[t]["period_fast_s"], path + ".period_fast_s");
      const auto lo_hi = Numbers(terms[t]["period_speeds_mps"], path + ".period_speeds_mps", 2);
      if (!(0.0 <= lo_hi[0] && lo_hi[0] < lo_hi[1])) {
        Fail(path + ".period_speeds_mps",
             "expected 0 <= low < high, got [" + json(lo_hi[0]).dump() + ", " + json(lo_hi[1]).dump() + "]");
      }
      term.period_speed_lo_mps = lo_hi[0];
      term.period_speed_hi_mps = lo_hi[1];
    }
    total += static_cast<long long>(term.dim) * term.history_length;
    obs.terms.push_back(std::move(term));
  }
  const long long dim = Integer(j["dim"], "observation.dim");
  if (dim != total) {
    Fail("observation.dim", "expected the sum of dim * history_length over terms = " + std::to_string(total) +
                                ", got " + std::to_string(dim));
  }
  obs.dim = static_cast<int>(total);
}

}  // namespace

int KnownObsTermDim(const std::string& name) {
  for (const KnownObsTerm& term : kKnownObsTerms) {
    if (name == term.name) return term.dim;
  }
  return -1;
}

namespace {

// Deepest nesting of arrays and objects in a JSON text (strings skipped); stops counting once
// past `limit`.
int MaxDepth(const std::string& text, int limit) {
  int depth = 0, deepest = 0;
  bool in_string = false, escaped = false;
  for (char c : text) {
    if (in_string) {
      if (escaped) {
        escaped = false;
      } else if (c == '\\') {
        escaped = true;
      } else if (c == '"') {
        in_string = false;
      }
      continue;
    }
    if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      deepest = std::max(deepest, ++depth);
      if (deepest > limit) return deepest;
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return deepest;
}

// The token that ends at (or contains) byte `end` of the text: the run of characters that are
// not JSON delimiters.
std::string TokenBefore(const std::string& text, size_t end) {
  auto delimiter = [](char c) { return c == ',' || c == '[' || c == ']' || c == '{' || c == '}' || c == ':' ||
                                       c == ' ' || c == '\n' || c == '\t' || c == '\r'; };
  size_t b = std::min(end, text.size());
  while (b > 0 && !delimiter(text[b - 1])) --b;
  size_t e = b;
  while (e < text.size() && !delimiter(text[e])) ++e;
  return text.substr(b, e - b);
}

// json::parse with the path of the value being parsed tracked, so that a NaN / Infinity token or
// a number beyond the double range is reported as that field ("joints.kp[3]: not finite").
json ParseJsonText(const std::string& text) {
  if (MaxDepth(text, kBundleJsonMaxDepth) > kBundleJsonMaxDepth) {
    Fail("(top level)", "arrays and objects nested deeper than " + std::to_string(kBundleJsonMaxDepth) + " levels");
  }
  struct Frame {
    bool array;
    size_t index;
    std::string key;
  };
  std::vector<Frame> stack;
  auto path = [&stack]() {
    std::string p;
    for (const Frame& f : stack) {
      if (f.array) {
        p += "[" + std::to_string(f.index) + "]";
      } else if (!f.key.empty()) {
        p += (p.empty() ? "" : ".") + f.key;
      }
    }
    return p.empty() ? std::string("(top level)") : p;
  };
  const json::parser_callback_t track = [&stack](int /*depth*/, json::parse_event_t event, json& parsed) {
    switch (event) {
      case json::parse_event_t::object_start: stack.push_back({false, 0, ""}); break;
      case json::parse_event_t::array_start: stack.push_back({true, 0, ""}); break;
      case json::parse_event_t::key:
        if (!stack.empty() && parsed.is_string()) stack.back().key = parsed.get<std::string>();
        break;
      case json::parse_event_t::object_end:
      case json::parse_event_t::array_end:
        if (!stack.empty()) stack.pop_back();
        if (!stack.empty() && stack.back().array) ++stack.back().index;
        break;
      case json::parse_event_t::value:
        if (!stack.empty() && stack.back().array) ++stack.back().index;
        break;
    }
    return true;
  };
  try {
    return json::parse(text, track);
  } catch (const json::out_of_range& e) {
    if (e.id == 406) {  // "number overflow parsing '1e999'"
      const std::string what = e.what();
      const size_t a = what.find('\''), b = what.rfind('\'');
      Fail(path(), "not finite (" + (a != std::string::npos && b > a ? what.substr(a + 1, b - a - 1) : "overflow") + ")");
    }
    throw BundleError(std::string(kJsonFile) + ": not valid JSON: " + e.what());
  } catch (const json::parse_error& e) {
    std::string token = TokenBefore(text, e.byte > 0 ? e.byte - 1 : 0);
    std::string lower;
    for (char c : token) lower += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (!lower.empty() && (lower[0] == '-' || lower[0] == '+')) lower = lower.substr(1);
    if (lower.rfind("nan", 0) == 0 || lower.rfind("inf", 0) == 0) Fail(path(), "not finite (" + token + ")");
    throw BundleError(std::string(kJsonFile) + ": not valid JSON: " + e.what());
  } catch (const json::exception& e) {
    throw BundleError(std::string(kJsonFile) + ": not valid JSON: " + e.what());
  }
}

Bundle ParseRoot(const json& root, const std::string& onnx_bytes, const std::string& dir);

}  // namespace

Bundle ParseBundle(const std::string& json_text, const std::string& onnx_bytes, const std::string& dir) {
  return ParseRoot(ParseJsonText(json_text), onnx_bytes, dir);
}

namespace {

Bundle ParseRoot(const json& root, const std::string& onnx_bytes, const std::string& dir) {
  Object(root, "", {"schema_version", "name", "robot", "joint_names", "motor_index", "timing", "joints",
                    "action_clip", "stand", "damping", "observation", "commands", "onnx", "selftest",
                    "provenance"});
  Bundle b;
  b.dir = dir;

  const long long version = Integer(root["schema_version"], "schema_version");
  if (version != kSchemaVersion) {
    Fail("schema_version", "expected " + std::to_string(kSchemaVersion) + ", got " + std::to_string(version));
  }
  b.schema_version = static_cast<int>(version);
  b.name = String(root["name"], "name");
  b.robot = String(root["robot"], "robot");
  if (b.robot != "g1_29dof") Fail("robot", "expected \"g1_29dof\", got \"" + b.robot + "\"");

  const json& names = root["joint_names"];
  if (!names.is_array() || names.size() != kNumJoints) {
    Fail("joint_names", "expected " + std::to_string(kNumJoints) + " strings, got " +
                            (names.is_array() ? std::to_string(names.size()) : TypeName(names)));
  }
  std::set<std::string> seen_names;
  for (int i = 0; i < kNumJoints; ++i) {
    const std::string at = "joint_names[" + std::to_string(i) + "]";
    b.joint_names[i] = String(names[i], at);
    if (MotorOf(b.joint_names[i]) < 0) Fail(at, "\"" + b.joint_names[i] + "\" is not a joint of the G1 motor table");
    if (!seen_names.insert(b.joint_names[i]).second) Fail(at, "duplicate joint \"" + b.joint_names[i] + "\"");
  }

  const json& motors = root["motor_index"];
  if (!motors.is_array() || motors.size() != kNumJoints) {
    Fail("motor_index", "expected " + std::to_string(kNumJoints) + " integers, got " +
                            (motors.is_array() ? std::to_string(motors.size()) : TypeName(motors)));
  }
  std::set<int> seen_motors;
  for (int i = 0; i < kNumJoints; ++i) {
    const std::string at = "motor_index[" + std::to_string(i) + "]";
    const long long m = Integer(motors[i], at);
    if (m < 0 || m >= kNumMotors) Fail(at, "expected 0.." + std::to_string(kNumMotors - 1) + ", got " + std::to_string(m));
    if (!seen_motors.insert(static_cast<int>(m)).second) Fail(at, "motor " + std::to_string(m) + " used twice (not a permutation)");
    if (b.joint_names[i] != kMotorJointNames[m]) {
      Fail(at, "motor " + std::to_string(m) + " drives \"" + kMotorJointNames[m] + "\", but joint_names[" +
                   std::to_string(i) + "] is \"" + b.joint_names[i] + "\"");
    }
    b.motor_index[i] = static_cast<int>(m);
  }

  const json& timing = Object(root["timing"], "timing", {"policy_dt_s", "sim_dt_s", "decimation"});
  b.timing.policy_dt_s = Positive(timing["policy_dt_s"], "timing.policy_dt_s");
  b.timing.sim_dt_s = Positive(timing["sim_dt_s"], "timing.sim_dt_s");
  const long long decimation = Integer(timing["decimation"], "timing.decimation");
  if (decimation < 1) Fail("timing.decimation", "expected >= 1, got " + std::to_string(decimation));
  b.timing.decimation = static_cast<int>(decimation);
  if (std::abs(b.timing.sim_dt_s * decimation - b.timing.policy_dt_s) > 1e-9 * b.timing.policy_dt_s + 1e-12) {
    Fail("timing.decimation", "policy_dt_s " + json(b.timing.policy_dt_s).dump() + " != sim_dt_s * decimation = " +
                                  json(b.timing.sim_dt_s * decimation).dump());
  }

  const json& joints = Object(root["joints"], "joints",
                              {"kp", "kd", "effort_limit", "default_pos", "action_scale", "action_offset",
                               "pos_lower", "pos_upper"});
  b.joints.kp = Joints(joints["kp"], "joints.kp", Sign::kNonNegative);
  b.joints.kd = Joints(joints["kd"], "joints.kd", Sign::kNonNegative);
  b.joints.effort_limit = Joints(joints["effort_limit"], "joints.effort_limit", Sign::kPositive);
  b.joints.default_pos = Joints(joints["default_pos"], "joints.default_pos", Sign::kAny);
  b.joints.action_scale = Joints(joints["action_scale"], "joints.action_scale", Sign::kAny);
  b.joints.action_offset = Joints(joints["action_offset"], "joints.action_offset", Sign::kAny);
  b.joints.pos_lower = Joints(joints["pos_lower"], "joints.pos_lower", Sign::kAny);
  b.joints.pos_upper = Joints(joints["pos_upper"], "joints.pos_upper", Sign::kAny);
  for (int i = 0; i < kNumJoints; ++i) {
    const std::string idx = "[" + std::to_string(i) + "]";
    const double peak = kMotorEffortLimit[b.motor_index[i]];
    if (b.joints.effort_limit[i] > peak) {
      Fail("joints.effort_limit" + idx, json(b.joints.effort_limit[i]).dump() + " N m exceeds the motor's peak " +
                                            json(peak).dump() + " N m (" + b.joint_names[i] + ")");
    }
    if (!(b.joints.pos_lower[i] < b.joints.pos_upper[i])) {
      Fail("joints.pos_upper" + idx, "expected > pos_lower " + json(b.joints.pos_lower[i]).dump() + ", got " +
                                         json(b.joints.pos_upper[i]).dump());
    }
    if (b.joints.default_pos[i] < b.joints.pos_lower[i] || b.joints.default_pos[i] > b.joints.pos_upper[i]) {
      Fail("joints.default_pos" + idx, json(b.joints.default_pos[i]).dump() + " outside [pos_lower, pos_upper] = [" +
                                           json(b.joints.pos_lower[i]).dump() + ", " +
                                           json(b.joints.pos_upper[i]).dump() + "]");
    }
  }

  b.action_clip = OptionalPositive(root["action_clip"], "action_clip");

  const json& stand = Object(root["stand"], "stand", {"kp", "kd", "duration_s"});
  b.stand.kp = Joints(stand["kp"], "stand.kp", Sign::kNonNegative);
  b.stand.kd = Joints(stand["kd"], "stand.kd", Sign::kNonNegative);
  b.stand.duration_s = Positive(stand["duration_s"], "stand.duration_s");

  const json& damping = Object(root["damping"], "damping", {"kd"});
  b.damping.kd = Joints(damping["kd"], "damping.kd", Sign::kNonNegative);

  ParseObservation(root["observation"], b.observation);

  const json& commands = Object(root["commands"], "commands", {"normal", "fast"});
  b.commands.normal = ParseCommands(commands["normal"], "commands.normal");
  b.commands.fast = ParseCommands(commands["fast"], "commands.fast");

  const json& onnx = Object(root["onnx"], "onnx",
                            {"file", "sha256", "input_name", "output_name", "input_dim", "output_dim"});
  b.onnx.file = String(onnx["file"], "onnx.file");
  if (b.onnx.file.front() == '/' || b.onnx.file.find("..") != std::string::npos) {
    Fail("onnx.file", "expected a file name inside the bundle directory, got \"" + b.onnx.file + "\"");
  }
  b.onnx.path = dir.empty() ? b.onnx.file : dir + "/" + b.onnx.file;
  b.onnx.sha256 = String(onnx["sha256"], "onnx.sha256");
  if (b.onnx.sha256.size() != 64 || !IsLowerHex(b.onnx.sha256)) {
    Fail("onnx.sha256", "expected 64 lowercase hex digits, got \"" + b.onnx.sha256 + "\"");
  }
  b.onnx.input_name = String(onnx["input_name"], "onnx.input_name");
  b.onnx.output_name = String(onnx["output_name"], "onnx.output_name");
  const long long in_dim = Integer(onnx["input_dim"], "onnx.input_dim");
  if (in_dim != b.observation.dim) {
    Fail("onnx.input_dim", "expected observation.dim = " + std::to_string(b.observation.dim) + ", got " +
                               std::to_string(in_dim));
  }
  b.onnx.input_dim = static_cast<int>(in_dim);
  const long long out_dim = Integer(onnx["output_dim"], "onnx.output_dim");
  if (out_dim != kNumJoints) {
    Fail("onnx.output_dim", "expected " + std::to_string(kNumJoints) + ", got " + std::to_string(out_dim));
  }
  b.onnx.output_dim = kNumJoints;

  const json& selftest = Object(root["selftest"], "selftest", {"obs", "actions"});
  b.selftest.obs = Floats(selftest["obs"], "selftest.obs", b.observation.dim);
  b.selftest.actions = Floats(selftest["actions"], "selftest.actions", kNumJoints);

  const json& prov = Object(root["provenance"], "provenance", {"git_commit", "created_utc", "versions", "source"});
  b.provenance.git_commit = String(prov["git_commit"], "provenance.git_commit");
  b.provenance.created_utc = String(prov["created_utc"], "provenance.created_utc");
  b.provenance.source = String(prov["source"], "provenance.source");
  const json& versions = prov["versions"];
  if (!versions.is_object()) Fail("provenance.versions", "expected an object, got " + TypeName(versions));
  for (auto it = versions.begin(); it != versions.end(); ++it) {
    b.provenance.versions[it.key()] = String(it.value(), "provenance.versions." + it.key());
  }

  const std::string digest = Sha256Hex(onnx_bytes);
  if (digest != b.onnx.sha256) {
    Fail("onnx.sha256", "does not match " + b.onnx.file + " (the file's sha256 is " + digest + ")");
  }
  return b;
}

}  // namespace

namespace {

const char* FileKind(mode_t mode) {
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  return "not a plain file";
}

std::string RealPath(const std::string& path) {
  char buf[PATH_MAX];
  if (::realpath(path.c_str(), buf) == nullptr) return std::string();
  return buf;
}

}  // namespace

std::string ReadBundleFile(const std::string& dir, const std::string& name, int64_t max_bytes) {
  const std::string path = dir.empty() ? name : dir + "/" + name;
  const std::string real_dir = RealPath(dir.empty() ? "." : dir);
  const std::string real = RealPath(path);
  if (real_dir.empty() || real.empty()) {
    throw BundleError(name + ": cannot read file " + path + " (" + std::strerror(errno) + ")");
  }
  const std::string inside = real_dir == "/" ? real_dir : real_dir + "/";
  if (real.compare(0, inside.size(), inside) != 0 || real.size() == inside.size()) {
    throw BundleError(name + ": resolves to " + real + ", outside the bundle directory " + real_dir);
  }
  // O_NONBLOCK: opening a FIFO must not wait for a writer; O_NOFOLLOW: the resolved path.
  const int fd = ::open(real.c_str(), O_RDONLY | O_NONBLOCK | O_NOFOLLOW | O_CLOEXEC);
  if (fd < 0) throw BundleError(name + ": cannot read file " + path + " (" + std::strerror(errno) + ")");
  struct FdCloser {
    int fd;
    ~FdCloser() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) throw BundleError(name + ": cannot read file " + path + " (" + std::strerror(errno) + ")");
  if (!S_ISREG(st.st_mode)) throw BundleError(name + ": not a regular file (" + FileKind(st.st_mode) + ")");
  auto too_big = [&](int64_t n) {
    return BundleError(name + ": " + std::to_string(n) + " bytes is more than the limit of " +
                       std::to_string(max_bytes) + " bytes");
  };
  if (st.st_size > max_bytes) throw too_big(st.st_size);
  std::string out(static_cast<size_t>(st.st_size), '\0');
  size_t got = 0;
  char extra;
  while (true) {
    // Reads at most the size fstat reported, then one byte more to see whether it grew.
    char* at = got < out.size() ? &out[got] : &extra;
    const size_t want = got < out.size() ? out.size() - got : 1;
    const ssize_t n = ::read(fd, at, want);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw BundleError(name + ": cannot read file " + path + " (" + std::strerror(errno) + ")");
    }
    if (n == 0) break;
    if (got >= out.size()) throw BundleError(name + ": changed while it was read (" + path + ")");
    got += static_cast<size_t>(n);
  }
  out.resize(got);
  return out;
}

Bundle LoadBundle(const std::string& dir) {
  const std::string text = ReadBundleFile(dir, kJsonFile, kBundleJsonMaxBytes);
  const json root = ParseJsonText(text);
  // The ONNX file name comes from the JSON; peek it without validating (ParseRoot does).
  std::string onnx_file = "policy.onnx";
  if (root.is_object() && root.contains("onnx") && root["onnx"].is_object() && root["onnx"].contains("file") &&
      root["onnx"]["file"].is_string()) {
    onnx_file = root["onnx"]["file"].get<std::string>();
  }
  std::string onnx_bytes;
  std::string read_error;
  if (onnx_file.empty() || onnx_file.front() == '/' || onnx_file.find("..") != std::string::npos) {
    read_error = onnx_file + ": cannot read file " + dir + "/" + onnx_file;
  } else {
    try {
      onnx_bytes = ReadBundleFile(dir, onnx_file, kBundleOnnxMaxBytes);
    } catch (const BundleError& e) {
      read_error = e.what();
    }
  }
  if (!read_error.empty()) {
    // Validate the JSON first so a bad field is reported as such, then the file's problem.
    try {
      ParseRoot(root, std::string(), dir);
    } catch (const BundleError& e) {
      if (std::string(e.what()).find("onnx.sha256: does not match") == std::string::npos) throw;
    }
    throw BundleError(read_error);
  }
  return ParseRoot(root, onnx_bytes, dir);
}

}  // namespace g1::common
