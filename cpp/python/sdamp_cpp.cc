// sdamp_cpp: the C++ deploy path (bundle loader, Eigen ONNX evaluator, observation builder)
// exposed to pytest and tools. See the module docstring below for the API.
#include <onnx/checker.h>
#include <onnx/onnx_pb.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstring>
#include <memory>
#include <string>

#include "bundle.h"
#include "observation_builder.h"
#include "onnx_model.h"
#include "policy_runner.h"
#include "quat.h"
#include "sha256.h"

namespace py = pybind11;
using g1::common::Bundle;
using g1::common::kNumJoints;

namespace {

using FloatArray = py::array_t<float, py::array::c_style | py::array::forcecast>;

// A new C-contiguous float32 vector of n values (explicit shape: the array_t(count) constructor
// of Debian's pybind11 gives a zero stride for this flags combination).
FloatArray NewVector(py::ssize_t n) { return FloatArray(std::vector<py::ssize_t>{n}); }

const float* Check(const FloatArray& a, py::ssize_t n, const char* what) {
  if (a.size() != n) {
    throw py::value_error(std::string(what) + ": expected " + std::to_string(n) + " float32 values, got " +
                          std::to_string(a.size()));
  }
  return a.data();
}

py::dict BundleDict(const Bundle& b) {
  py::dict d;
  d["dir"] = b.dir;
  d["schema_version"] = b.schema_version;
  d["name"] = b.name;
  d["joint_names"] = std::vector<std::string>(b.joint_names.begin(), b.joint_names.end());
  d["motor_index"] = std::vector<int>(b.motor_index.begin(), b.motor_index.end());
  d["obs_dim"] = b.observation.dim;
  d["history_layout"] = b.observation.history_layout == g1::common::HistoryLayout::kFrameMajor ? "frame_major" : "term_major";
  py::list terms;
  for (const auto& t : b.observation.terms) {
    py::dict td;
    td["name"] = t.name;
    td["dim"] = t.dim;
    td["scale"] = t.scale;
    td["clip"] = t.clip.has_value() ? py::cast(*t.clip) : py::none();
    td["history_length"] = t.history_length;
    if (t.name == "gait_phase") {
      td["period_s"] = t.period_s;
      if (t.period_fast_s > 0.0) {
        td["period_fast_s"] = t.period_fast_s;
        td["period_speeds_mps"] = std::vector<double>{t.period_speed_lo_mps, t.period_speed_hi_mps};
      }
    }
    terms.append(td);
  }
  d["terms"] = terms;
  d["default_pos"] = std::vector<double>(b.joints.default_pos.begin(), b.joints.default_pos.end());
  d["onnx_path"] = b.onnx.path;
  d["onnx_sha256"] = b.onnx.sha256;
  d["selftest_obs"] = b.selftest.obs;
  d["selftest_actions"] = b.selftest.actions;
  return d;
}

struct PyRunner {
  explicit PyRunner(const std::string& dir) : runner(g1::common::LoadBundle(dir)) {}
  g1::policy::PolicyRunner runner;
};

struct PyBuilder {
  explicit PyBuilder(const std::string& dir) : builder(g1::common::LoadBundle(dir)) {}
  g1::policy::ObservationBuilder builder;
};

g1::policy::RobotState MakeState(const FloatArray& q, const FloatArray& dq, const FloatArray& quat,
                                 const FloatArray& gyro) {
  g1::policy::RobotState s{};
  std::memcpy(s.q, Check(q, kNumJoints, "q"), sizeof(s.q));
  std::memcpy(s.dq, Check(dq, kNumJoints, "dq"), sizeof(s.dq));
  std::memcpy(s.imu_quat_wxyz, Check(quat, 4, "imu_quat_wxyz"), sizeof(s.imu_quat_wxyz));
  std::memcpy(s.imu_gyro_b, Check(gyro, 3, "imu_gyro_b"), sizeof(s.imu_gyro_b));
  return s;
}

const float* LastAction(const py::object& last_action, FloatArray& holder) {
  if (last_action.is_none()) return nullptr;
  holder = FloatArray::ensure(last_action);
  if (!holder) throw py::value_error("last_action: expected a float array");
  return Check(holder, kNumJoints, "last_action");
}

// ObservationBuilder.build (kFrameOnly false: pushes the frame into the history, [dim]) and
// .frame (true: the current frame alone, history untouched, [frame_dim]).
template <bool kFrameOnly>
FloatArray BuilderCall(PyBuilder& b, const FloatArray& q, const FloatArray& dq, const FloatArray& quat,
                       const FloatArray& gyro, const FloatArray& cmd, const py::object& last_action) {
  const auto s = MakeState(q, dq, quat, gyro);
  FloatArray holder;
  const float* la = LastAction(last_action, holder);
  const float* c = Check(cmd, 3, "cmd");
  FloatArray out = NewVector(kFrameOnly ? b.builder.frame_dim() : b.builder.dim());
  if (kFrameOnly) {
    b.builder.Frame(s, c, la, out.mutable_data());
  } else {
    b.builder.Build(s, c, la, out.mutable_data());
  }
  return out;
}

}  // namespace

