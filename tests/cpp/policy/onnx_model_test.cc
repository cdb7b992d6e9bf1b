#include "onnx_model.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "bundle.h"
#include "onnx_builder.h"

namespace g1::policy {
namespace {

using testing::OnnxBuilder;

std::vector<float> Eval(const OnnxBuilder& b, int in_dim, int out_dim, const std::vector<float>& x) {
  auto model = OnnxModel::FromBytes(b.Bytes(), OnnxIo{"obs", "actions", in_dim, out_dim}, "test.onnx");
  std::vector<float> y(out_dim, NAN);
  model->Run(x.data(), y.data());
  return y;
}

std::string LoadError(const std::string& bytes, const OnnxIo& io) {
  try {
    OnnxModel::FromBytes(bytes, io, "policy.onnx");
  } catch (const common::BundleError& e) {
    return e.what();
  }
  return "";
}

const std::vector<float> kX = {1.0f, -2.0f, 0.5f, 3.0f};

TEST(OnnxModel, GemmTransBAlphaBetaMatchesHandComputed) {
  OnnxBuilder b(4, 3);
  // W [3, 4] (transB=1): y_n = 2 * sum_k W[n,k] x_k + 0.5 * c_n
  b.Init("W", {3, 4}, {1, 0, 0, 0, 0, 1, 0, 0, 1, 1, 1, 1});
  b.Init("c", {3}, {10, 20, 30});
  auto* n = b.Node("Gemm", {"obs", "W", "c"}, "actions");
  OnnxBuilder::AttrInt(n, "transB", 1);
  OnnxBuilder::AttrFloat(n, "alpha", 2.0f);
  OnnxBuilder::AttrFloat(n, "beta", 0.5f);
  const auto y = Eval(b, 4, 3, kX);
  EXPECT_FLOAT_EQ(y[0], 2 * 1.0f + 5);    // 2 x0 + 5
  EXPECT_FLOAT_EQ(y[1], 2 * -2.0f + 10);  // 2 x1 + 10
  EXPECT_FLOAT_EQ(y[2], 2 * 2.5f + 15);   // 2 (x0+x1+x2+x3) + 15
}

TEST(OnnxModel, GemmWithoutTransposeAndFloatData) {
  OnnxBuilder b(4, 2);
  // B [4, 2] stored in float_data: y = x B
  b.Init("B", {4, 2}, {1, 0, 0, 1, 0, 0, 2, -1}, /*raw=*/false);
  b.Node("Gemm", {"obs", "B"}, "actions");
  const auto y = Eval(b, 4, 2, kX);
  EXPECT_FLOAT_EQ(y[0], 1.0f + 2 * 3.0f);  // x0 + 2 x3
  EXPECT_FLOAT_EQ(y[1], -2.0f - 3.0f);     // x1 - x3
}

TEST(OnnxModel, MatMulAddBroadcast) {
  OnnxBuilder b(4, 2);
  b.Init("B", {4, 2}, {1, 1, 1, 1, 1, 1, 1, 1});
  b.Init("bias", {2}, {0.5f, -0.5f});
  b.Node("MatMul", {"obs", "B"}, "h");
  b.Node("Add", {"h", "bias"}, "actions");
  const auto y = Eval(b, 4, 2, kX);
  EXPECT_FLOAT_EQ(y[0], 2.5f + 0.5f);
  EXPECT_FLOAT_EQ(y[1], 2.5f - 0.5f);
}

TEST(OnnxModel, NormalizerSubDivMulBroadcast) {
  OnnxBuilder b(4, 4);
  b.Init("mean", {1, 4}, {1, 1, 1, 1});
  b.Init("std", {4}, {2, 4, 0.5f, 1});
  b.Init("two", {}, {2.0f});
  b.Node("Sub", {"obs", "mean"}, "c");
  b.Node("Div", {"c", "std"}, "n");
  b.Node("Mul", {"two", "n"}, "actions");  // scalar on the left
  const auto y = Eval(b, 4, 4, kX);
  EXPECT_FLOAT_EQ(y[0], 2 * (0.0f / 2));
  EXPECT_FLOAT_EQ(y[1], 2 * (-3.0f / 4));
  EXPECT_FLOAT_EQ(y[2], 2 * (-0.5f / 0.5f));
  EXPECT_FLOAT_EQ(y[3], 2 * (2.0f / 1));
}

TEST(OnnxModel, OuterBroadcastAddIndexed) {
  // [1, 4] + [3, 1] -> [3, 4]; flattened to 12 outputs.
  OnnxBuilder b(4, 12);
  b.Init("col", {3, 1}, {0, 10, 100});
  b.Node("Add", {"obs", "col"}, "s");
  auto* f = b.Node("Flatten", {"s"}, "actions");
  OnnxBuilder::AttrInt(f, "axis", 0);
  const auto y = Eval(b, 4, 12, kX);
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 4; ++k) EXPECT_FLOAT_EQ(y[r * 4 + k], kX[k] + std::pow(10.0f, r) * (r > 0));
  }
}

