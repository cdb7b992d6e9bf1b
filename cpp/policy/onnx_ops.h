// Internals of OnnxModel, shared by onnx_model.cc (parsing, values, graph I/O checks, Run) and
// onnx_ops.cc (the operator table: one prepare handler per ONNX operator, and the kernels).
// Not part of g1_policy's API: include onnx_model.h instead.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <onnx/onnx_pb.h>

#include "onnx_model.h"

namespace g1::policy {
namespace internal {

using Shape = std::vector<int64_t>;

// Upper bound on the elements of all tensors of one model (a corrupt file must not make us
// allocate gigabytes). An MLP policy is ~1e5 parameters.
constexpr int64_t kMaxTotalElements = int64_t(1) << 26;
constexpr int kMaxRank = 8;

std::string ShapeStr(const Shape& s);  // "[1, 384]"
int64_t Numel(const Shape& s);

// One tensor of the graph. Float data, or integer data (constant shapes and axes only).
struct Value {
  Shape shape;
  bool is_const = false;
  bool is_int = false;
  std::vector<float> f;
  std::vector<int64_t> i;
  int64_t numel() const { return Numel(shape); }
};

enum class Op {
  kCopy, kGemm, kMatMulFast, kMatMulNaive, kAdd, kSub, kMul, kDiv, kNeg, kRelu, kElu, kLeakyRelu,
  kTanh, kSigmoid, kClip, kConcat
};

// How a binary elementwise step reads its inputs.
enum class Bcast { kSame, kScalarA, kScalarB, kIndexed };

// One operator as evaluated at run time: pointers into the model's values and everything the
// kernel needs, sized at load.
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
  float p0 = 0.0f, p1 = 0.0f;  // Elu/LeakyRelu alpha, Gemm beta, Clip min and max
  // Concat
  int64_t outer = 0;
  std::vector<const float*> srcs;
  std::vector<int64_t> src_inner;
};

// Computes s.y from its inputs. No allocation.
void Execute(Step& s);

}  // namespace internal

struct OnnxModel::Impl {
  std::string label;  // prefixes every error message, e.g. "policy.onnx"
  std::vector<std::unique_ptr<internal::Value>> values;
  std::map<std::string, internal::Value*> by_name;
  std::vector<internal::Step> steps;
  internal::Value* input = nullptr;
  internal::Value* output = nullptr;
  int64_t total_elements = 0;

  // Throws BundleError("<label>: <msg>").
  [[noreturn]] void Fail(const std::string& msg) const;
  // A new zero-filled value named name; where names the node or tensor in errors.
  internal::Value* NewValue(const std::string& name, const internal::Shape& shape, bool is_int,
                            const std::string& where);
  // Reads a TensorProto into a new constant value.
  internal::Value* AddTensor(const onnx::TensorProto& t, const std::string& name,
                             const std::string& where);
};

namespace internal {

// Checks node `index` of the graph against the operator table and appends its step to m.steps,
// or computes its output at load when every data input is constant. Errors name the node and
// its operator: "node 3 'name' (Gemm): ...".
void PrepareNode(OnnxModel::Impl& m, const onnx::NodeProto& node, int index);

}  // namespace internal
}  // namespace g1::policy
