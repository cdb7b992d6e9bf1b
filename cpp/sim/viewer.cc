#include "viewer.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>

#ifdef G1_SIM_HAVE_VIEWER
#include <GLFW/glfw3.h>
#endif

namespace g1::sim {

#ifndef G1_SIM_HAVE_VIEWER

std::unique_ptr<Viewer> Viewer::Open(const mjModel*, const ViewerOptions&, std::string* why) {
  *why = "this g1_sim was built without GLFW (libglfw3-dev): no viewer";
  return nullptr;
}

#else

namespace {

using Clock = std::chrono::steady_clock;

class GlfwViewer : public Viewer {
 public:
  ~GlfwViewer() override {
    if (window_) glfwMakeContextCurrent(window_);
    mjr_freeContext(&con_);
    mjv_freeScene(&scn_);
    if (window_) glfwDestroyWindow(window_);
    glfwTerminate();
  }

  bool Init(const mjModel* m, const ViewerOptions& o, std::string* why) {
    options_ = o;
    if (!glfwInit()) {
      *why = "cannot initialise GLFW (no display?)";
      return false;
    }
    glfwWindowHint(GLFW_SAMPLES, 0);
    window_ = glfwCreateWindow(o.width, o.height, "g1_sim", nullptr, nullptr);
    if (!window_) {
      *why = "GLFW cannot open a window with an OpenGL context";
      return false;
    }
    glfwMakeContextCurrent(window_);
    glfwSwapInterval(0);  // the physics paces the loop, not the display
    glfwSetWindowUserPointer(window_, this);
    glfwSetCharCallback(window_, [](GLFWwindow* w, unsigned int c) {
      static_cast<GlfwViewer*>(glfwGetWindowUserPointer(w))->keys_.push_back(static_cast<int>(c));
    });
    mjv_defaultCamera(&cam_);
    mjv_defaultOption(&opt_);
    mjv_defaultScene(&scn_);
    mjr_defaultContext(&con_);
    mjv_makeScene(m, &scn_, 2000);
    mjr_makeContext(m, &con_, o.width < 900 ? mjFONTSCALE_100 : mjFONTSCALE_150);
    // Shadows and reflections cost most of a frame in software GL (Mesa's llvmpipe, Xvfb).
    scn_.flags[mjRND_SHADOW] = 0;
    scn_.flags[mjRND_REFLECTION] = 0;
    pelvis_ = mj_name2id(m, mjOBJ_BODY, "pelvis");
    cam_.type = pelvis_ >= 0 ? mjCAMERA_TRACKING : mjCAMERA_FREE;
    cam_.trackbodyid = pelvis_;
    cam_.distance = 3.0;
    cam_.azimuth = 135.0;
    cam_.elevation = -15.0;
    return true;
  }

  void Frame(const mjModel* m, const mjData* d, const ViewerOverlay& ov, bool force) override {
    glfwPollEvents();
    const auto now = Clock::now();
    if (!force && drawn_ && std::chrono::duration<double>(now - last_frame_).count() < interval_s_) {
      return;
    }
    last_frame_ = now;
    glfwMakeContextCurrent(window_);
    mjrRect viewport = {0, 0, 0, 0};
    glfwGetFramebufferSize(window_, &viewport.width, &viewport.height);
    // mjv_updateScene takes a non-const mjData but only reads the state (contact forces are
    // computed into the scene); the physics is never written here.
    mjv_updateScene(m, const_cast<mjData*>(d), &opt_, nullptr, &cam_, mjCAT_ALL, &scn_);
    mjr_render(viewport, &scn_, &con_);
    char left[512], right[512];
    if (ov.have_fsm) {
      std::snprintf(left, sizeof(left),
                    "g1_fsm state\ncommand vx vy wz\nmeasured vx vy wz\nfaults\nsim time\nplant");
      std::snprintf(right, sizeof(right),
                    "%s%s\n%+.2f m/s %+.2f m/s %+.2f rad/s\n%+.2f m/s %+.2f m/s %+.2f rad/s\n%s\n%.2f s\n%s%s",
                    ov.fsm_state.c_str(), ov.fast_mode ? " (fast)" : "", ov.cmd[0], ov.cmd[1], ov.cmd[2],
                    ov.meas[0], ov.meas[1], ov.meas[2], ov.faults.c_str(), ov.sim_time_s,
                    ov.mode.c_str(), ov.paused ? ", PAUSED (Z resumes, A steps)" : "");
    } else {
      std::snprintf(left, sizeof(left), "g1_fsm state\nmeasured vx vy wz\nsim time\nplant");
      std::snprintf(right, sizeof(right), "no G1_FSM_STATUS\n%+.2f m/s %+.2f m/s %+.2f rad/s\n%.2f s\n%s%s",
                    ov.meas[0], ov.meas[1], ov.meas[2], ov.sim_time_s, ov.mode.c_str(),
                    ov.paused ? ", PAUSED (Z resumes, A steps)" : "");
    }
    mjr_overlay(mjFONT_NORMAL, mjGRID_TOPLEFT, viewport, left, right, &con_);
    mjr_overlay(mjFONT_NORMAL, mjGRID_BOTTOMLEFT, viewport,
                "g1_sim keys: Shift+letter (H help). Robot keys go to g1_fsm's terminal.", nullptr, &con_);
    if (!options_.screenshot_path.empty()) {
      pixels_.resize(static_cast<size_t>(3) * viewport.width * viewport.height);
      mjr_readPixels(pixels_.data(), nullptr, viewport, &con_);
      shot_w_ = viewport.width;
      shot_h_ = viewport.height;
    }
    glfwSwapBuffers(window_);
    drawn_ = true;
    // The physics shares this thread: a slow (software GL) frame spaces the next ones out so
    // that drawing takes at most a quarter of the wall time.
    const double took = std::chrono::duration<double>(Clock::now() - now).count();
    interval_s_ = std::max(1.0 / options_.max_fps, 4.0 * took);
    ++frames_;
    last_draw_s_ = took;
    draw_s_ += took;
    draw_max_s_ = std::max(draw_max_s_, took);
  }

