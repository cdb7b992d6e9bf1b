#include "onnx_model.h"

#include <algorithm>
#include <cstring>
#include <fstream>
#include <sstream>

#include <onnx/onnx_pb.h>

#include "bundle.h"
#include "onnx_ops.h"

namespace g1::policy {

using common::BundleError;
using internal::kMaxRank;
using internal::kMaxTotalElements;
using internal::Shape;
using internal::ShapeStr;
using internal::Value;

void OnnxModel::Impl::Fail(const std::string& msg) const { throw BundleError(label + ": " + msg); }

Value* OnnxModel::Impl::NewValue(const std::string& name, const Shape& shape, bool is_int,
                                 const std::string& where) {
  if (name.empty()) Fail(where + ": empty output name");
  if (by_name.count(name)) Fail(where + ": value '" + name + "' defined twice");
  if (static_cast<int>(shape.size()) > kMaxRank) {
    Fail(where + ": rank " + std::to_string(shape.size()) + " > 8");
  }
  int64_t n = 1;
  for (int64_t d : shape) {
    if (d < 0) Fail(where + ": negative dimension in shape " + ShapeStr(shape));
    if (d > 0 && n > kMaxTotalElements / d) Fail(where + ": tensor too large " + ShapeStr(shape));
    n *= d;
  }
  total_elements += n;
  if (total_elements > kMaxTotalElements) {
    Fail(where + ": model too large (more than 2^26 tensor elements)");
  }
  auto v = std::make_unique<Value>();
  v->shape = shape;
  v->is_int = is_int;
  if (is_int) {
    v->i.assign(n, 0);
  } else {
    v->f.assign(n, 0.0f);
  }
  Value* raw = v.get();
  values.push_back(std::move(v));
  by_name[name] = raw;
  return raw;
}

namespace {

// "<where>: raw_data has 12 bytes, shape [4] needs 16" unless raw holds n values of width bytes.
void CheckRawSize(const OnnxModel::Impl& m, const std::string& raw, int64_t n, int width,
                  const Shape& shape, const std::string& where) {
  if (static_cast<int64_t>(raw.size()) != width * n) {
    m.Fail(where + ": raw_data has " + std::to_string(raw.size()) + " bytes, shape " +
           ShapeStr(shape) + " needs " + std::to_string(width * n));
  }
}

void ReadFloatData(const OnnxModel::Impl& m, const onnx::TensorProto& t, Value& v,
                   const std::string& where) {
  const int64_t n = v.numel();
  const std::string& raw = t.raw_data();
  if (!raw.empty()) {
    CheckRawSize(m, raw, n, 4, v.shape, where);
    std::memcpy(v.f.data(), raw.data(), raw.size());
    return;
  }
  if (t.float_data_size() != n) {
    m.Fail(where + ": float_data has " + std::to_string(t.float_data_size()) + " values, shape " +
           ShapeStr(v.shape) + " needs " + std::to_string(n));
  }
  std::copy(t.float_data().begin(), t.float_data().end(), v.f.begin());
}

// int64 or int32 elements (little-endian raw_data, or the typed field) into v.i.
void ReadIntData(const OnnxModel::Impl& m, const onnx::TensorProto& t, Value& v,
                 const std::string& where) {
  const int64_t n = v.numel();
  const std::string& raw = t.raw_data();
  const int width = t.data_type() == onnx::TensorProto::INT64 ? 8 : 4;
  if (!raw.empty()) {
    CheckRawSize(m, raw, n, width, v.shape, where);
    for (int64_t j = 0; j < n; ++j) {
      if (width == 8) {
        int64_t x;
        std::memcpy(&x, raw.data() + 8 * j, 8);
        v.i[j] = x;
      } else {
        int32_t x;
        std::memcpy(&x, raw.data() + 4 * j, 4);
        v.i[j] = x;
      }
    }
  } else if (width == 8) {
    if (t.int64_data_size() != n) {
      m.Fail(where + ": int64_data has " + std::to_string(t.int64_data_size()) +
             " values, needs " + std::to_string(n));
    }
    std::copy(t.int64_data().begin(), t.int64_data().end(), v.i.begin());
  } else {
    if (t.int32_data_size() != n) {
      m.Fail(where + ": int32_data has " + std::to_string(t.int32_data_size()) +
             " values, needs " + std::to_string(n));
    }
    std::copy(t.int32_data().begin(), t.int32_data().end(), v.i.begin());
  }
}

}  // namespace

Value* OnnxModel::Impl::AddTensor(const onnx::TensorProto& t, const std::string& name,
                                  const std::string& where) {
  if (t.data_location() == onnx::TensorProto::EXTERNAL) {
    Fail(where + ": external tensor data is not supported");
  }
  const int type = t.data_type();
  const bool is_float = type == onnx::TensorProto::FLOAT;
  const bool is_int = type == onnx::TensorProto::INT64 || type == onnx::TensorProto::INT32;
  if (!is_float && !is_int) {
    Fail(where + ": tensor data type " + std::to_string(type) +
         " is not supported (float32, int64, int32)");
  }
  Value* v = NewValue(name, Shape(t.dims().begin(), t.dims().end()), is_int, where);
  v->is_const = true;
  if (is_float) {
    ReadFloatData(*this, t, *v, where);
  } else {
    ReadIntData(*this, t, *v, where);
  }
  return v;
}

namespace {

bool ReadAll(const std::string& path, std::string& out) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return false;
  std::ostringstream ss;
  ss << f.rdbuf();
  out = ss.str();
  return !f.bad();
}

std::string BaseName(const std::string& path) {
  const auto p = path.find_last_of('/');
  return p == std::string::npos ? path : path.substr(p + 1);
}

// The one graph input that is not an initializer: float32 [batch, input_dim] (batch 1 or
// symbolic) or [input_dim]. Creates m.input.
void AddGraphInput(OnnxModel::Impl& m, const onnx::GraphProto& g, const OnnxIo& expected) {
  std::vector<const onnx::ValueInfoProto*> inputs;
  for (const auto& in : g.input()) {
    if (!m.by_name.count(in.name())) inputs.push_back(&in);
  }
  if (inputs.size() != 1) m.Fail("expected one graph input, got " + std::to_string(inputs.size()));
  const onnx::ValueInfoProto& in = *inputs[0];
  const std::string who = "input '" + in.name() + "'";
  if (in.name() != expected.input_name) {
    m.Fail("input name is '" + in.name() + "', expected '" + expected.input_name + "'");
  }
  if (!in.type().has_tensor_type() ||
      in.type().tensor_type().elem_type() != onnx::TensorProto::FLOAT) {
    m.Fail(who + " is not a float32 tensor");
  }
  const auto& in_shape = in.type().tensor_type().shape();
  const int rank = in_shape.dim_size();
  if (rank < 1 || rank > 2) {
    m.Fail(who + " must be [batch, " + std::to_string(expected.input_dim) + "], got rank " +
           std::to_string(rank));
  }
  const auto& last = in_shape.dim(rank - 1);
  if (!last.has_dim_value() || last.dim_value() != expected.input_dim) {
    const std::string got = last.has_dim_value() ? std::to_string(last.dim_value())
                                                 : "'" + last.dim_param() + "'";
    m.Fail(who + " has dim " + got + ", expected " + std::to_string(expected.input_dim));
  }
  if (rank == 2 && in_shape.dim(0).has_dim_value() && in_shape.dim(0).dim_value() != 1) {
    m.Fail(who + " batch dim is " + std::to_string(in_shape.dim(0).dim_value()) +
           ", expected 1 or symbolic");
  }
  m.input = m.NewValue(in.name(),
                       rank == 2 ? Shape{1, expected.input_dim} : Shape{expected.input_dim},
                       false, "input");
}

// After the nodes: the graph output is computed, float32, with output_dim values, and its
// declared last dim (if any) agrees. Sets m.output.
void SetGraphOutput(OnnxModel::Impl& m, const onnx::ValueInfoProto& out, const OnnxIo& expected) {
  const std::string who = "output '" + out.name() + "'";
  auto it = m.by_name.find(out.name());
  if (it == m.by_name.end()) m.Fail(who + " is not computed by the graph");
  m.output = it->second;
  if (m.output->is_int) m.Fail(who + " is not float32");
  if (m.output->numel() != expected.output_dim) {
    m.Fail(who + " has shape " + ShapeStr(m.output->shape) + ", expected " +
           std::to_string(expected.output_dim) + " values");
  }
  if (!out.type().has_tensor_type() || !out.type().tensor_type().has_shape()) return;
  const auto& os = out.type().tensor_type().shape();
  if (os.dim_size() == 0) return;
  const auto& d = os.dim(os.dim_size() - 1);
  if (d.has_dim_value() && d.dim_value() != expected.output_dim) {
    m.Fail(who + " declares dim " + std::to_string(d.dim_value()) + ", expected " +
           std::to_string(expected.output_dim));
  }
}

}  // namespace