struct Act {
  const char* op;
  float alpha;
  float (*expect)(float x, float alpha);
};

TEST(OnnxModel, ActivationsMatchTheirDefinitions) {
  const Act acts[] = {
      {"Relu", 0, [](float x, float) { return x > 0 ? x : 0.0f; }},
      {"Elu", 0.5f, [](float x, float a) { return x > 0 ? x : a * (std::exp(x) - 1.0f); }},
      {"LeakyRelu", 0.2f, [](float x, float a) { return x >= 0 ? x : a * x; }},
      {"Tanh", 0, [](float x, float) { return std::tanh(x); }},
      {"Sigmoid", 0, [](float x, float) { return 1.0f / (1.0f + std::exp(-x)); }},
      {"Identity", 0, [](float x, float) { return x; }},
  };
  for (const Act& a : acts) {
    OnnxBuilder b(4, 4);
    auto* n = b.Node(a.op, {"obs"}, "actions");
    if (a.alpha != 0) OnnxBuilder::AttrFloat(n, "alpha", a.alpha);
    const auto y = Eval(b, 4, 4, kX);
    for (int k = 0; k < 4; ++k) EXPECT_NEAR(y[k], a.expect(kX[k], a.alpha), 1e-6f) << a.op << " at " << kX[k];
  }
}

TEST(OnnxModel, ClipFromInputsAndFromAttributes) {
  {
    OnnxBuilder b(4, 4);
    b.Init("lo", {}, {-1.0f});
    b.Init("hi", {}, {0.75f});
    b.Node("Clip", {"obs", "lo", "hi"}, "actions");
    const auto y = Eval(b, 4, 4, kX);
    EXPECT_EQ(y, (std::vector<float>{0.75f, -1.0f, 0.5f, 0.75f}));
  }
  {
    OnnxBuilder b(4, 4, /*opset=*/6);
    auto* n = b.Node("Clip", {"obs"}, "actions");
    OnnxBuilder::AttrFloat(n, "min", 0.0f);
    OnnxBuilder::AttrFloat(n, "max", 2.0f);
    const auto y = Eval(b, 4, 4, kX);
    EXPECT_EQ(y, (std::vector<float>{1.0f, 0.0f, 0.5f, 2.0f}));
  }
  {
    OnnxBuilder b(4, 4);  // only max, min omitted with an empty name
    b.Init("hi", {}, {0.0f});
    b.Node("Clip", {"obs", "", "hi"}, "actions");
    const auto y = Eval(b, 4, 4, kX);
    EXPECT_EQ(y, (std::vector<float>{0.0f, -2.0f, 0.0f, 0.0f}));
  }
}

TEST(OnnxModel, ShapeOpsAndConcatAndConstant) {
  // obs [1,4] -Reshape [2,2]- -Unsqueeze(0)-> [1,2,2] -Squeeze(0)-> [2,2] -Flatten-> [2,2]
  // then Concat along 1 with a Constant [2,1] -> [2,3] -> Reshape [1,6].
  OnnxBuilder b(4, 6);
  auto* shape22 = b.Node("Constant", {}, "shape22");
  OnnxBuilder::AttrInt64Tensor(shape22, {2, -1});
  b.Node("Reshape", {"obs", "shape22"}, "r");
  b.InitInt64("axes0", {0});
  b.Node("Unsqueeze", {"r", "axes0"}, "u");
  auto* sq = b.Node("Squeeze", {"u"}, "s");  // opset-11 style axes attribute
  OnnxBuilder::AttrInts(sq, "axes", {0});
  b.Node("Flatten", {"s"}, "f");
  auto* k = b.Node("Constant", {}, "k");
  OnnxBuilder::AttrTensor(k, {2, 1}, {7.0f, 8.0f});
  auto* cat = b.Node("Concat", {"f", "k"}, "c");
  OnnxBuilder::AttrInt(cat, "axis", -1);
  b.InitInt64("shape16", {1, 6});
  b.Node("Reshape", {"c", "shape16"}, "actions");
  const auto y = Eval(b, 4, 6, kX);
  EXPECT_EQ(y, (std::vector<float>{1.0f, -2.0f, 7.0f, 0.5f, 3.0f, 8.0f}));
}

