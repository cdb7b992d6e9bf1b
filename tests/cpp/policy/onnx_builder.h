// Test helper: builds small ONNX models with libonnx's protobuf classes.
#pragma once

#include <cstring>
#include <string>
#include <vector>

#include <onnx/onnx_pb.h>

namespace g1::testing {

class OnnxBuilder {
 public:
  // Graph input "obs" [batch, in_dim] (symbolic batch), output "actions" [1, out_dim].
  OnnxBuilder(int in_dim, int out_dim, int opset = 17, const std::string& in_name = "obs",
              const std::string& out_name = "actions") {
    model_.set_ir_version(8);
    model_.set_producer_name("g1 tests");
    auto* op = model_.add_opset_import();
    op->set_domain("");
    op->set_version(opset);
    graph_ = model_.mutable_graph();
    graph_->set_name("test");
    auto* in = graph_->add_input();
    in->set_name(in_name);
    auto* it = in->mutable_type()->mutable_tensor_type();
    it->set_elem_type(onnx::TensorProto::FLOAT);
    it->mutable_shape()->add_dim()->set_dim_param("batch");
    it->mutable_shape()->add_dim()->set_dim_value(in_dim);
    auto* out = graph_->add_output();
    out->set_name(out_name);
    auto* ot = out->mutable_type()->mutable_tensor_type();
    ot->set_elem_type(onnx::TensorProto::FLOAT);
    ot->mutable_shape()->add_dim()->set_dim_value(1);
    ot->mutable_shape()->add_dim()->set_dim_value(out_dim);
  }

  static void FillFloat(onnx::TensorProto* t, const std::vector<int64_t>& dims, const std::vector<float>& v, bool raw) {
    t->set_data_type(onnx::TensorProto::FLOAT);
    for (int64_t d : dims) t->add_dims(d);
    if (raw) {
      t->set_raw_data(std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(float)));
    } else {
      for (float x : v) t->add_float_data(x);
    }
  }

  void Init(const std::string& name, const std::vector<int64_t>& dims, const std::vector<float>& v, bool raw = true) {
    auto* t = graph_->add_initializer();
    t->set_name(name);
    FillFloat(t, dims, v, raw);
  }

  void InitInt64(const std::string& name, const std::vector<int64_t>& v) {
    auto* t = graph_->add_initializer();
    t->set_name(name);
    t->set_data_type(onnx::TensorProto::INT64);
    t->add_dims(static_cast<int64_t>(v.size()));
    for (int64_t x : v) t->add_int64_data(x);
  }

  onnx::NodeProto* Node(const std::string& op, const std::vector<std::string>& inputs, const std::string& output) {
    auto* n = graph_->add_node();
    n->set_op_type(op);
    n->set_name(op + "_" + std::to_string(graph_->node_size()));
    for (const auto& i : inputs) n->add_input(i);
    n->add_output(output);
    return n;
  }

  static void AttrInt(onnx::NodeProto* n, const std::string& name, int64_t v) {
    auto* a = n->add_attribute();
    a->set_name(name);
    a->set_type(onnx::AttributeProto::INT);
    a->set_i(v);
  }
  static void AttrFloat(onnx::NodeProto* n, const std::string& name, float v) {
    auto* a = n->add_attribute();
    a->set_name(name);
    a->set_type(onnx::AttributeProto::FLOAT);
    a->set_f(v);
  }
  static void AttrInts(onnx::NodeProto* n, const std::string& name, const std::vector<int64_t>& v) {
    auto* a = n->add_attribute();
    a->set_name(name);
    a->set_type(onnx::AttributeProto::INTS);
    for (int64_t x : v) a->add_ints(x);
  }
  static void AttrTensor(onnx::NodeProto* n, const std::vector<int64_t>& dims, const std::vector<float>& v) {
    auto* a = n->add_attribute();
    a->set_name("value");
    a->set_type(onnx::AttributeProto::TENSOR);
    FillFloat(a->mutable_t(), dims, v, true);
  }
  static void AttrInt64Tensor(onnx::NodeProto* n, const std::vector<int64_t>& v) {
    auto* a = n->add_attribute();
    a->set_name("value");
    a->set_type(onnx::AttributeProto::TENSOR);
    auto* t = a->mutable_t();
    t->set_data_type(onnx::TensorProto::INT64);
    t->add_dims(static_cast<int64_t>(v.size()));
    t->set_raw_data(std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(int64_t)));
  }

  onnx::ModelProto& model() { return model_; }
  onnx::GraphProto& graph() { return *graph_; }
  std::string Bytes() const { return model_.SerializeAsString(); }

 private:
  onnx::ModelProto model_;
  onnx::GraphProto* graph_;
};

}  // namespace g1::testing
