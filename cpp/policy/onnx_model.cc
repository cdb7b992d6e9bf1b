#include "onnx_model.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

#include <Eigen/Core>
#include <onnx/onnx_pb.h>

#include "bundle.h"

namespace g1::policy {
namespace {

using common::BundleError;
using Shape = std::vector<int64_t>;
using RowMajorMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Upper bound on the elements of all tensors of one model (a corrupt file must not make us
// allocate gigabytes). An MLP policy is ~1e5 parameters.
constexpr int64_t kMaxTotalElements = int64_t(1) << 26;
constexpr int kMaxRank = 8;

std::string ShapeStr(const Shape& s) {
  std::string out = "[";
  for (size_t i = 0; i < s.size(); ++i) out += (i ? ", " : "") + std::to_string(s[i]);
  return out + "]";
}

struct Value {
  Shape shape;
  bool is_const = false;
  bool is_int = false;
  std::vector<float> f;
  std::vector<int64_t> i;
  int64_t numel() const {
    int64_t n = 1;
    for (int64_t d : shape) n *= d;
    return n;
  }
};

enum class Op {
  kCopy, kGemm, kMatMulFast, kMatMulNaive, kAdd, kSub, kMul, kDiv, kNeg, kRelu, kElu, kLeakyRelu, kTanh,
  kSigmoid, kClip, kConcat
};

enum class Bcast { kSame, kScalarA, kScalarB, kIndexed };

struct Step {
  Op op = Op::kCopy;
  const float* a = nullptr;
  const float* b = nullptr;
  float* y = nullptr;
  int64_t n = 0;  // output elements
  // Gemm / MatMul: y[m, :] = alpha * W a[m, :] (+ bias[m, :]), W row-major [N, K].
  int64_t rows_m = 0, cols_n = 0, inner_k = 0;
  float alpha = 1.0f;
  std::vector<float> w;          // owned transposed weight (const B)
  std::vector<float> bias;       // owned beta * C broadcast to [M, N]
  std::vector<float> scratch_a;  // runtime transpose of A
  std::vector<float> scratch_w;  // runtime transpose of B
  bool trans_a = false, trans_b = false, has_bias = false;
  const float* c = nullptr;      // dynamic C
  std::vector<int32_t> idx_c;    // dynamic C broadcast index
  // MatMul batches: offsets of each batch into A and B.
  std::vector<int64_t> a_off, b_off;
  // Elementwise
  Bcast bcast = Bcast::kSame;
  std::vector<int32_t> idx_a, idx_b;
  float p0 = 0.0f, p1 = 0.0f;
  // Concat
  int64_t outer = 0;
  std::vector<const float*> srcs;
  std::vector<int64_t> src_inner;
};

void Transpose(const float* src, int64_t rows, int64_t cols, float* dst) {
  for (int64_t r = 0; r < rows; ++r) {
    for (int64_t c = 0; c < cols; ++c) dst[c * rows + r] = src[r * cols + c];
  }
}

// y[m, :] = alpha * W[N, K] x[m, :] (+ bias[m, :])
void RowGemv(const float* w, const float* x, float* y, int64_t m_rows, int64_t n, int64_t k, float alpha,
             const float* bias) {
  Eigen::Map<const RowMajorMatrix> wm(w, n, k);
  for (int64_t m = 0; m < m_rows; ++m) {
    Eigen::Map<const Eigen::VectorXf> xv(x + m * k, k);
    Eigen::Map<Eigen::VectorXf> yv(y + m * n, n);
    if (bias != nullptr) {
      yv = Eigen::Map<const Eigen::VectorXf>(bias + m * n, n);
      if (alpha == 1.0f) {
        yv.noalias() += wm * xv;
      } else {
        yv.noalias() += alpha * (wm * xv);
      }
    } else if (alpha == 1.0f) {
      yv.noalias() = wm * xv;
    } else {
      yv.noalias() = alpha * (wm * xv);
    }
  }
}

template <typename F>
void BinaryLoop(const Step& s, F f) {
  switch (s.bcast) {
    case Bcast::kSame:
      for (int64_t j = 0; j < s.n; ++j) s.y[j] = f(s.a[j], s.b[j]);
      break;
    case Bcast::kScalarA: {
      const float a = s.a[0];
      for (int64_t j = 0; j < s.n; ++j) s.y[j] = f(a, s.b[j]);
      break;
    }
    case Bcast::kScalarB: {
      const float b = s.b[0];
      for (int64_t j = 0; j < s.n; ++j) s.y[j] = f(s.a[j], b);
      break;
    }
    case Bcast::kIndexed:
      for (int64_t j = 0; j < s.n; ++j) s.y[j] = f(s.a[s.idx_a[j]], s.b[s.idx_b[j]]);
      break;
  }
}

void Execute(Step& s) {
  switch (s.op) {
    case Op::kCopy:
      if (s.y != s.a) std::memcpy(s.y, s.a, sizeof(float) * s.n);
      break;
    case Op::kGemm: {
      const float* a = s.a;
      if (s.trans_a) {
        Transpose(s.a, s.inner_k, s.rows_m, s.scratch_a.data());
        a = s.scratch_a.data();
      }
      const float* w = s.w.data();
      if (s.b != nullptr) {  // dynamic B: W = op(B) as [N, K]
        if (s.trans_b) {
          w = s.b;
        } else {
          Transpose(s.b, s.inner_k, s.cols_n, s.scratch_w.data());
          w = s.scratch_w.data();
        }
      }
      const float* bias = nullptr;
      if (s.has_bias) {
        if (s.c != nullptr) {
          for (int64_t j = 0; j < s.rows_m * s.cols_n; ++j) s.bias[j] = s.p0 * s.c[s.idx_c[j]];
        }
        bias = s.bias.data();
      }
      RowGemv(w, a, s.y, s.rows_m, s.cols_n, s.inner_k, s.alpha, bias);
      break;
    }
    case Op::kMatMulFast:
      RowGemv(s.w.data(), s.a, s.y, s.rows_m, s.cols_n, s.inner_k, 1.0f, nullptr);
      break;
    case Op::kMatMulNaive: {
      const int64_t mn = s.rows_m * s.cols_n;
      for (size_t bi = 0; bi < s.a_off.size(); ++bi) {
        const float* a = s.a + s.a_off[bi];
        const float* b = s.b + s.b_off[bi];
        float* y = s.y + bi * mn;
        for (int64_t m = 0; m < s.rows_m; ++m) {
          for (int64_t n = 0; n < s.cols_n; ++n) {
            float acc = 0.0f;
            for (int64_t k = 0; k < s.inner_k; ++k) acc += a[m * s.inner_k + k] * b[k * s.cols_n + n];
            y[m * s.cols_n + n] = acc;
          }
        }
      }
      break;
    }
    case Op::kAdd: BinaryLoop(s, [](float a, float b) { return a + b; }); break;
    case Op::kSub: BinaryLoop(s, [](float a, float b) { return a - b; }); break;
    case Op::kMul: BinaryLoop(s, [](float a, float b) { return a * b; }); break;
    case Op::kDiv: BinaryLoop(s, [](float a, float b) { return a / b; }); break;
    case Op::kNeg:
      for (int64_t j = 0; j < s.n; ++j) s.y[j] = -s.a[j];
      break;
    case Op::kRelu:  // x < 0 ? 0 : x keeps NaN (the FSM's NaN check must see it)
      for (int64_t j = 0; j < s.n; ++j) s.y[j] = s.a[j] < 0.0f ? 0.0f : s.a[j];
      break;
    case Op::kElu: {  // x > 0 ? x : alpha (exp(x) - 1), vectorized exp
      Eigen::Map<const Eigen::ArrayXf> x(s.a, s.n);
      Eigen::Map<Eigen::ArrayXf> y(s.y, s.n);
      y = (x > 0.0f).select(x, s.p0 * (x.exp() - 1.0f));
      break;
    }
    case Op::kLeakyRelu:
      for (int64_t j = 0; j < s.n; ++j) s.y[j] = s.a[j] >= 0.0f ? s.a[j] : s.p0 * s.a[j];
      break;
    case Op::kTanh: {
      Eigen::Map<Eigen::ArrayXf> y(s.y, s.n);
      y = Eigen::Map<const Eigen::ArrayXf>(s.a, s.n).tanh();
      break;
    }
    case Op::kSigmoid: {  // 1 / (1 + exp(-x)); exp overflow gives 1 / inf = 0
      Eigen::Map<Eigen::ArrayXf> y(s.y, s.n);
      y = (1.0f + (-Eigen::Map<const Eigen::ArrayXf>(s.a, s.n)).exp()).inverse();
      break;
    }
    case Op::kClip:
      for (int64_t j = 0; j < s.n; ++j) s.y[j] = std::min(std::max(s.a[j], s.p0), s.p1);
      break;
    case Op::kConcat: {
      float* y = s.y;
      for (int64_t o = 0; o < s.outer; ++o) {
        for (size_t k = 0; k < s.srcs.size(); ++k) {
          const int64_t len = s.src_inner[k];
          std::memcpy(y, s.srcs[k] + o * len, sizeof(float) * len);
          y += len;
        }
      }
      break;
    }
  }
}

}  // namespace

struct OnnxModel::Impl {
  std::string label;
  std::vector<std::unique_ptr<Value>> values;
  std::map<std::string, Value*> by_name;
  std::vector<Step> steps;
  Value* input = nullptr;
  Value* output = nullptr;
  int64_t total_elements = 0;

