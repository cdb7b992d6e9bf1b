// The operator table of OnnxModel: for each supported ONNX operator a prepare handler that
// checks the node's inputs and attributes, creates its output value and fills its Step; and the
// kernels that evaluate a Step.
#include "onnx_ops.h"

#include <algorithm>
#include <cstring>
#include <limits>

#include <Eigen/Core>

namespace g1::policy {
namespace internal {

std::string ShapeStr(const Shape& s) {
  std::string out = "[";
  for (size_t i = 0; i < s.size(); ++i) out += (i ? ", " : "") + std::to_string(s[i]);
  return out + "]";
}

int64_t Numel(const Shape& s) {
  int64_t n = 1;
  for (int64_t d : s) n *= d;
  return n;
}

namespace {

using RowMajorMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

void Transpose(const float* src, int64_t rows, int64_t cols, float* dst) {
  for (int64_t r = 0; r < rows; ++r) {
    for (int64_t c = 0; c < cols; ++c) dst[c * rows + r] = src[r * cols + c];
  }
}

// y[m, :] = alpha * W[N, K] x[m, :] (+ bias[m, :])
void RowGemv(const float* w, const float* x, float* y, int64_t m_rows, int64_t n, int64_t k,
             float alpha, const float* bias) {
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

// Y = alpha op(A) op(B) + beta C, as W = op(B) [N, K] applied to each row of op(A).
void RunGemm(Step& s) {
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
}

// Batched [M, K] x [K, N] with A and B offsets per output batch.
void RunMatMulNaive(const Step& s) {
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
}

// x > 0 ? x : alpha (exp(x) - 1), vectorized exp
void RunElu(const Step& s) {
  Eigen::Map<const Eigen::ArrayXf> x(s.a, s.n);
  Eigen::Map<Eigen::ArrayXf> y(s.y, s.n);
  y = (x > 0.0f).select(x, s.p0 * (x.exp() - 1.0f));
}

void RunTanh(const Step& s) {
  Eigen::Map<Eigen::ArrayXf> y(s.y, s.n);
  y = Eigen::Map<const Eigen::ArrayXf>(s.a, s.n).tanh();
}

// 1 / (1 + exp(-x)); exp overflow gives 1 / inf = 0
void RunSigmoid(const Step& s) {
  Eigen::Map<Eigen::ArrayXf> y(s.y, s.n);
  y = (1.0f + (-Eigen::Map<const Eigen::ArrayXf>(s.a, s.n)).exp()).inverse();
}

void RunConcat(const Step& s) {
  float* y = s.y;
  for (int64_t o = 0; o < s.outer; ++o) {
    for (size_t k = 0; k < s.srcs.size(); ++k) {
      const int64_t len = s.src_inner[k];
      std::memcpy(y, s.srcs[k] + o * len, sizeof(float) * len);
      y += len;
    }
  }
}

}  // namespace

void Execute(Step& s) {
  switch (s.op) {
    case Op::kCopy:
      if (s.y != s.a) std::memcpy(s.y, s.a, sizeof(float) * s.n);
      break;
    case Op::kGemm: RunGemm(s); break;
    case Op::kMatMulFast:
      RowGemv(s.w.data(), s.a, s.y, s.rows_m, s.cols_n, s.inner_k, 1.0f, nullptr);
      break;
    case Op::kMatMulNaive: RunMatMulNaive(s); break;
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
    case Op::kElu: RunElu(s); break;
    case Op::kLeakyRelu:
      for (int64_t j = 0; j < s.n; ++j) s.y[j] = s.a[j] >= 0.0f ? s.a[j] : s.p0 * s.a[j];
      break;
    case Op::kTanh: RunTanh(s); break;
    case Op::kSigmoid: RunSigmoid(s); break;
    case Op::kClip:
      for (int64_t j = 0; j < s.n; ++j) s.y[j] = std::min(std::max(s.a[j], s.p0), s.p1);
      break;
    case Op::kConcat: RunConcat(s); break;
  }
}

namespace {

// The node being prepared. A handler reads its inputs and attributes through these helpers,
// creates the output with NewOutput and, for an operator evaluated at run time, fills step and
// data_inputs (the step is computed at load instead when every data input is constant).
struct NodeCtx {
  NodeCtx(OnnxModel::Impl& model, const onnx::NodeProto& n, int index)
      : m(model),
        node(n),
        where("node " + std::to_string(index) + (n.name().empty() ? "" : " '" + n.name() + "'") +
              " (" + n.op_type() + ")") {}

