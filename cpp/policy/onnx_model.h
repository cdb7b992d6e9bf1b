// A small ONNX evaluator for MLP policies: libonnx's protobuf for parsing, Eigen for math.
//
// Supported operators (float32 only, shapes known at load): Gemm, MatMul, Add, Sub, Mul, Div,
// Relu, Elu, LeakyRelu, Tanh, Sigmoid, Identity, Flatten, Reshape, Concat, Clip, Constant,
// Squeeze, Unsqueeze (shape/axes inputs must be constants), and Neg (torch emits it for `-x`),
// with numpy broadcasting.
// Anything else is rejected at load with the operator's name. Initializers are read from
// raw_data or float_data (int64 shape tensors from raw_data or int64_data).
//
// The model has one float input [1, input_dim] (or [input_dim]) and one output [1, output_dim];
// the batch dimension may be symbolic. All intermediate buffers are sized at load; Run()
// never allocates.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace g1::policy {

// The operator types OnnxModel evaluates: the table in onnx_ops.cc, in its order (docs/bundle.md
// lists the same).
const std::vector<std::string>& SupportedOperators();

struct OnnxIo {
  std::string input_name;   // e.g. "obs"
  std::string output_name;  // e.g. "actions"
  int input_dim = 0;
  int output_dim = 0;
};

class OnnxModel {
 public:
  // Parses bytes (the content of an .onnx file) and checks the I/O against expected.
  // label prefixes every error message (e.g. "policy.onnx"). Throws g1::common::BundleError.
  static std::unique_ptr<OnnxModel> FromBytes(const std::string& bytes, const OnnxIo& expected,
                                              const std::string& label);
  // Reads path and calls FromBytes with label = the file's base name.
  static std::unique_ptr<OnnxModel> FromFile(const std::string& path, const OnnxIo& expected);

  ~OnnxModel();

  // input: [input_dim], output: [output_dim]. No allocation.
  void Run(const float* input, float* output);

  int input_dim() const { return io_.input_dim; }
  int output_dim() const { return io_.output_dim; }
  // Operator types in graph order (for tests and diagnostics).
  const std::vector<std::string>& op_types() const { return op_types_; }

  struct Impl;

 private:
  OnnxModel();
  OnnxIo io_;
  std::vector<std::string> op_types_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace g1::policy