  [[noreturn]] void Fail(const std::string& msg) const { throw BundleError(label + ": " + msg); }

  Value* NewValue(const std::string& name, const Shape& shape, bool is_int, const std::string& where) {
    if (name.empty()) Fail(where + ": empty output name");
    if (by_name.count(name)) Fail(where + ": value '" + name + "' defined twice");
    if (static_cast<int>(shape.size()) > kMaxRank) Fail(where + ": rank " + std::to_string(shape.size()) + " > 8");
    int64_t n = 1;
    for (int64_t d : shape) {
      if (d < 0) Fail(where + ": negative dimension in shape " + ShapeStr(shape));
      if (d > 0 && n > kMaxTotalElements / d) Fail(where + ": tensor too large " + ShapeStr(shape));
      n *= d;
    }
    total_elements += n;
    if (total_elements > kMaxTotalElements) Fail(where + ": model too large (more than 2^26 tensor elements)");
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

  // Reads a TensorProto into a new constant value.
  Value* AddTensor(const onnx::TensorProto& t, const std::string& name, const std::string& where) {
    if (t.data_location() == onnx::TensorProto::EXTERNAL) Fail(where + ": external tensor data is not supported");
    Shape shape(t.dims().begin(), t.dims().end());
    const int type = t.data_type();
    const bool is_float = type == onnx::TensorProto::FLOAT;
    const bool is_int = type == onnx::TensorProto::INT64 || type == onnx::TensorProto::INT32;
    if (!is_float && !is_int) Fail(where + ": tensor data type " + std::to_string(type) + " is not supported (float32, int64, int32)");
    Value* v = NewValue(name, shape, is_int, where);
    v->is_const = true;
    const int64_t n = v->numel();
    const std::string& raw = t.raw_data();
    if (is_float) {
      if (!raw.empty()) {
        if (static_cast<int64_t>(raw.size()) != 4 * n) Fail(where + ": raw_data has " + std::to_string(raw.size()) + " bytes, shape " + ShapeStr(shape) + " needs " + std::to_string(4 * n));
        std::memcpy(v->f.data(), raw.data(), raw.size());
      } else {
        if (t.float_data_size() != n) Fail(where + ": float_data has " + std::to_string(t.float_data_size()) + " values, shape " + ShapeStr(shape) + " needs " + std::to_string(n));
        std::copy(t.float_data().begin(), t.float_data().end(), v->f.begin());
      }
    } else {
      const int width = type == onnx::TensorProto::INT64 ? 8 : 4;
      if (!raw.empty()) {
        if (static_cast<int64_t>(raw.size()) != width * n) Fail(where + ": raw_data has " + std::to_string(raw.size()) + " bytes, shape " + ShapeStr(shape) + " needs " + std::to_string(width * n));
        for (int64_t j = 0; j < n; ++j) {
          if (width == 8) {
            int64_t x;
            std::memcpy(&x, raw.data() + 8 * j, 8);
            v->i[j] = x;
          } else {
            int32_t x;
            std::memcpy(&x, raw.data() + 4 * j, 4);
            v->i[j] = x;
          }
        }
      } else if (width == 8) {
        if (t.int64_data_size() != n) Fail(where + ": int64_data has " + std::to_string(t.int64_data_size()) + " values, needs " + std::to_string(n));
        std::copy(t.int64_data().begin(), t.int64_data().end(), v->i.begin());
      } else {
        if (t.int32_data_size() != n) Fail(where + ": int32_data has " + std::to_string(t.int32_data_size()) + " values, needs " + std::to_string(n));
        std::copy(t.int32_data().begin(), t.int32_data().end(), v->i.begin());
      }
    }
    return v;
  }
};

namespace {

struct NodeCtx {
  OnnxModel::Impl& m;
  const onnx::NodeProto& node;
  std::string where;

