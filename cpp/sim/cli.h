// Command line of g1_sim, parsed into typed options once at start-up (no LCM, no MuJoCo).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "dds_args.h"
#include "g1_deploy_defaults.h"
#include "plant.h"

namespace g1::sim {

enum class Mode { kRealtime, kLockstep, kFreerun };

enum class Scenario { kStand, kProne, kSupine, kSide, kFallen, kBand };

struct SimArgs {
  std::string model_path;                 // empty: assets/g1/scene.xml (cwd, then source tree)
  Mode mode = Mode::kRealtime;
  std::string lcm_url;                    // empty: LCM's default (LCM_DEFAULT_URL or udpm)
  Scenario scenario = Scenario::kStand;
  uint64_t seed = 0;
  double duration_s = 0.0;                // simulated seconds; 0 = until stopped
  // lockstep/freerun: simulated time per low_state
  double control_period_s = common::kSimControlPeriodS;
  double state_rate_hz = 500.0;           // realtime: low_state publish rate
  double resend_s = 0.1;                  // lockstep: re-publish the last state after this wall time
  double push_impulse_ns = 20.0;          // keyboard pushes, N s
  bool headless = false;                  // never a viewer
  bool viewer = false;                    // a viewer, or exit 2 saying why there is none
  int width = 960;                        // viewer window, pixels
  int height = 540;
  std::string screenshot_path;            // viewer: PPM of the last frame, written at exit
  bool keyboard = true;                   // only used when stdin is a terminal
  bool list_motors = false;
  bool help = false;
  PlantOptions plant;
  DdsArgs dds;                            // --dds and its options (dds_args.h)
};

struct ParseResult {
  bool ok = true;
  std::string error;  // names the flag and the bad value
  SimArgs args;
};

ParseResult ParseArgs(const std::vector<std::string>& argv);
std::string HelpText();
const char* ScenarioName(Scenario s);

}  // namespace g1::sim