TEST(OnnxModel, ConstantSubgraphIsFoldedAtLoad) {
  OnnxBuilder b(4, 4);
  b.Init("a", {4}, {1, 2, 3, 4});
  b.Init("eps", {}, {1.0f});
  b.Node("Add", {"a", "eps"}, "a1");  // constant: folded
  b.Node("Mul", {"obs", "a1"}, "actions");
  auto model = OnnxModel::FromBytes(b.Bytes(), OnnxIo{"obs", "actions", 4, 4}, "t");
  std::vector<float> y(4);
  model->Run(kX.data(), y.data());
  EXPECT_EQ(y, (std::vector<float>{2.0f, -6.0f, 2.0f, 15.0f}));
}

TEST(OnnxModel, UnsupportedOperatorIsNamedAtLoad) {
  OnnxBuilder b(4, 4);
  b.Node("Softmax", {"obs"}, "actions");
  const std::string what = LoadError(b.Bytes(), OnnxIo{"obs", "actions", 4, 4});
  EXPECT_NE(what.find("unsupported operator Softmax"), std::string::npos) << what;
  EXPECT_EQ(what.rfind("policy.onnx: node 0", 0), 0u) << what;

  OnnxBuilder c(4, 4);
  auto* n = c.Node("Relu", {"obs"}, "actions");
  n->set_domain("com.microsoft");
  EXPECT_NE(LoadError(c.Bytes(), OnnxIo{"obs", "actions", 4, 4}).find("unsupported operator com.microsoft:Relu"),
            std::string::npos);
}

TEST(OnnxModel, InputAndOutputNamesAndDimsAreChecked) {
  OnnxBuilder b(4, 4);
  b.Node("Relu", {"obs"}, "actions");
  const std::string bytes = b.Bytes();
  EXPECT_EQ(LoadError(bytes, OnnxIo{"obs", "actions", 4, 4}), "");
  EXPECT_EQ(LoadError(bytes, OnnxIo{"x", "actions", 4, 4}), "policy.onnx: input name is 'obs', expected 'x'");
  EXPECT_EQ(LoadError(bytes, OnnxIo{"obs", "act", 4, 4}), "policy.onnx: output name is 'actions', expected 'act'");
  EXPECT_EQ(LoadError(bytes, OnnxIo{"obs", "actions", 5, 4}), "policy.onnx: input 'obs' has dim 4, expected 5");
  EXPECT_EQ(LoadError(bytes, OnnxIo{"obs", "actions", 4, 3}).rfind("policy.onnx: output 'actions' has shape [1, 4]", 0), 0u);

  OnnxBuilder two(4, 4);
  auto* extra = two.graph().add_input();
  extra->set_name("h");
  two.Node("Add", {"obs", "h"}, "actions");
  EXPECT_EQ(LoadError(two.Bytes(), OnnxIo{"obs", "actions", 4, 4}), "policy.onnx: expected one graph input, got 2");

  OnnxBuilder undefined(4, 4);
  undefined.Node("Add", {"obs", "nowhere"}, "actions");
  EXPECT_NE(LoadError(undefined.Bytes(), OnnxIo{"obs", "actions", 4, 4}).find("input 'nowhere' is not defined"),
            std::string::npos);

  OnnxBuilder bad_raw(4, 4);
  auto* t = bad_raw.graph().add_initializer();
  t->set_name("w");
  t->set_data_type(onnx::TensorProto::FLOAT);
  t->add_dims(4);
  t->set_raw_data(std::string(12, '\0'));
  bad_raw.Node("Add", {"obs", "w"}, "actions");
  EXPECT_EQ(LoadError(bad_raw.Bytes(), OnnxIo{"obs", "actions", 4, 4}),
            "policy.onnx: initializer 'w': raw_data has 12 bytes, shape [4] needs 16");

  OnnxBuilder dbl(4, 4);
  auto* d = dbl.graph().add_initializer();
  d->set_name("w");
  d->set_data_type(onnx::TensorProto::DOUBLE);
  d->add_dims(4);
  dbl.Node("Add", {"obs", "w"}, "actions");
  EXPECT_NE(LoadError(dbl.Bytes(), OnnxIo{"obs", "actions", 4, 4}).find("data type 11 is not supported"), std::string::npos);
}