  [[noreturn]] void Fail(const std::string& msg) const { m.Fail(where + ": " + msg); }

  bool Has(int idx) const { return idx < node.input_size() && !node.input(idx).empty(); }

  Value& In(int idx) const {
    if (!Has(idx)) Fail("missing input " + std::to_string(idx));
    auto it = m.by_name.find(node.input(idx));
    if (it == m.by_name.end()) Fail("input '" + node.input(idx) + "' is not defined before this node");
    return *it->second;
  }

  Value& FloatIn(int idx) const {
    Value& v = In(idx);
    if (v.is_int) Fail("integer tensor '" + node.input(idx) + "' as a data input is not supported");
    return v;
  }

  const std::vector<int64_t>& IntConstIn(int idx) const {
    Value& v = In(idx);
    if (!v.is_const || !v.is_int) Fail("input '" + node.input(idx) + "' must be a constant integer tensor");
    return v.i;
  }

  const onnx::AttributeProto* Attr(const std::string& name) const {
    for (const auto& a : node.attribute()) {
      if (a.name() == name) return &a;
    }
    return nullptr;
  }

  int64_t AttrInt(const std::string& name, int64_t dflt) const {
    const auto* a = Attr(name);
    if (a == nullptr) return dflt;
    if (a->type() != onnx::AttributeProto::INT) Fail("attribute " + name + " must be an int");
    return a->i();
  }

