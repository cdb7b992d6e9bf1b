#include "viewer.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <thread>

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

// What the drawing thread needs of one instant (copied under the mutex, a few kB).
struct Snapshot {
  std::vector<mjtNum> qpos, qvel, act, qfrc_applied, xfrc_applied;
  mjtNum time = 0;
  ViewerOverlay overlay;
  int64_t id = 0;  // offer number, from 1
};

// The physics thread (g1_sim's one loop) owns the window and its events (GLFW requires that);
// a drawing thread owns the GL context and draws the newest snapshot on a copy of the model,
// so a slow frame (software GL) never holds up the physics or the low states it publishes.
// Shared between the two: one snapshot buffer under a mutex, the toggles and flags as atomics.
class GlfwViewer : public Viewer {
 public:
  ~GlfwViewer() override {
    {
      std::lock_guard<std::mutex> lock(mu_);
      stop_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
    if (d_) mj_deleteData(d_);
    if (m_) mj_deleteModel(m_);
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
    glfwSetWindowUserPointer(window_, this);
    glfwSetCharCallback(window_, [](GLFWwindow* w, unsigned int c) {
      static_cast<GlfwViewer*>(glfwGetWindowUserPointer(w))->keys_.push_back(static_cast<int>(c));
    });
    m_ = mj_copyModel(nullptr, m);  // the drawing thread's own: Randomize may change the plant's
    d_ = mj_makeData(m_);
    pelvis_ = mj_name2id(m_, mjOBJ_BODY, "pelvis");
    follow_ = pelvis_ >= 0;
    thread_ = std::thread([this] { DrawLoop(); });
    std::unique_lock<std::mutex> lock(mu_);
    cv_.wait(lock, [this] { return ready_; });
    return true;
  }

  void Frame(const mjModel*, const mjData* d, const ViewerOverlay& ov, bool force) override {
    glfwPollEvents();
    const auto now = Clock::now();
    if (!force && std::chrono::duration<double>(now - last_offer_).count() < 1.0 / options_.max_fps) return;
    {
      std::unique_lock<std::mutex> lock(mu_);
      if (!force && pending_) return;  // the drawing thread is still behind: skip this instant
      Copy(snap_.qpos, d->qpos, m_->nq);
      Copy(snap_.qvel, d->qvel, m_->nv);
      Copy(snap_.act, d->act, m_->na);
      Copy(snap_.qfrc_applied, d->qfrc_applied, m_->nv);
      Copy(snap_.xfrc_applied, d->xfrc_applied, 6 * m_->nbody);
      snap_.time = d->time;
      snap_.overlay = ov;
      snap_.id = ++offered_id_;
      pending_ = true;
      const int64_t want = snap_.id;
      cv_.notify_all();
      if (force) cv_.wait(lock, [&] { return drawn_id_ >= want || stop_; });
    }
    last_offer_ = now;
  }

  std::vector<int> TakeKeys() override {
    std::vector<int> k;
    k.swap(keys_);
    return k;
  }
  bool ShouldClose() const override { return glfwWindowShouldClose(window_) != 0; }

  void ToggleFollow() override {
    if (pelvis_ >= 0) follow_ = !follow_;
  }
  void ToggleContactPoints() override { contact_points_ = !contact_points_; }
  void ToggleContactForces() override { contact_forces_ = !contact_forces_; }
  bool follow() const override { return follow_; }
  double last_draw_s() const override { return last_draw_s_; }

  std::string Stats() const override {
    std::lock_guard<std::mutex> lock(mu_);
    char buf[160];
    std::snprintf(buf, sizeof(buf), "viewer: %lld frames, drawing %.1f ms mean, %.1f ms max (own thread)",
                  static_cast<long long>(drawn_), drawn_ ? 1e3 * draw_s_ / drawn_ : 0.0, 1e3 * draw_max_s_);
    return buf;
  }

  bool SaveScreenshot(std::string* why) override {
    std::lock_guard<std::mutex> lock(mu_);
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
  static void Copy(std::vector<mjtNum>& dst, const mjtNum* src, int n) { dst.assign(src, src + n); }

  // The drawing thread: GL context, scene and font live here.
  void DrawLoop() {
    glfwMakeContextCurrent(window_);
    glfwSwapInterval(0);
    mjvCamera cam;
    mjvOption opt;
    mjvScene scn;
    mjrContext con;
    mjv_defaultCamera(&cam);
    mjv_defaultOption(&opt);
    mjv_defaultScene(&scn);
    mjr_defaultContext(&con);
    mjv_makeScene(m_, &scn, 2000);
    mjr_makeContext(m_, &con, options_.width < 900 ? mjFONTSCALE_100 : mjFONTSCALE_150);
    // Shadows and reflections cost most of a frame in software GL (Mesa's llvmpipe, Xvfb).
    scn.flags[mjRND_SHADOW] = 0;
    scn.flags[mjRND_REFLECTION] = 0;
    cam.trackbodyid = pelvis_;
    cam.distance = 3.0;
    cam.azimuth = 135.0;
    cam.elevation = -15.0;
    {
      std::lock_guard<std::mutex> lock(mu_);
      ready_ = true;
    }
    cv_.notify_all();
    Snapshot snap;
    std::vector<unsigned char> pixels;
    for (;;) {
      {
        std::unique_lock<std::mutex> lock(mu_);
        cv_.wait(lock, [this] { return pending_ || stop_; });
        if (stop_) break;
        std::swap(snap, snap_);
        pending_ = false;
      }
      const auto t0 = Clock::now();
      std::copy(snap.qpos.begin(), snap.qpos.end(), d_->qpos);
      std::copy(snap.qvel.begin(), snap.qvel.end(), d_->qvel);
      std::copy(snap.act.begin(), snap.act.end(), d_->act);
      std::copy(snap.qfrc_applied.begin(), snap.qfrc_applied.end(), d_->qfrc_applied);
      std::copy(snap.xfrc_applied.begin(), snap.xfrc_applied.end(), d_->xfrc_applied);
      d_->time = snap.time;
      mj_forward(m_, d_);  // positions, contacts and their forces of the snapshot
      cam.type = follow_ ? mjCAMERA_TRACKING : mjCAMERA_FREE;
      opt.flags[mjVIS_CONTACTPOINT] = contact_points_ ? 1 : 0;
      opt.flags[mjVIS_CONTACTFORCE] = contact_forces_ ? 1 : 0;
      mjrRect viewport = {0, 0, 0, 0};
      glfwGetFramebufferSize(window_, &viewport.width, &viewport.height);
      mjv_updateScene(m_, d_, &opt, nullptr, &cam, mjCAT_ALL, &scn);
      mjr_render(viewport, &scn, &con);
      DrawOverlay(snap.overlay, viewport, con);
      const bool shot = !options_.screenshot_path.empty();
      if (shot) {
        pixels.resize(static_cast<size_t>(3) * viewport.width * viewport.height);
        mjr_readPixels(pixels.data(), nullptr, viewport, &con);
      }
      glfwSwapBuffers(window_);
      const double took = std::chrono::duration<double>(Clock::now() - t0).count();
      {
        std::lock_guard<std::mutex> lock(mu_);
        if (shot) {
          pixels_.swap(pixels);
          shot_w_ = viewport.width;
          shot_h_ = viewport.height;
        }
        ++drawn_;
        drawn_id_ = snap.id;
        draw_s_ += took;
        draw_max_s_ = std::max(draw_max_s_, took);
        last_draw_s_ = took;
      }
      cv_.notify_all();
    }
    mjr_freeContext(&con);
    mjv_freeScene(&scn);
    glfwMakeContextCurrent(nullptr);
  }

  static void DrawOverlay(const ViewerOverlay& ov, mjrRect viewport, const mjrContext& con) {
    char left[512], right[512];
    const char* pause = ov.paused ? ", PAUSED (Z resumes, A steps)" : "";
    if (ov.have_fsm) {
      std::snprintf(left, sizeof(left),
                    "g1_fsm state\ncommand vx vy wz\nmeasured vx vy wz\nfaults\nsim time\nplant");
      std::snprintf(right, sizeof(right),
                    "%s%s\n%+.2f m/s %+.2f m/s %+.2f rad/s\n%+.2f m/s %+.2f m/s %+.2f rad/s\n%s\n%.2f s\n%s%s",
                    ov.fsm_state.c_str(), ov.fast_mode ? " (fast)" : "", ov.cmd[0], ov.cmd[1], ov.cmd[2],
                    ov.meas[0], ov.meas[1], ov.meas[2], ov.faults.c_str(), ov.sim_time_s, ov.mode.c_str(), pause);
    } else {
      std::snprintf(left, sizeof(left), "g1_fsm state\nmeasured vx vy wz\nsim time\nplant");
      std::snprintf(right, sizeof(right), "no G1_FSM_STATUS\n%+.2f m/s %+.2f m/s %+.2f rad/s\n%.2f s\n%s%s",
                    ov.meas[0], ov.meas[1], ov.meas[2], ov.sim_time_s, ov.mode.c_str(), pause);
    }
    mjr_overlay(mjFONT_NORMAL, mjGRID_TOPLEFT, viewport, left, right, &con);
    mjr_overlay(mjFONT_NORMAL, mjGRID_BOTTOMLEFT, viewport,
                "g1_sim keys: Shift+letter (H help). Robot keys go to g1_fsm's terminal.", nullptr, &con);
  }

  ViewerOptions options_;
  GLFWwindow* window_ = nullptr;
  mjModel* m_ = nullptr;  // the drawing thread's copy
  mjData* d_ = nullptr;
  int pelvis_ = -1;
  Clock::time_point last_offer_;
  std::vector<int> keys_;  // physics thread only (GLFW's callbacks run in glfwPollEvents)

  std::thread thread_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  // Under mu_:
  Snapshot snap_;
  bool pending_ = false;
  bool stop_ = false;
  bool ready_ = false;
  int64_t drawn_ = 0;
  int64_t offered_id_ = 0;
  int64_t drawn_id_ = 0;
  double draw_s_ = 0.0, draw_max_s_ = 0.0;
  std::vector<unsigned char> pixels_;
  int shot_w_ = 0, shot_h_ = 0;
  // Toggles and the last frame's time: atomics.
  std::atomic<bool> follow_{true};
  std::atomic<bool> contact_points_{false};
  std::atomic<bool> contact_forces_{false};
  std::atomic<double> last_draw_s_{0.0};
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
