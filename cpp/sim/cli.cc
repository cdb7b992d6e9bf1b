#include "cli.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>

#include "sim_keys.h"

namespace g1::sim {
namespace {

bool ParseDouble(const std::string& s, double* out) {
  if (s.empty()) return false;
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(s.c_str(), &end);
  if (errno != 0 || end != s.c_str() + s.size() || !std::isfinite(v)) return false;
  *out = v;
  return true;
}

// A default for the help text: shortest form, 6 significant digits (0.002, 500).
std::string Number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%g", v);
  return buf;
}

bool ParseU64(const std::string& s, uint64_t* out) {
  if (s.empty() || s[0] == '-') return false;
  char* end = nullptr;
  errno = 0;
  const unsigned long long v = std::strtoull(s.c_str(), &end, 10);
  if (errno != 0 || end != s.c_str() + s.size()) return false;
  *out = v;
  return true;
}

}  // namespace

const char* ScenarioName(Scenario s) {
  switch (s) {
    case Scenario::kStand: return "stand";
    case Scenario::kProne: return "prone";
    case Scenario::kSupine: return "supine";
    case Scenario::kSide: return "side";
    case Scenario::kFallen: return "fallen";
    case Scenario::kBand: return "band";
  }
  return "?";
}

std::string HelpText() {
  const SimArgs d;
  return R"(g1_sim: MuJoCo plant of the Unitree G1 29-DoF on LCM (stands in for the robot).

usage: g1_sim [--model FILE] [--dt S] [--lockstep | --realtime | --freerun] [--lcm-url URL]
              [--scenario NAME] [--seed S] [--duration S] [--headless | --viewer] [--help] [options]

  --model FILE         MJCF scene (default assets/g1/scene.xml)
  --dt S               physics substep, s (default )" + Number(d.plant.dt_s) + R"(; replaces the MJCF timestep)
  --realtime           pace to the wall clock, publish low_state at --state-rate (default mode)
  --lockstep           publish one low_state per control period; advance one period when the
                       low_cmd answering it arrives (cmd.seq == that low_state's seq; others are
                       ignored): deterministic
  --freerun            wait for a first low_cmd, then advance as fast as possible, one low_state
                       per control period, applying the latest command (benchmark of the plant)
  --control-period S   lockstep/freerun: simulated time per low_state, s (default )" + Number(d.control_period_s) + R"()
  --state-rate HZ      realtime: low_state and sim_truth rate, Hz (default )" + Number(d.state_rate_hz) + R"()
  --resend S           lockstep: re-publish the last low_state after S wall seconds without a
                       command (default )" + Number(d.resend_s) + R"()
  --lcm-url URL        LCM provider URL (default: LCM's default)
  --scenario NAME      start as: stand (default), prone, supine, side (on the right flank for
                       an even --seed, the left for an odd one), fallen (random, --seed), band
                       (standing pose hanging from the elastic band)
  --seed S             seed of the fallen pose, flank of side, seed of sensor noise (default 0)
  --duration S         stop after S simulated seconds (default 0: run until stopped)
  --command-timeout S  a command older than S simulated seconds makes the motors limp ()" +
         Number(d.plant.command_timeout_s) + R"()
  --latency S          measurement latency of low_state, s, whole substeps, at most )" +
         Number(kMaxLatencyS) + R"( (default 0)
  --noise-q STD        Gaussian noise on q, rad (default 0); also --noise-dq (rad/s),
                       --noise-gyro (rad/s), --noise-acc (m/s^2)
  --push-impulse NS    keyboard push magnitude, N s (default )" + Number(d.push_impulse_ns) + R"()
  --no-keyboard        do not read the terminal
  --headless           no viewer (the default unless a display is there and stdin is a terminal)
  --viewer             a viewer window (GLFW, MuJoCo's renderer), or exit 2 saying why not; by
                       default there is one when DISPLAY is set and stdin is a terminal
  --width PX, --height PX  viewer window size (default )" + std::to_string(d.width) + "x" +
         std::to_string(d.height) + R"()
  --screenshot FILE    viewer: write the last frame as a PPM image at exit
  --list-motors        print the motor order (motor index, joint name, effort range) and exit
  --help               this text

LCM: subscribes G1_LOW_CMD (low_cmd_t), G1_SIM_CONTROL (sim_control_t); publishes
G1_LOW_STATE (low_state_t) and G1_SIM_TRUTH (sim_truth_t, same seq). See docs/sim.md.
sim_control_t actions: RESET_STAND, RESET_PRONE, RESET_SUPINE, RESET_FALLEN (seed), RESET_SIDE
  (seed), PUSH (push_impulse_w, N s), BAND_ON, BAND_LOWER (band_lower_m > 0), BAND_OFF;
  RESET_POSE: pose_base_pos_w (m, world), pose_base_quat_wxyz (body to world, normalized; norm
    >= 0.5), pose_joint_pos (rad, motor order, clamped into the joint ranges); zero velocity,
    raised off the floor if it penetrates (+2 cm), else left where it is;
  RANDOMIZE (until the next one; resets keep it; nominal values = the model as loaded):
    friction (every geom's sliding friction; 0 = the model's own, else > 0), num_bodies (0 or
    the model's body count) + body_mass_scale (> 0: mass and inertia; the world's ignored),
    base_mass_add_kg and base_com_offset_m (pelvis, body frame, m), kp_scale, kd_scale,
    motor_strength (> 0: PD gains and effort limits x these), noise_q/dq/gyro/acc (std >= 0,
    replace --noise-*), latency_s (replaces --latency), seed (the noise generator's).
  A bad field refuses the whole control (nothing changes): counted in
  sim_truth_t.controls_dropped and named on stderr.
The viewer's overlay: g1_fsm's state, fast mode, faults and command (from G1_FSM_STATUS, when
g1_fsm runs), the measured base speed (heading frame), sim time, mode, pause.
)" + SimKeyHelp() + DdsHelp() + R"(Exit status: 0 done, 1 runtime failure (LCM), 2 bad flag, value or model.
)";
}

ParseResult ParseArgs(const std::vector<std::string>& argv) {
  ParseResult r;
  SimArgs& a = r.args;
  auto fail = [&](const std::string& msg) {
    r.ok = false;
    r.error = msg;
    return r;
  };
  int modes = 0;
  for (size_t i = 0; i < argv.size(); ++i) {
    const std::string& flag = argv[i];
    bool dds_flag = false;
    const std::string dds_err = ParseDdsFlag(argv, &i, &a.dds, &dds_flag);
    if (dds_flag) {
      if (!dds_err.empty()) return fail(dds_err);
      continue;
    }
    auto value = [&](std::string* out) {
      if (i + 1 >= argv.size()) return false;
      *out = argv[++i];
      return true;
    };
    auto number = [&](double* out, double lo, bool lo_inclusive, const char* what) -> std::string {
      std::string v;
      if (!value(&v)) return flag + ": missing value (" + what + ")";
      double x = 0.0;
      if (!ParseDouble(v, &x) || (lo_inclusive ? x < lo : x <= lo)) {
        return flag + ": expected " + what + ", got '" + v + "'";
      }
      *out = x;
      return "";
    };
    std::string err;
    if (flag == "--help" || flag == "-h") {
      a.help = true;
    } else if (flag == "--model") {
      if (!value(&a.model_path) || a.model_path.empty()) return fail("--model: missing FILE");
    } else if (flag == "--dt") {
      err = number(&a.plant.dt_s, 0.0, false, "a positive number of seconds");
    } else if (flag == "--lockstep") {
      a.mode = Mode::kLockstep;
      ++modes;
    } else if (flag == "--realtime") {
      a.mode = Mode::kRealtime;
      ++modes;
    } else if (flag == "--freerun") {
      a.mode = Mode::kFreerun;
      ++modes;
    } else if (flag == "--control-period") {
      err = number(&a.control_period_s, 0.0, false, "a positive number of seconds");
    } else if (flag == "--state-rate") {
      err = number(&a.state_rate_hz, 0.0, false, "a positive rate in Hz");
    } else if (flag == "--resend") {
      err = number(&a.resend_s, 0.0, false, "a positive number of seconds");
    } else if (flag == "--lcm-url") {
      if (!value(&a.lcm_url) || a.lcm_url.empty()) return fail("--lcm-url: missing URL");
    } else if (flag == "--scenario") {
      std::string v;
      if (!value(&v)) return fail("--scenario: missing NAME (stand, prone, supine, side, fallen, band)");
      static const std::map<std::string, Scenario> kNames = {
          {"stand", Scenario::kStand}, {"prone", Scenario::kProne}, {"supine", Scenario::kSupine},
          {"side", Scenario::kSide}, {"fallen", Scenario::kFallen}, {"band", Scenario::kBand}};
      auto it = kNames.find(v);
      if (it == kNames.end()) {
        return fail("--scenario: unknown scenario '" + v + "' (stand, prone, supine, side, fallen, band)");
      }
      a.scenario = it->second;
    } else if (flag == "--seed") {
      std::string v;
      if (!value(&v) || !ParseU64(v, &a.seed)) {
        return fail("--seed: expected a non-negative integer, got '" + v + "'");
      }
    } else if (flag == "--duration") {
      err = number(&a.duration_s, 0.0, true, "a number of seconds >= 0");
    } else if (flag == "--command-timeout") {
      err = number(&a.plant.command_timeout_s, 0.0, false, "a positive number of seconds");
    } else if (flag == "--latency") {
      err = number(&a.plant.latency_s, 0.0, true, "a number of seconds >= 0");
      if (err.empty() && a.plant.latency_s > kMaxLatencyS) {
        err = "--latency: expected at most " + Number(kMaxLatencyS) + " s, got " + argv[i];
      }
    } else if (flag == "--noise-q") {
      err = number(&a.plant.noise.q, 0.0, true, "a standard deviation >= 0");
    } else if (flag == "--noise-dq") {
      err = number(&a.plant.noise.dq, 0.0, true, "a standard deviation >= 0");
    } else if (flag == "--noise-gyro") {
      err = number(&a.plant.noise.gyro, 0.0, true, "a standard deviation >= 0");
    } else if (flag == "--noise-acc") {
      err = number(&a.plant.noise.acc, 0.0, true, "a standard deviation >= 0");
    } else if (flag == "--push-impulse") {
      err = number(&a.push_impulse_ns, 0.0, true, "an impulse in N s >= 0");
    } else if (flag == "--headless") {
      a.headless = true;
    } else if (flag == "--viewer") {
      a.viewer = true;
    } else if (flag == "--width" || flag == "--height") {
      std::string v;
      uint64_t px = 0;
      if (!value(&v) || !ParseU64(v, &px) || px < 64 || px > 8192) {
        return fail(flag + ": expected a whole number of pixels in 64..8192, got '" + v + "'");
      }
      (flag == "--width" ? a.width : a.height) = static_cast<int>(px);
    } else if (flag == "--screenshot") {
      if (!value(&a.screenshot_path) || a.screenshot_path.empty()) return fail("--screenshot: missing FILE");
    } else if (flag == "--no-keyboard") {
      a.keyboard = false;
    } else if (flag == "--list-motors") {
      a.list_motors = true;
    } else {
      return fail("unknown flag '" + flag + "' (see --help)");
    }
    if (!err.empty()) return fail(err);
  }
  if (modes > 1) return fail("--lockstep, --realtime and --freerun are exclusive: give one");
  if (a.headless && a.viewer) return fail("--headless and --viewer are exclusive: give one");
  if (!a.screenshot_path.empty() && !a.viewer) return fail("--screenshot needs --viewer");
  a.plant.seed = a.seed;
  const double dt = a.plant.dt_s;
  const double per_period = a.control_period_s / dt;
  if (a.mode != Mode::kRealtime && std::fabs(per_period - std::round(per_period)) > 1e-6) {
    return fail("--control-period: " + std::to_string(a.control_period_s) +
                " s is not a whole number of --dt " + std::to_string(dt) + " s substeps");
  }
  const double per_state = 1.0 / (a.state_rate_hz * dt);
  if (a.mode == Mode::kRealtime && (per_state < 1.0 - 1e-9 || std::fabs(per_state - std::round(per_state)) > 1e-6)) {
    return fail("--state-rate: " + std::to_string(a.state_rate_hz) +
                " Hz is not 1 / (a whole number of --dt " + std::to_string(dt) + " s substeps)");
  }
  return r;
}

}  // namespace g1::sim