  float AttrFloat(const std::string& name, float dflt) const {
    const auto* a = Attr(name);
    if (a == nullptr) return dflt;
    if (a->type() != onnx::AttributeProto::FLOAT) Fail("attribute " + name + " must be a float");
    return a->f();
  }

  bool AttrInts(const std::string& name, std::vector<int64_t>& out) const {
    const auto* a = Attr(name);
    if (a == nullptr) return false;
    if (a->type() != onnx::AttributeProto::INTS) Fail("attribute " + name + " must be ints");
    out.assign(a->ints().begin(), a->ints().end());
    return true;
  }

  void NeedInputs(int lo, int hi) const {
    if (node.input_size() < lo || node.input_size() > hi) {
      Fail("expected " + std::to_string(lo) + (lo == hi ? "" : ".." + std::to_string(hi)) + " inputs, got " +
           std::to_string(node.input_size()));
    }
  }

  int64_t Axis(int64_t axis, int64_t rank, const std::string& what) const {
    if (axis < -rank || axis >= rank) Fail(what + " " + std::to_string(axis) + " out of range for rank " + std::to_string(rank));
    return axis < 0 ? axis + rank : axis;
  }
};

Shape BroadcastShape(const NodeCtx& ctx, const Shape& a, const Shape& b) {
  const size_t r = std::max(a.size(), b.size());
  Shape out(r);
  for (size_t k = 0; k < r; ++k) {
    const int64_t da = k < r - a.size() ? 1 : a[k - (r - a.size())];
    const int64_t db = k < r - b.size() ? 1 : b[k - (r - b.size())];
    if (da != db && da != 1 && db != 1) ctx.Fail("shapes " + ShapeStr(a) + " and " + ShapeStr(b) + " do not broadcast");
    out[k] = da == 1 ? db : da;
  }
  return out;
}

// For every element of out (row-major), the flat index of the broadcast source element.
std::vector<int32_t> BroadcastIndex(const Shape& src, const Shape& out) {
  const size_t r = out.size();
  std::vector<int64_t> stride(r, 0);
  int64_t s = 1;
  for (size_t k = 0; k < src.size(); ++k) {
    const size_t ok = r - 1 - k;
    const size_t sk = src.size() - 1 - k;
    stride[ok] = src[sk] == 1 ? 0 : s;
    s *= src[sk];
  }
  int64_t n = 1;
  for (int64_t d : out) n *= d;
  std::vector<int32_t> idx(n);
  std::vector<int64_t> pos(r, 0);
  for (int64_t j = 0; j < n; ++j) {
    int64_t off = 0;
    for (size_t k = 0; k < r; ++k) off += pos[k] * stride[k];
    idx[j] = static_cast<int32_t>(off);
    for (size_t k = r; k-- > 0;) {
      if (++pos[k] < out[k]) break;
      pos[k] = 0;
    }
  }
  return idx;
}

int64_t Numel(const Shape& s) {
  int64_t n = 1;
  for (int64_t d : s) n *= d;
  return n;
}

}  // namespace

const std::vector<std::string>& SupportedOperators() {
  static const std::vector<std::string> ops = {
      "Gemm", "MatMul", "Add", "Sub", "Mul", "Div", "Relu", "Elu", "LeakyRelu", "Tanh", "Sigmoid",
      "Identity", "Flatten", "Reshape", "Concat", "Clip", "Constant", "Squeeze", "Unsqueeze", "Neg"};
  return ops;
}

namespace {

// Emits the step for one node (or computes it now when every input is constant).
void PrepareNode(OnnxModel::Impl& m, const onnx::NodeProto& node, int index) {
  const std::string& op = node.op_type();
  NodeCtx ctx{m, node, "node " + std::to_string(index) + (node.name().empty() ? "" : " '" + node.name() + "'") + " (" + op + ")"};
  if (!(node.domain().empty() || node.domain() == "ai.onnx")) {
    m.Fail(ctx.where + ": unsupported operator " + node.domain() + ":" + op);
  }
  if (std::find(SupportedOperators().begin(), SupportedOperators().end(), op) == SupportedOperators().end()) {
    m.Fail(ctx.where + ": unsupported operator " + op);
  }
  if (node.output_size() != 1) ctx.Fail("expected 1 output, got " + std::to_string(node.output_size()));
  const std::string& out_name = node.output(0);

  if (op == "Constant") {
    ctx.NeedInputs(0, 0);
    if (node.attribute_size() != 1) ctx.Fail("expected exactly one attribute");
    const auto& a = node.attribute(0);
    if (a.name() == "value") {
      if (a.type() != onnx::AttributeProto::TENSOR) ctx.Fail("attribute value must be a tensor");
      m.AddTensor(a.t(), out_name, ctx.where);
    } else if (a.name() == "value_float" || a.name() == "value_floats") {
      const bool one = a.name() == "value_float";
      if (a.type() != (one ? onnx::AttributeProto::FLOAT : onnx::AttributeProto::FLOATS)) ctx.Fail("attribute " + a.name() + " has the wrong type");
      Value* v = m.NewValue(out_name, one ? Shape{} : Shape{static_cast<int64_t>(a.floats_size())}, false, ctx.where);
      v->is_const = true;
      if (one) v->f[0] = a.f(); else std::copy(a.floats().begin(), a.floats().end(), v->f.begin());
    } else if (a.name() == "value_int" || a.name() == "value_ints") {
      const bool one = a.name() == "value_int";
      if (a.type() != (one ? onnx::AttributeProto::INT : onnx::AttributeProto::INTS)) ctx.Fail("attribute " + a.name() + " has the wrong type");
      Value* v = m.NewValue(out_name, one ? Shape{} : Shape{static_cast<int64_t>(a.ints_size())}, true, ctx.where);
      v->is_const = true;
      if (one) v->i[0] = a.i(); else std::copy(a.ints().begin(), a.ints().end(), v->i.begin());
    } else {
      ctx.Fail("attribute " + a.name() + " is not supported");
    }
    return;
  }

  Step s;
  std::vector<Value*> data_inputs;
  Value* y = nullptr;

  auto shape_only = [&](const Shape& out_shape) {
    Value& x = ctx.In(0);
    if (Numel(out_shape) != x.numel()) ctx.Fail("cannot reshape " + ShapeStr(x.shape) + " to " + ShapeStr(out_shape));
    y = m.NewValue(out_name, out_shape, x.is_int, ctx.where);
    if (x.is_int) {  // only constants are integer
      y->i = x.i;
      y->is_const = true;
      return;
    }
    s.op = Op::kCopy;
    s.a = x.f.data();
    s.n = x.numel();
    data_inputs.push_back(&x);
  };

  if (op == "Identity") {
    ctx.NeedInputs(1, 1);
    shape_only(ctx.In(0).shape);
  } else if (op == "Flatten") {
    ctx.NeedInputs(1, 1);
    const Shape& in = ctx.In(0).shape;
    const int64_t r = static_cast<int64_t>(in.size());
    int64_t axis = ctx.AttrInt("axis", 1);
    if (axis < -r || axis > r) ctx.Fail("axis " + std::to_string(axis) + " out of range");
    if (axis < 0) axis += r;
    int64_t d0 = 1, d1 = 1;
    for (int64_t k = 0; k < r; ++k) (k < axis ? d0 : d1) *= in[k];
    shape_only({d0, d1});
  } else if (op == "Reshape") {
    ctx.NeedInputs(2, 2);
    const Shape& in = ctx.In(0).shape;
    const auto& target = ctx.IntConstIn(1);
    if (ctx.In(1).shape.size() != 1) ctx.Fail("shape input must be 1-D");
    const bool allowzero = ctx.AttrInt("allowzero", 0) != 0;
    Shape out(target.begin(), target.end());
    int infer = -1;
    int64_t known = 1;
    for (size_t k = 0; k < out.size(); ++k) {
      if (out[k] == 0 && !allowzero) {
        if (k >= in.size()) ctx.Fail("shape has 0 at axis " + std::to_string(k) + " beyond the input rank");
        out[k] = in[k];
      }
      if (out[k] == -1) {
        if (infer >= 0) ctx.Fail("shape has more than one -1");
        infer = static_cast<int>(k);
      } else if (out[k] < 0) {
        ctx.Fail("invalid shape value " + std::to_string(out[k]));
      } else {
        if (out[k] > 0 && known > kMaxTotalElements / out[k]) ctx.Fail("shape too large");
        known *= out[k];
      }
    }
    const int64_t n = ctx.In(0).numel();
    if (infer >= 0) {
      if (known == 0 || n % known != 0) ctx.Fail("cannot infer -1 reshaping " + ShapeStr(in) + " to " + ShapeStr(Shape(target.begin(), target.end())));
      out[infer] = n / known;
    }
    shape_only(out);
  } else if (op == "Squeeze" || op == "Unsqueeze") {
    ctx.NeedInputs(1, 2);
    std::vector<int64_t> axes;
    const bool have_axes = ctx.Has(1) ? (axes = ctx.IntConstIn(1), true) : ctx.AttrInts("axes", axes);
    const Shape& in = ctx.In(0).shape;
    Shape out;
    if (op == "Squeeze") {
      const int64_t r = static_cast<int64_t>(in.size());
      std::vector<bool> drop(r, false);
      if (!have_axes) {
        for (int64_t k = 0; k < r; ++k) drop[k] = in[k] == 1;
      }
      for (int64_t a : axes) {
        const int64_t k = ctx.Axis(a, r, "axis");
        if (in[k] != 1) ctx.Fail("cannot squeeze axis " + std::to_string(a) + " of shape " + ShapeStr(in));
        drop[k] = true;
      }
      for (int64_t k = 0; k < r; ++k) {
        if (!drop[k]) out.push_back(in[k]);
      }
    } else {
      if (!have_axes || axes.empty()) ctx.Fail("Unsqueeze needs axes");
      const int64_t r = static_cast<int64_t>(in.size() + axes.size());
      if (r > kMaxRank) ctx.Fail("rank too large");
      std::vector<bool> ins(r, false);
      for (int64_t a : axes) {
        const int64_t k = ctx.Axis(a, r, "axis");
        if (ins[k]) ctx.Fail("duplicate axis " + std::to_string(a));
        ins[k] = true;
      }
      size_t src = 0;
      for (int64_t k = 0; k < r; ++k) out.push_back(ins[k] ? 1 : in[src++]);
    }
    shape_only(out);
  } else if (op == "Add" || op == "Sub" || op == "Mul" || op == "Div") {
    ctx.NeedInputs(2, 2);
    Value& a = ctx.FloatIn(0);
    Value& b = ctx.FloatIn(1);
    const Shape out = BroadcastShape(ctx, a.shape, b.shape);
    y = m.NewValue(out_name, out, false, ctx.where);
    s.op = op == "Add" ? Op::kAdd : op == "Sub" ? Op::kSub : op == "Mul" ? Op::kMul : Op::kDiv;
    s.a = a.f.data();
    s.b = b.f.data();
    s.n = Numel(out);
    if (a.shape == out && b.shape == out) {
      s.bcast = Bcast::kSame;
    } else if (b.numel() == 1 && a.numel() == s.n) {
      s.bcast = Bcast::kScalarB;
    } else if (a.numel() == 1 && b.numel() == s.n) {
      s.bcast = Bcast::kScalarA;
    } else if (a.numel() == s.n && b.numel() == s.n) {
      s.bcast = Bcast::kSame;  // same elements, only leading 1s differ
    } else {
      s.bcast = Bcast::kIndexed;
      s.idx_a = BroadcastIndex(a.shape, out);
      s.idx_b = BroadcastIndex(b.shape, out);
    }
    data_inputs = {&a, &b};
  } else if (op == "Relu" || op == "Elu" || op == "LeakyRelu" || op == "Tanh" || op == "Sigmoid" || op == "Clip" ||
             op == "Neg") {
    ctx.NeedInputs(1, op == "Clip" ? 3 : 1);
    Value& x = ctx.FloatIn(0);
    y = m.NewValue(out_name, x.shape, false, ctx.where);
    s.a = x.f.data();
    s.n = x.numel();
    data_inputs = {&x};
    if (op == "Relu") s.op = Op::kRelu;
    if (op == "Neg") s.op = Op::kNeg;
    if (op == "Tanh") s.op = Op::kTanh;
    if (op == "Sigmoid") s.op = Op::kSigmoid;
    if (op == "Elu") {
      s.op = Op::kElu;
      s.p0 = ctx.AttrFloat("alpha", 1.0f);
    }
    if (op == "LeakyRelu") {
      s.op = Op::kLeakyRelu;
      s.p0 = ctx.AttrFloat("alpha", 0.01f);
    }
    if (op == "Clip") {
      s.op = Op::kClip;
      s.p0 = ctx.AttrFloat("min", -std::numeric_limits<float>::infinity());
      s.p1 = ctx.AttrFloat("max", std::numeric_limits<float>::infinity());
      for (int k = 1; k <= 2; ++k) {
        if (!ctx.Has(k)) continue;
        Value& bound = ctx.FloatIn(k);
        if (!bound.is_const || bound.numel() != 1) ctx.Fail("min and max must be constant scalars");
        (k == 1 ? s.p0 : s.p1) = bound.f[0];
      }
    }
  } else if (op == "Gemm") {
    ctx.NeedInputs(2, 3);
    Value& a = ctx.FloatIn(0);
    Value& b = ctx.FloatIn(1);
    if (a.shape.size() != 2 || b.shape.size() != 2) ctx.Fail("A and B must be 2-D, got " + ShapeStr(a.shape) + " and " + ShapeStr(b.shape));
    s.trans_a = ctx.AttrInt("transA", 0) != 0;
    s.trans_b = ctx.AttrInt("transB", 0) != 0;
    s.alpha = ctx.AttrFloat("alpha", 1.0f);
    const float beta = ctx.AttrFloat("beta", 1.0f);
    const int64_t mm = s.trans_a ? a.shape[1] : a.shape[0];
    const int64_t k = s.trans_a ? a.shape[0] : a.shape[1];
    const int64_t kb = s.trans_b ? b.shape[1] : b.shape[0];
    const int64_t nn = s.trans_b ? b.shape[0] : b.shape[1];
    if (k != kb) ctx.Fail("inner dimensions differ: A " + ShapeStr(a.shape) + ", B " + ShapeStr(b.shape));
    s.op = Op::kGemm;
    s.rows_m = mm;
    s.cols_n = nn;
    s.inner_k = k;
    s.a = a.f.data();
    data_inputs = {&a, &b};
    if (s.trans_a) s.scratch_a.assign(mm * k, 0.0f);
    if (b.is_const) {
      if (s.trans_b) {
        s.w = b.f;
      } else {
        s.w.assign(nn * k, 0.0f);
        Transpose(b.f.data(), k, nn, s.w.data());
      }
    } else {
      s.b = b.f.data();
      if (!s.trans_b) s.scratch_w.assign(nn * k, 0.0f);
    }
    const Shape out{mm, nn};
    if (ctx.Has(2)) {
      Value& c = ctx.FloatIn(2);
      if (BroadcastShape(ctx, c.shape, out) != out) ctx.Fail("C " + ShapeStr(c.shape) + " does not broadcast to " + ShapeStr(out));
      s.has_bias = true;
      s.bias.assign(mm * nn, 0.0f);
      s.p0 = beta;
      if (c.is_const) {
        const auto idx = BroadcastIndex(c.shape, out);
        for (int64_t j = 0; j < mm * nn; ++j) s.bias[j] = beta * c.f[idx[j]];
      } else {
        s.c = c.f.data();
        s.idx_c = BroadcastIndex(c.shape, out);
        data_inputs.push_back(&c);
      }
    }
    y = m.NewValue(out_name, out, false, ctx.where);
    s.n = mm * nn;
  } else if (op == "MatMul") {
    ctx.NeedInputs(2, 2);
    Value& a = ctx.FloatIn(0);
    Value& b = ctx.FloatIn(1);
    if (a.shape.empty() || b.shape.empty()) ctx.Fail("MatMul of a scalar");
    Shape as = a.shape, bs = b.shape;
    const bool a_vec = as.size() == 1, b_vec = bs.size() == 1;
    if (a_vec) as.insert(as.begin(), 1);
    if (b_vec) bs.push_back(1);
    const int64_t mm = as[as.size() - 2], k = as.back(), kb = bs[bs.size() - 2], nn = bs.back();
    if (k != kb) ctx.Fail("inner dimensions differ: " + ShapeStr(a.shape) + " x " + ShapeStr(b.shape));
    const Shape a_batch(as.begin(), as.end() - 2), b_batch(bs.begin(), bs.end() - 2);
    const Shape batch = BroadcastShape(ctx, a_batch, b_batch);
    Shape out = batch;
    if (!a_vec) out.push_back(mm);
    if (!b_vec) out.push_back(nn);
    s.rows_m = mm;
    s.cols_n = nn;
    s.inner_k = k;
    s.a = a.f.data();
    data_inputs = {&a, &b};
    if (b.is_const && b_batch.empty()) {
      // A's batch and M rows collapse into one [rows, K] block: one GEMV per row.
      s.op = Op::kMatMulFast;
      s.rows_m = Numel(batch) * mm;
      s.w.assign(nn * k, 0.0f);
      Transpose(b.f.data(), k, nn, s.w.data());
    } else {
      s.op = Op::kMatMulNaive;
      s.b = b.f.data();
      const auto ia = BroadcastIndex(a_batch, batch);
      const auto ib = BroadcastIndex(b_batch, batch);
      for (size_t j = 0; j < ia.size(); ++j) {
        s.a_off.push_back(int64_t(ia[j]) * mm * k);
        s.b_off.push_back(int64_t(ib[j]) * k * nn);
      }
    }
    y = m.NewValue(out_name, out, false, ctx.where);
    s.n = Numel(out);
  } else if (op == "Concat") {
    if (node.input_size() < 1) ctx.Fail("no inputs");
    const Value& first = ctx.In(0);
    const int64_t r = static_cast<int64_t>(first.shape.size());
    if (r == 0) ctx.Fail("cannot concatenate scalars");
    const auto* axis_attr = ctx.Attr("axis");
    if (axis_attr == nullptr) ctx.Fail("missing attribute axis");
    const int64_t axis = ctx.Axis(ctx.AttrInt("axis", 0), r, "axis");
    Shape out = first.shape;
    out[axis] = 0;
    int64_t outer = 1;
    for (int64_t k = 0; k < axis; ++k) outer *= first.shape[k];
    for (int idx = 0; idx < node.input_size(); ++idx) {
      Value& v = ctx.FloatIn(idx);
      if (static_cast<int64_t>(v.shape.size()) != r) ctx.Fail("inputs have different ranks");
      for (int64_t k = 0; k < r; ++k) {
        if (k != axis && v.shape[k] != first.shape[k]) ctx.Fail("shapes " + ShapeStr(first.shape) + " and " + ShapeStr(v.shape) + " differ off the axis");
      }
      out[axis] += v.shape[axis];
      s.srcs.push_back(v.f.data());
      s.src_inner.push_back(outer == 0 ? 0 : v.numel() / outer);
      data_inputs.push_back(&v);
    }
    s.op = Op::kConcat;
    s.outer = outer;
    y = m.NewValue(out_name, out, false, ctx.where);
    s.n = Numel(out);
  }

  if (y == nullptr) ctx.Fail("internal: no output");
  if (y->is_const) return;
  s.y = y->f.data();
  bool all_const = true;
  for (Value* v : data_inputs) all_const = all_const && v->is_const;
  if (all_const) {
    Execute(s);
    y->is_const = true;
    return;
  }
  m.steps.push_back(std::move(s));
}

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
  for (const auto& o : proto.opset_import()) default_domain = default_domain || o.domain().empty() || o.domain() == "ai.onnx";
  if (!default_domain) m.Fail("model imports no ai.onnx opset");

