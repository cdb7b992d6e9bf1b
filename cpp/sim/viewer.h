// The g1_sim viewer: a GLFW window with MuJoCo's renderer (Debian's libglfw3-dev and MuJoCo
// 2.2), drawn from g1_sim's one thread between physics steps; it never writes the physics.
// Follow camera, contact point and contact force toggles, an overlay with the FSM's state and
// the speeds (commanded from G1_FSM_STATUS, measured from the plant), pause and single step
// (g1_sim acts on those). Keys typed into the window are handed back as characters and go
// through the same dispatch as the terminal's (cpp/sim/sim_keys.h, cpp/common/operator_keys.h).
//
// Built only when GLFW is found (G1_SIM_HAVE_VIEWER); otherwise Open() says so and returns null.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <mujoco/mujoco.h>

namespace g1::sim {

// What the overlay shows (filled by g1_sim each frame).
struct ViewerOverlay {
  bool have_fsm = false;        // a G1_FSM_STATUS arrived
  std::string fsm_state;        // e.g. "POLICY"
  bool fast_mode = false;
  std::string faults;           // fault names, "none"
  double cmd[3] = {0, 0, 0};    // command given to the policy: vx, vy m/s, wz rad/s
  double meas[3] = {0, 0, 0};   // measured: vx, vy (heading frame) m/s, wz rad/s
  double sim_time_s = 0.0;
  bool paused = false;
  bool follow = true;
  std::string mode;             // realtime / lockstep / freerun
};

struct ViewerOptions {
  int width = 960;
  int height = 540;
  double max_fps = 30.0;       // wall-clock frames per second at most; fewer when a frame is slow
  std::string screenshot_path;  // PPM (P6) of the last frame, written at Close()
};

class Viewer {
 public:
  // Opens the window; null (with *why) when this build has no viewer, there is no display or
  // the window or GL context cannot be made.
  static std::unique_ptr<Viewer> Open(const mjModel* m, const ViewerOptions& options, std::string* why);
  virtual ~Viewer() = default;

  // Draws when at least 1 / max_fps wall seconds passed since the last frame, and 4x the last
  // frame's drawing time (so a software renderer leaves the physics 3/4 of the time), or `force`;
  // polls the window's events either way. d is only read.
  virtual void Frame(const mjModel* m, const mjData* d, const ViewerOverlay& overlay, bool force) = 0;
  // Characters typed into the window since the last call.
  virtual std::vector<int> TakeKeys() = 0;
  virtual bool ShouldClose() const = 0;

  // Display toggles (keys C, O, V).
  virtual void ToggleFollow() = 0;
  virtual void ToggleContactPoints() = 0;
  virtual void ToggleContactForces() = 0;
  virtual bool follow() const = 0;
  // Wall seconds the last frame took to draw (the physics waits that long).
  virtual double last_draw_s() const = 0;

  // "viewer: N frames, drawing X ms mean, Y ms max" (for g1_sim's last line).
  virtual std::string Stats() const = 0;

  // Writes the last drawn frame to options.screenshot_path (if set); true on success.
  virtual bool SaveScreenshot(std::string* why) = 0;
};

}  // namespace g1::sim
