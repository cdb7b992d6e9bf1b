// The g1_sim viewer: a GLFW window with MuJoCo's renderer (Debian's libglfw3-dev and MuJoCo
// 2.2). g1_sim's loop owns the window and its events and hands over a snapshot of the state
// (qpos, qvel, act, applied forces: a few kB, under a mutex) at most max_fps times a second; a
// drawing thread of the viewer's own draws it on a copy of the model, so a slow frame (software
// OpenGL) never holds up the physics or the low states. It never writes the plant's data.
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

  // Hands d's state and the overlay to the drawing thread when 1 / max_fps wall seconds passed
  // since the last hand-over and the previous one is drawn (skipped otherwise); `force` always
  // hands over and waits until that frame is drawn (the screenshot at exit). Polls the window's
  // events either way. d is only read, in this call.
  virtual void Frame(const mjModel* m, const mjData* d, const ViewerOverlay& overlay, bool force) = 0;
  // Characters typed into the window since the last call.
  virtual std::vector<int> TakeKeys() = 0;
  virtual bool ShouldClose() const = 0;

  // Display toggles (keys C, O, V).
  virtual void ToggleFollow() = 0;
  virtual void ToggleContactPoints() = 0;
  virtual void ToggleContactForces() = 0;
  virtual bool follow() const = 0;
  // Wall seconds the last frame took to draw (in the drawing thread).
  virtual double last_draw_s() const = 0;

  // "viewer: N frames, drawing X ms mean, Y ms max" (for g1_sim's last line).
  virtual std::string Stats() const = 0;

  // Writes the last drawn frame to options.screenshot_path (if set); true on success.
  virtual bool SaveScreenshot(std::string* why) = 0;
};

}  // namespace g1::sim