  for (int t = 0; t < g.initializer_size(); ++t) {
    const auto& init = g.initializer(t);
    m.AddTensor(init, init.name(), "initializer '" + init.name() + "'");
  }
  std::vector<const onnx::ValueInfoProto*> inputs;
  for (const auto& in : g.input()) {
    if (!m.by_name.count(in.name())) inputs.push_back(&in);
  }
  if (inputs.size() != 1) m.Fail("expected one graph input, got " + std::to_string(inputs.size()));
  const onnx::ValueInfoProto& in = *inputs[0];
  if (in.name() != expected.input_name) m.Fail("input name is '" + in.name() + "', expected '" + expected.input_name + "'");
  if (!in.type().has_tensor_type() || in.type().tensor_type().elem_type() != onnx::TensorProto::FLOAT) {
    m.Fail("input '" + in.name() + "' is not a float32 tensor");
  }
  const auto& in_shape = in.type().tensor_type().shape();
  const int rank = in_shape.dim_size();
  if (rank < 1 || rank > 2) m.Fail("input '" + in.name() + "' must be [batch, " + std::to_string(expected.input_dim) + "], got rank " + std::to_string(rank));
  const auto& last = in_shape.dim(rank - 1);
  if (!last.has_dim_value() || last.dim_value() != expected.input_dim) {
    m.Fail("input '" + in.name() + "' has dim " + (last.has_dim_value() ? std::to_string(last.dim_value()) : "'" + last.dim_param() + "'") +
           ", expected " + std::to_string(expected.input_dim));
  }
  if (rank == 2 && in_shape.dim(0).has_dim_value() && in_shape.dim(0).dim_value() != 1) {
    m.Fail("input '" + in.name() + "' batch dim is " + std::to_string(in_shape.dim(0).dim_value()) + ", expected 1 or symbolic");
  }
  m.input = m.NewValue(in.name(), rank == 2 ? Shape{1, expected.input_dim} : Shape{expected.input_dim}, false, "input");