std::string MlpBytes(int in, int hidden, int out, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> n(0.0f, 0.3f);
  auto rand_vec = [&](size_t k) {
    std::vector<float> v(k);
    for (float& x : v) x = n(rng);
    return v;
  };
  OnnxBuilder b(in, out);
  b.Init("mean", {1, in}, rand_vec(in));
  b.Init("std", {1, in}, std::vector<float>(in, 1.5f));
  b.Init("W0", {hidden, in}, rand_vec(hidden * in));
  b.Init("b0", {hidden}, rand_vec(hidden));
  b.Init("W1", {out, hidden}, rand_vec(out * hidden));
  b.Init("b1", {out}, rand_vec(out));
  b.Node("Sub", {"obs", "mean"}, "c");
  b.Node("Div", {"c", "std"}, "x");
  OnnxBuilder::AttrInt(b.Node("Gemm", {"x", "W0", "b0"}, "h"), "transB", 1);
  b.Node("Elu", {"h"}, "e");
  OnnxBuilder::AttrInt(b.Node("Gemm", {"e", "W1", "b1"}, "actions"), "transB", 1);
  return b.Bytes();
}

TEST(OnnxModel, CorruptTruncatedEmptyAndMissingFilesAreRefused) {
  const OnnxIo io{"obs", "actions", 16, 29};
  const std::string good = MlpBytes(16, 8, 29, 1);
  EXPECT_EQ(LoadError(good, io), "");
  EXPECT_EQ(LoadError("", io), "policy.onnx: empty file");
  EXPECT_EQ(LoadError(good.substr(0, good.size() / 2), io).rfind("policy.onnx: ", 0), 0u);
  EXPECT_NE(LoadError(good.substr(0, good.size() / 2), io), "");
  std::string garbage(4096, '\0');
  std::mt19937 rng(7);
  for (char& ch : garbage) ch = static_cast<char>(rng());
  EXPECT_EQ(LoadError(garbage, io).rfind("policy.onnx: ", 0), 0u);
  EXPECT_NE(LoadError(garbage, io), "");
  try {
    OnnxModel::FromFile("/nonexistent/policy.onnx", io);
    FAIL() << "loaded a missing file";
  } catch (const common::BundleError& e) {
    EXPECT_EQ(std::string(e.what()), "policy.onnx: cannot read file /nonexistent/policy.onnx");
  }
}

// Bounded random-mutation fuzz of the ONNX bytes: a load either succeeds (and Run works) or throws
// BundleError naming the file; no crash, no other exception.
TEST(OnnxModelFuzz, RandomByteMutationsGiveOnlyCleanErrors) {
  const OnnxIo io{"obs", "actions", 16, 29};
  const std::string good = MlpBytes(16, 8, 29, 2);
  std::mt19937 rng(99);
  int loaded = 0, refused = 0;
  std::vector<float> x(16, 0.5f), y(29);
  for (int it = 0; it < 3000; ++it) {
    std::string bytes = good;
    const int edits = 1 + static_cast<int>(rng() % 6);
    for (int e = 0; e < edits && !bytes.empty(); ++e) {
      // Half the edits hit the first 512 bytes, where the nodes, names and shapes are serialized
      // (initializer payloads follow and mostly change only weights).
      const size_t pos = (rng() % 2 == 0) ? rng() % std::min<size_t>(512, bytes.size()) : rng() % bytes.size();
      switch (rng() % 4) {
        case 0: bytes[pos] = static_cast<char>(rng()); break;
        case 1: bytes[pos] = static_cast<char>(bytes[pos] ^ (1 << (rng() % 8))); break;
        case 2: bytes.erase(pos, 1 + rng() % 32); break;
        default: bytes.resize(pos); break;
      }
    }
    try {
      auto model = OnnxModel::FromBytes(bytes, io, "policy.onnx");
      model->Run(x.data(), y.data());
      ++loaded;
    } catch (const common::BundleError& e) {
      EXPECT_EQ(std::string(e.what()).rfind("policy.onnx: ", 0), 0u) << e.what();
      ++refused;
    }
  }
  EXPECT_EQ(loaded + refused, 3000);
  EXPECT_GT(refused, 1000);
  EXPECT_GT(loaded, 100);
  std::printf("onnx fuzz: %d loaded, %d refused\n", loaded, refused);
}

}  // namespace
}  // namespace g1::policy