OnnxModel::OnnxModel() : impl_(std::make_unique<Impl>()) {}
OnnxModel::~OnnxModel() = default;

std::unique_ptr<OnnxModel> OnnxModel::FromFile(const std::string& path, const OnnxIo& expected) {
  std::string bytes;
  if (!ReadAll(path, bytes)) throw BundleError(BaseName(path) + ": cannot read file " + path);
  return FromBytes(bytes, expected, BaseName(path));
}

std::unique_ptr<OnnxModel> OnnxModel::FromBytes(const std::string& bytes, const OnnxIo& expected,
                                                const std::string& label) {
  std::unique_ptr<OnnxModel> model(new OnnxModel());
  model->io_ = expected;
  Impl& m = *model->impl_;
  m.label = label;
  if (bytes.empty()) m.Fail("empty file");
  onnx::ModelProto proto;
  if (!proto.ParseFromString(bytes)) m.Fail("not a valid ONNX protobuf (corrupt or truncated)");
  if (!proto.has_graph()) m.Fail("model has no graph");
  const onnx::GraphProto& g = proto.graph();
  bool default_domain = false;
  for (const auto& o : proto.opset_import()) {
    default_domain = default_domain || o.domain().empty() || o.domain() == "ai.onnx";
  }
  if (!default_domain) m.Fail("model imports no ai.onnx opset");

  for (const auto& init : g.initializer()) {
    m.AddTensor(init, init.name(), "initializer '" + init.name() + "'");
  }
  AddGraphInput(m, g, expected);
  if (g.output_size() != 1) {
    m.Fail("expected one graph output, got " + std::to_string(g.output_size()));
  }
  const auto& out = g.output(0);
  if (out.name() != expected.output_name) {
    m.Fail("output name is '" + out.name() + "', expected '" + expected.output_name + "'");
  }
  for (int k = 0; k < g.node_size(); ++k) {
    model->op_types_.push_back(g.node(k).op_type());
    internal::PrepareNode(m, g.node(k), k);
  }
  SetGraphOutput(m, out, expected);
  return model;
}

void OnnxModel::Run(const float* input, float* output) {
  Impl& m = *impl_;
  std::memcpy(m.input->f.data(), input, sizeof(float) * io_.input_dim);
  for (internal::Step& s : m.steps) internal::Execute(s);
  std::memcpy(output, m.output->f.data(), sizeof(float) * io_.output_dim);
}

}  // namespace g1::policy