  if (g.output_size() != 1) m.Fail("expected one graph output, got " + std::to_string(g.output_size()));
  const auto& out = g.output(0);
  if (out.name() != expected.output_name) m.Fail("output name is '" + out.name() + "', expected '" + expected.output_name + "'");

  for (int k = 0; k < g.node_size(); ++k) {
    model->op_types_.push_back(g.node(k).op_type());
    PrepareNode(m, g.node(k), k);
  }
  auto it = m.by_name.find(out.name());
  if (it == m.by_name.end()) m.Fail("output '" + out.name() + "' is not computed by the graph");
  m.output = it->second;
  if (m.output->is_int) m.Fail("output '" + out.name() + "' is not float32");
  if (m.output->numel() != expected.output_dim) {
    m.Fail("output '" + out.name() + "' has shape " + ShapeStr(m.output->shape) + ", expected " + std::to_string(expected.output_dim) + " values");
  }
  if (out.type().has_tensor_type() && out.type().tensor_type().has_shape()) {
    const auto& os = out.type().tensor_type().shape();
    if (os.dim_size() > 0) {
      const auto& d = os.dim(os.dim_size() - 1);
      if (d.has_dim_value() && d.dim_value() != expected.output_dim) {
        m.Fail("output '" + out.name() + "' declares dim " + std::to_string(d.dim_value()) + ", expected " + std::to_string(expected.output_dim));
      }
    }
  }
  return model;
}

void OnnxModel::Run(const float* input, float* output) {
  Impl& m = *impl_;
  std::memcpy(m.input->f.data(), input, sizeof(float) * io_.input_dim);
  for (Step& s : m.steps) Execute(s);
  std::memcpy(output, m.output->f.data(), sizeof(float) * io_.output_dim);
}

}  // namespace g1::policy