PYBIND11_MODULE(sdamp_cpp, m) {
  m.doc() = R"doc(The C++ policy path (cpp/common, cpp/policy) for tests and tools.

Errors: every bad bundle or ONNX file raises sdamp_cpp.BundleError (a ValueError) whose message
names the file and field, e.g. "bundle.json: joints.kp: expected 29 numbers, got 28".

load_bundle(dir) -> dict
    Parses and validates <dir>/bundle.json and the ONNX sha256 with the C++ loader (not the
    graph or selftest). Keys: dir, schema_version, name, joint_names, motor_index, obs_dim,
    history_layout, terms (list of {name, dim, scale, clip, history_length}), default_pos,
    onnx_path, onnx_sha256, selftest_obs, selftest_actions.

PolicyRunner(dir)
    LoadBundle + the Eigen ONNX evaluator + the selftest re-run (raises on > 1e-5).
    .obs_dim, .action_dim (ints); .selftest_max_error (float)
    .run(obs) -> float32 [29]           obs: [obs_dim] float32 (any shape with obs_dim values)
    .run_batch(obs) -> float32 [N, 29]  obs: [N, obs_dim]; one C++ Run() per row

OnnxModel(path, input_name, input_dim, output_name, output_dim)
    The evaluator alone (no bundle). .run(x) -> [output_dim]; .op_types -> list[str]

ObservationBuilder(dir)
    The deploy observation from a robot state (docs/bundle.md terms, scale, clip, history).
    .dim, .frame_dim (ints)
    .reset()   the next build() fills every history slot with its frame
    .build(q, dq, imu_quat_wxyz, imu_gyro_b, cmd, last_action=None) -> float32 [dim]
        q, dq: [29] MOTOR order (rad, rad/s); imu_quat_wxyz: [4] body to world;
        imu_gyro_b: [3] rad/s body frame; cmd: [3] vx, vy (m/s), wz (rad/s);
        last_action: [29] raw previous action in joint_names order, None = zeros.
        Pushes one frame into the history (as one 50 Hz tick).
    .frame(q, dq, imu_quat_wxyz, imu_gyro_b, cmd, last_action=None) -> float32 [frame_dim]
        The current frame only (scaled, clipped), history untouched.

supported_operators: list[str]    the ONNX operators the evaluator accepts
projected_gravity(imu_quat_wxyz) -> float32 [3]    R(q)^T [0, 0, -1]
sha256_hex(data: bytes) -> str
libonnx_check_model(data: bytes) -> int
    Debian libonnx 1.12's checker on the model bytes (raises on failure); returns the IR version.
)doc";

  py::register_exception<g1::common::BundleError>(m, "BundleError", PyExc_ValueError);

  m.def("load_bundle", [](const std::string& dir) { return BundleDict(g1::common::LoadBundle(dir)); }, py::arg("dir"));

  py::class_<PyRunner>(m, "PolicyRunner")
      .def(py::init<const std::string&>(), py::arg("dir"))
      .def_property_readonly("obs_dim", [](const PyRunner& r) { return r.runner.obs_dim(); })
      .def_property_readonly("action_dim", [](const PyRunner& r) { return r.runner.action_dim(); })
      .def_property_readonly("selftest_max_error", [](const PyRunner& r) { return r.runner.selftest_max_error(); })
      .def("run",
           [](PyRunner& r, const FloatArray& obs) {
             const float* in = Check(obs, r.runner.obs_dim(), "obs");
             FloatArray out = NewVector(r.runner.action_dim());
             r.runner.Run(in, out.mutable_data());
             return out;
           },
           py::arg("obs"))
      .def("run_batch",
           [](PyRunner& r, const FloatArray& obs) {
             if (obs.ndim() != 2 || obs.shape(1) != r.runner.obs_dim()) {
               throw py::value_error("obs: expected shape [N, " + std::to_string(r.runner.obs_dim()) + "]");
             }
             const py::ssize_t n = obs.shape(0);
             FloatArray out({n, static_cast<py::ssize_t>(r.runner.action_dim())});
             for (py::ssize_t i = 0; i < n; ++i) {
               r.runner.Run(obs.data() + i * r.runner.obs_dim(), out.mutable_data() + i * r.runner.action_dim());
             }
             return out;
           },
           py::arg("obs"));

  py::class_<g1::policy::OnnxModel>(m, "OnnxModel")
      .def(py::init([](const std::string& path, const std::string& input_name, int input_dim,
                       const std::string& output_name, int output_dim) {
             g1::policy::OnnxIo io{input_name, output_name, input_dim, output_dim};
             return g1::policy::OnnxModel::FromFile(path, io);
           }),
           py::arg("path"), py::arg("input_name"), py::arg("input_dim"), py::arg("output_name"),
           py::arg("output_dim"))
      .def_property_readonly("op_types", &g1::policy::OnnxModel::op_types)
      .def("run", [](g1::policy::OnnxModel& model, const FloatArray& x) {
        const float* in = Check(x, model.input_dim(), "x");
        FloatArray out = NewVector(model.output_dim());
        model.Run(in, out.mutable_data());
        return out;
      });

  py::class_<PyBuilder>(m, "ObservationBuilder")
      .def(py::init<const std::string&>(), py::arg("dir"))
      .def_property_readonly("dim", [](const PyBuilder& b) { return b.builder.dim(); })
      .def_property_readonly("frame_dim", [](const PyBuilder& b) { return b.builder.frame_dim(); })
      .def("reset", [](PyBuilder& b) { b.builder.Reset(); })
      .def("build", &BuilderCall<false>,
           py::arg("q"), py::arg("dq"), py::arg("imu_quat_wxyz"), py::arg("imu_gyro_b"), py::arg("cmd"),
           py::arg("last_action") = py::none())
      .def("frame", &BuilderCall<true>,
           py::arg("q"), py::arg("dq"), py::arg("imu_quat_wxyz"), py::arg("imu_gyro_b"), py::arg("cmd"),
           py::arg("last_action") = py::none());

  m.attr("supported_operators") = g1::policy::SupportedOperators();
  m.def("libonnx_check_model", [](const py::bytes& data) {
    onnx::ModelProto model;
    if (!model.ParseFromString(std::string(data))) throw py::value_error("not an ONNX protobuf");
    onnx::checker::check_model(model);
    return static_cast<int>(model.ir_version());
  });
  m.def("projected_gravity", [](const FloatArray& quat) {
    FloatArray out = NewVector(3);
    g1::common::ProjectedGravity(Check(quat, 4, "imu_quat_wxyz"), out.mutable_data());
    return out;
  });
  m.def("sha256_hex", [](const py::bytes& data) { return g1::common::Sha256Hex(std::string(data)); });
}