  std::string Stats() const override {
    char buf[160];
    std::snprintf(buf, sizeof(buf), "viewer: %lld frames, drawing %.1f ms mean, %.1f ms max",
                  static_cast<long long>(frames_), frames_ ? 1e3 * draw_s_ / frames_ : 0.0, 1e3 * draw_max_s_);
    return buf;
  }

  std::vector<int> TakeKeys() override {
    std::vector<int> k;
    k.swap(keys_);
    return k;
  }
  bool ShouldClose() const override { return glfwWindowShouldClose(window_) != 0; }

  void ToggleFollow() override {
    if (pelvis_ < 0) return;
    cam_.type = cam_.type == mjCAMERA_TRACKING ? mjCAMERA_FREE : mjCAMERA_TRACKING;
  }
  void ToggleContactPoints() override { opt_.flags[mjVIS_CONTACTPOINT] ^= 1; }
  void ToggleContactForces() override { opt_.flags[mjVIS_CONTACTFORCE] ^= 1; }
  bool follow() const override { return cam_.type == mjCAMERA_TRACKING; }
  double last_draw_s() const override { return last_draw_s_; }

  bool SaveScreenshot(std::string* why) override {
    if (options_.screenshot_path.empty()) return true;
    if (pixels_.empty()) {
      *why = "no frame was drawn";
      return false;
    }
    std::FILE* f = std::fopen(options_.screenshot_path.c_str(), "wb");
    if (!f) {
      *why = "cannot write " + options_.screenshot_path;
      return false;
    }
    std::fprintf(f, "P6\n%d %d\n255\n", shot_w_, shot_h_);
    // OpenGL rows go bottom-up; PPM rows top-down.
    for (int y = shot_h_ - 1; y >= 0; --y) {
      std::fwrite(pixels_.data() + static_cast<size_t>(3) * shot_w_ * y, 1, static_cast<size_t>(3) * shot_w_, f);
    }
    const bool ok = std::fclose(f) == 0;
    if (!ok) *why = "cannot write " + options_.screenshot_path;
    return ok;
  }

 private:
  ViewerOptions options_;
  GLFWwindow* window_ = nullptr;
  mjvCamera cam_{};
  mjvOption opt_{};
  mjvScene scn_{};
  mjrContext con_{};
  int pelvis_ = -1;
  bool drawn_ = false;
  Clock::time_point last_frame_;
  double interval_s_ = 0.0;
  double last_draw_s_ = 0.0;
  int64_t frames_ = 0;
  double draw_s_ = 0.0, draw_max_s_ = 0.0;
  std::vector<int> keys_;
  std::vector<unsigned char> pixels_;
  int shot_w_ = 0, shot_h_ = 0;
};

}  // namespace

std::unique_ptr<Viewer> Viewer::Open(const mjModel* m, const ViewerOptions& options, std::string* why) {
  const char* display = std::getenv("DISPLAY");
  const char* wayland = std::getenv("WAYLAND_DISPLAY");
  if ((!display || !*display) && (!wayland || !*wayland)) {
    *why = "no display (DISPLAY is not set)";
    return nullptr;
  }
  auto v = std::make_unique<GlfwViewer>();
  if (!v->Init(m, options, why)) return nullptr;
  return v;
}

#endif

}  // namespace g1::sim