  OnnxModel::Impl& m;
  const onnx::NodeProto& node;
  std::string where;  // "node 3 'name' (Gemm)": the prefix of every message
  Step step;
  std::vector<Value*> data_inputs;
  Value* y = nullptr;

  [[noreturn]] void Fail(const std::string& msg) const { m.Fail(where + ": " + msg); }

  bool Has(int idx) const { return idx < node.input_size() && !node.input(idx).empty(); }

  Value& In(int idx) const {
    if (!Has(idx)) Fail("missing input " + std::to_string(idx));
    auto it = m.by_name.find(node.input(idx));
    if (it == m.by_name.end()) {
      Fail("input '" + node.input(idx) + "' is not defined before this node");
    }
    return *it->second;
  }

  Value& FloatIn(int idx) const {
    Value& v = In(idx);
    if (v.is_int) {
      Fail("integer tensor '" + node.input(idx) + "' as a data input is not supported");
    }
    return v;
  }

  const std::vector<int64_t>& IntConstIn(int idx) const {
    Value& v = In(idx);
    if (!v.is_const || !v.is_int) {
      Fail("input '" + node.input(idx) + "' must be a constant integer tensor");
    }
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

  // False when the attribute is absent.
  bool AttrInts(const std::string& name, std::vector<int64_t>& out) const {
    const auto* a = Attr(name);
    if (a == nullptr) return false;
    if (a->type() != onnx::AttributeProto::INTS) Fail("attribute " + name + " must be ints");
    out.assign(a->ints().begin(), a->ints().end());
    return true;
  }

  void NeedInputs(int lo, int hi) const {
    if (node.input_size() < lo || node.input_size() > hi) {
      Fail("expected " + std::to_string(lo) + (lo == hi ? "" : ".." + std::to_string(hi)) +
           " inputs, got " + std::to_string(node.input_size()));
    }
  }

  // axis in [-rank, rank) -> [0, rank)
  int64_t Axis(int64_t axis, int64_t rank, const std::string& what) const {
    if (axis < -rank || axis >= rank) {
      Fail(what + " " + std::to_string(axis) + " out of range for rank " + std::to_string(rank));
    }
    return axis < 0 ? axis + rank : axis;
  }

  Value* NewOutput(const Shape& shape, bool is_int) {
    y = m.NewValue(node.output(0), shape, is_int, where);
    return y;
  }
};

// numpy broadcasting of two shapes.
Shape BroadcastShape(const NodeCtx& ctx, const Shape& a, const Shape& b) {
  const size_t r = std::max(a.size(), b.size());
  Shape out(r);
  for (size_t k = 0; k < r; ++k) {
    const int64_t da = k < r - a.size() ? 1 : a[k - (r - a.size())];
    const int64_t db = k < r - b.size() ? 1 : b[k - (r - b.size())];
    if (da != db && da != 1 && db != 1) {
      ctx.Fail("shapes " + ShapeStr(a) + " and " + ShapeStr(b) + " do not broadcast");
    }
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
  std::vector<int32_t> idx(Numel(out));
  std::vector<int64_t> pos(r, 0);
  for (size_t j = 0; j < idx.size(); ++j) {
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

// Constant: value (a tensor), value_float(s) or value_int(s).
void PrepareConstant(NodeCtx& ctx) {
  ctx.NeedInputs(0, 0);
  if (ctx.node.attribute_size() != 1) ctx.Fail("expected exactly one attribute");
  const auto& a = ctx.node.attribute(0);
  const std::string& name = a.name();
  if (name == "value") {
    if (a.type() != onnx::AttributeProto::TENSOR) ctx.Fail("attribute value must be a tensor");
    ctx.y = ctx.m.AddTensor(a.t(), ctx.node.output(0), ctx.where);
  } else if (name == "value_float" || name == "value_floats") {
    const bool one = name == "value_float";
    if (a.type() != (one ? onnx::AttributeProto::FLOAT : onnx::AttributeProto::FLOATS)) {
      ctx.Fail("attribute " + name + " has the wrong type");
    }
    Value* v = ctx.NewOutput(one ? Shape{} : Shape{int64_t{a.floats_size()}}, false);
    if (one) {
      v->f[0] = a.f();
    } else {
      std::copy(a.floats().begin(), a.floats().end(), v->f.begin());
    }
  } else if (name == "value_int" || name == "value_ints") {
    const bool one = name == "value_int";
    if (a.type() != (one ? onnx::AttributeProto::INT : onnx::AttributeProto::INTS)) {
      ctx.Fail("attribute " + name + " has the wrong type");
    }
    Value* v = ctx.NewOutput(one ? Shape{} : Shape{int64_t{a.ints_size()}}, true);
    if (one) {
      v->i[0] = a.i();
    } else {
      std::copy(a.ints().begin(), a.ints().end(), v->i.begin());
    }
  } else {
    ctx.Fail("attribute " + name + " is not supported");
  }
  ctx.y->is_const = true;
}

// Identity, Flatten, Reshape, Squeeze, Unsqueeze: input 0's data under out_shape.
void ShapeOnly(NodeCtx& ctx, const Shape& out_shape) {
  Value& x = ctx.In(0);
  if (Numel(out_shape) != x.numel()) {
    ctx.Fail("cannot reshape " + ShapeStr(x.shape) + " to " + ShapeStr(out_shape));
  }
  Value* y = ctx.NewOutput(out_shape, x.is_int);
  if (x.is_int) {  // only constants are integer
    y->i = x.i;
    y->is_const = true;
    return;
  }
  ctx.step.op = Op::kCopy;
  ctx.step.a = x.f.data();
  ctx.step.n = x.numel();
  ctx.data_inputs.push_back(&x);
}

void PrepareIdentity(NodeCtx& ctx) {
  ctx.NeedInputs(1, 1);
  ShapeOnly(ctx, ctx.In(0).shape);
}

// [d0 ... dr) -> [d0 * ... * d(axis-1), d(axis) * ... * d(r-1)]
void PrepareFlatten(NodeCtx& ctx) {
  ctx.NeedInputs(1, 1);
  const Shape& in = ctx.In(0).shape;
  const int64_t r = static_cast<int64_t>(in.size());
  int64_t axis = ctx.AttrInt("axis", 1);
  if (axis < -r || axis > r) ctx.Fail("axis " + std::to_string(axis) + " out of range");
  if (axis < 0) axis += r;
  int64_t d0 = 1, d1 = 1;
  for (int64_t k = 0; k < r; ++k) (k < axis ? d0 : d1) *= in[k];
  ShapeOnly(ctx, {d0, d1});
}

// Target shape from a constant input: 0 copies the input's dim (unless allowzero), one -1 is
// inferred.
void PrepareReshape(NodeCtx& ctx) {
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
      if (k >= in.size()) {
        ctx.Fail("shape has 0 at axis " + std::to_string(k) + " beyond the input rank");
      }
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
    if (known == 0 || n % known != 0) {
      ctx.Fail("cannot infer -1 reshaping " + ShapeStr(in) + " to " +
               ShapeStr(Shape(target.begin(), target.end())));
    }
    out[infer] = n / known;
  }
  ShapeOnly(ctx, out);
}

// Squeeze / Unsqueeze axes: a constant input 1 (opset >= 13) or the axes attribute. False when
// neither is given.
bool ReadAxes(const NodeCtx& ctx, std::vector<int64_t>& axes) {
  ctx.NeedInputs(1, 2);
  if (ctx.Has(1)) {
    axes = ctx.IntConstIn(1);
    return true;
  }
  return ctx.AttrInts("axes", axes);
}

// Drops the given size-1 axes, or every size-1 axis when none are given.
void PrepareSqueeze(NodeCtx& ctx) {
  std::vector<int64_t> axes;
  const bool have_axes = ReadAxes(ctx, axes);
  const Shape& in = ctx.In(0).shape;
  const int64_t r = static_cast<int64_t>(in.size());
  std::vector<bool> drop(r, false);
  if (!have_axes) {
    for (int64_t k = 0; k < r; ++k) drop[k] = in[k] == 1;
  }
  for (int64_t a : axes) {
    const int64_t k = ctx.Axis(a, r, "axis");
    if (in[k] != 1) {
      ctx.Fail("cannot squeeze axis " + std::to_string(a) + " of shape " + ShapeStr(in));
    }
    drop[k] = true;
  }
  Shape out;
  for (int64_t k = 0; k < r; ++k) {
    if (!drop[k]) out.push_back(in[k]);
  }
  ShapeOnly(ctx, out);
}

// Inserts size-1 axes at the given positions of the output.
void PrepareUnsqueeze(NodeCtx& ctx) {
  std::vector<int64_t> axes;
  const bool have_axes = ReadAxes(ctx, axes);
  const Shape& in = ctx.In(0).shape;
  if (!have_axes || axes.empty()) ctx.Fail("Unsqueeze needs axes");
  const int64_t r = static_cast<int64_t>(in.size() + axes.size());
  if (r > kMaxRank) ctx.Fail("rank too large");
  std::vector<bool> ins(r, false);
  for (int64_t a : axes) {
    const int64_t k = ctx.Axis(a, r, "axis");
    if (ins[k]) ctx.Fail("duplicate axis " + std::to_string(a));
    ins[k] = true;
  }
  Shape out;
  size_t src = 0;
  for (int64_t k = 0; k < r; ++k) out.push_back(ins[k] ? 1 : in[src++]);
  ShapeOnly(ctx, out);
}

// Add, Sub, Mul, Div with numpy broadcasting.
template <Op kOp>
void PrepareBinary(NodeCtx& ctx) {
  ctx.NeedInputs(2, 2);
  Value& a = ctx.FloatIn(0);
  Value& b = ctx.FloatIn(1);
  const Shape out = BroadcastShape(ctx, a.shape, b.shape);
  ctx.NewOutput(out, false);
  Step& s = ctx.step;
  s.op = kOp;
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
  ctx.data_inputs = {&a, &b};
}

// The common part of the elementwise one-input operators: output shaped like input 0.
void UnaryStep(NodeCtx& ctx, Op op, int max_inputs) {
  ctx.NeedInputs(1, max_inputs);
  Value& x = ctx.FloatIn(0);
  ctx.NewOutput(x.shape, false);
  ctx.step.op = op;
  ctx.step.a = x.f.data();
  ctx.step.n = x.numel();
  ctx.data_inputs = {&x};
}

// Relu, Neg, Tanh, Sigmoid: no attributes.
template <Op kOp>
void PrepareUnary(NodeCtx& ctx) {
  UnaryStep(ctx, kOp, 1);
}

void PrepareElu(NodeCtx& ctx) {
  UnaryStep(ctx, Op::kElu, 1);
  ctx.step.p0 = ctx.AttrFloat("alpha", 1.0f);
}

void PrepareLeakyRelu(NodeCtx& ctx) {
  UnaryStep(ctx, Op::kLeakyRelu, 1);
  ctx.step.p0 = ctx.AttrFloat("alpha", 0.01f);
}

// Bounds from the min/max attributes (opset < 11) or constant scalar inputs 1 and 2.
void PrepareClip(NodeCtx& ctx) {
  UnaryStep(ctx, Op::kClip, 3);
  Step& s = ctx.step;
  s.p0 = ctx.AttrFloat("min", -std::numeric_limits<float>::infinity());
  s.p1 = ctx.AttrFloat("max", std::numeric_limits<float>::infinity());
  for (int k = 1; k <= 2; ++k) {
    if (!ctx.Has(k)) continue;
    Value& bound = ctx.FloatIn(k);
    if (!bound.is_const || bound.numel() != 1) ctx.Fail("min and max must be constant scalars");
    (k == 1 ? s.p0 : s.p1) = bound.f[0];
  }
}

// Gemm's C: beta * C broadcast to out, precomputed when C is constant.
void SetGemmBias(NodeCtx& ctx, const Shape& out, float beta) {
  Value& c = ctx.FloatIn(2);
  if (BroadcastShape(ctx, c.shape, out) != out) {
    ctx.Fail("C " + ShapeStr(c.shape) + " does not broadcast to " + ShapeStr(out));
  }
  Step& s = ctx.step;
  const int64_t mn = Numel(out);
  s.has_bias = true;
  s.bias.assign(mn, 0.0f);
  s.p0 = beta;
  if (c.is_const) {
    const auto idx = BroadcastIndex(c.shape, out);
    for (int64_t j = 0; j < mn; ++j) s.bias[j] = beta * c.f[idx[j]];
  } else {
    s.c = c.f.data();
    s.idx_c = BroadcastIndex(c.shape, out);
    ctx.data_inputs.push_back(&c);
  }
}

// Y [M, N] = alpha op(A) op(B) + beta C (transA, transB, alpha, beta attributes).
void PrepareGemm(NodeCtx& ctx) {
  ctx.NeedInputs(2, 3);
  Value& a = ctx.FloatIn(0);
  Value& b = ctx.FloatIn(1);
  if (a.shape.size() != 2 || b.shape.size() != 2) {
    ctx.Fail("A and B must be 2-D, got " + ShapeStr(a.shape) + " and " + ShapeStr(b.shape));
  }
  Step& s = ctx.step;
  s.trans_a = ctx.AttrInt("transA", 0) != 0;
  s.trans_b = ctx.AttrInt("transB", 0) != 0;
  s.alpha = ctx.AttrFloat("alpha", 1.0f);
  const float beta = ctx.AttrFloat("beta", 1.0f);
  const int64_t mm = s.trans_a ? a.shape[1] : a.shape[0];
  const int64_t k = s.trans_a ? a.shape[0] : a.shape[1];
  const int64_t kb = s.trans_b ? b.shape[1] : b.shape[0];
  const int64_t nn = s.trans_b ? b.shape[0] : b.shape[1];
  if (k != kb) {
    ctx.Fail("inner dimensions differ: A " + ShapeStr(a.shape) + ", B " + ShapeStr(b.shape));
  }
  s.op = Op::kGemm;
  s.rows_m = mm;
  s.cols_n = nn;
  s.inner_k = k;
  s.a = a.f.data();
  ctx.data_inputs = {&a, &b};
  if (s.trans_a) s.scratch_a.assign(mm * k, 0.0f);
  if (b.is_const) {  // W = op(B) as [N, K], once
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
  if (ctx.Has(2)) SetGemmBias(ctx, out, beta);
  ctx.NewOutput(out, false);
  s.n = mm * nn;
}

// numpy matmul: 1-D operands get a dimension of 1 (removed from the output), batch dims broadcast.
void PrepareMatMul(NodeCtx& ctx) {
  ctx.NeedInputs(2, 2);
  Value& a = ctx.FloatIn(0);
  Value& b = ctx.FloatIn(1);
  if (a.shape.empty() || b.shape.empty()) ctx.Fail("MatMul of a scalar");
  Shape as = a.shape, bs = b.shape;
  const bool a_vec = as.size() == 1, b_vec = bs.size() == 1;
  if (a_vec) as.insert(as.begin(), 1);
  if (b_vec) bs.push_back(1);
  const int64_t mm = as[as.size() - 2], k = as.back(), kb = bs[bs.size() - 2], nn = bs.back();
  if (k != kb) {
    ctx.Fail("inner dimensions differ: " + ShapeStr(a.shape) + " x " + ShapeStr(b.shape));
  }
  const Shape a_batch(as.begin(), as.end() - 2), b_batch(bs.begin(), bs.end() - 2);
  const Shape batch = BroadcastShape(ctx, a_batch, b_batch);
  Shape out = batch;
  if (!a_vec) out.push_back(mm);
  if (!b_vec) out.push_back(nn);
  Step& s = ctx.step;
  s.rows_m = mm;
  s.cols_n = nn;
  s.inner_k = k;
  s.a = a.f.data();
  ctx.data_inputs = {&a, &b};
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
  ctx.NewOutput(out, false);
  s.n = Numel(out);
}

// Joins the inputs along the (required) axis attribute.
void PrepareConcat(NodeCtx& ctx) {
  if (ctx.node.input_size() < 1) ctx.Fail("no inputs");
  const Value& first = ctx.In(0);
  const int64_t r = static_cast<int64_t>(first.shape.size());
  if (r == 0) ctx.Fail("cannot concatenate scalars");
  if (ctx.Attr("axis") == nullptr) ctx.Fail("missing attribute axis");
  const int64_t axis = ctx.Axis(ctx.AttrInt("axis", 0), r, "axis");
  Shape out = first.shape;
  out[axis] = 0;
  int64_t outer = 1;
  for (int64_t k = 0; k < axis; ++k) outer *= first.shape[k];
  for (int idx = 0; idx < ctx.node.input_size(); ++idx) {
    Value& v = ctx.FloatIn(idx);
    if (static_cast<int64_t>(v.shape.size()) != r) ctx.Fail("inputs have different ranks");
    for (int64_t k = 0; k < r; ++k) {
      if (k != axis && v.shape[k] != first.shape[k]) {
        ctx.Fail("shapes " + ShapeStr(first.shape) + " and " + ShapeStr(v.shape) +
                 " differ off the axis");
      }
    }
    out[axis] += v.shape[axis];
    ctx.step.srcs.push_back(v.f.data());
    ctx.step.src_inner.push_back(outer == 0 ? 0 : v.numel() / outer);
    ctx.data_inputs.push_back(&v);
  }
  ctx.step.op = Op::kConcat;
  ctx.step.outer = outer;
  ctx.NewOutput(out, false);
  ctx.step.n = Numel(out);
}

using PrepareFn = void (*)(NodeCtx& ctx);

struct OpEntry {
  const char* op_type;
  PrepareFn prepare;
};

// Every operator the evaluator accepts, in the order SupportedOperators() lists them.
constexpr OpEntry kOps[] = {
    {"Gemm", PrepareGemm},
    {"MatMul", PrepareMatMul},
    {"Add", PrepareBinary<Op::kAdd>},
    {"Sub", PrepareBinary<Op::kSub>},
    {"Mul", PrepareBinary<Op::kMul>},
    {"Div", PrepareBinary<Op::kDiv>},
    {"Relu", PrepareUnary<Op::kRelu>},
    {"Elu", PrepareElu},
    {"LeakyRelu", PrepareLeakyRelu},
    {"Tanh", PrepareUnary<Op::kTanh>},
    {"Sigmoid", PrepareUnary<Op::kSigmoid>},
    {"Identity", PrepareIdentity},
    {"Flatten", PrepareFlatten},
    {"Reshape", PrepareReshape},
    {"Concat", PrepareConcat},
    {"Clip", PrepareClip},
    {"Constant", PrepareConstant},
    {"Squeeze", PrepareSqueeze},
    {"Unsqueeze", PrepareUnsqueeze},
    {"Neg", PrepareUnary<Op::kNeg>},
};

// nullptr for an operator not in kOps.
PrepareFn FindPrepare(const std::string& op_type) {
  for (const OpEntry& e : kOps) {
    if (op_type == e.op_type) return e.prepare;
  }
  return nullptr;
}

}  // namespace

void PrepareNode(OnnxModel::Impl& m, const onnx::NodeProto& node, int index) {
  const std::string& op = node.op_type();
  NodeCtx ctx(m, node, index);
  if (!(node.domain().empty() || node.domain() == "ai.onnx")) {
    m.Fail(ctx.where + ": unsupported operator " + node.domain() + ":" + op);
  }
  const PrepareFn prepare = FindPrepare(op);
  if (prepare == nullptr) m.Fail(ctx.where + ": unsupported operator " + op);
  if (node.output_size() != 1) {
    ctx.Fail("expected 1 output, got " + std::to_string(node.output_size()));
  }
  prepare(ctx);

  Value* y = ctx.y;
  if (y == nullptr) ctx.Fail("internal: no output");
  if (y->is_const) return;
  ctx.step.y = y->f.data();
  bool all_const = true;
  for (Value* v : ctx.data_inputs) all_const = all_const && v->is_const;
  if (all_const) {
    Execute(ctx.step);
    y->is_const = true;
    return;
  }
  m.steps.push_back(std::move(ctx.step));
}

}  // namespace internal

const std::vector<std::string>& SupportedOperators() {
  static const std::vector<std::string> ops = [] {
    std::vector<std::string> names;
    for (const internal::OpEntry& e : internal::kOps) names.emplace_back(e.op_type);
    return names;
  }();
  return ops;
}

}  // namespace g1::policy
