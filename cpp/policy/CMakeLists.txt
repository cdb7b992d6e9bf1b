# g1_policy: ONNX model -> Eigen evaluator (libonnx protobuf), policy runner, observation builder.
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Protobuf REQUIRED)
find_package(ONNX REQUIRED)

add_library(g1_policy STATIC
  onnx_model.cc
  onnx_ops.cc
  policy_runner.cc
  observation_builder.cc
)
target_include_directories(g1_policy PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(g1_policy
  PUBLIC g1_common
  PRIVATE onnx_proto protobuf::libprotobuf Eigen3::Eigen)
set_target_properties(g1_policy PROPERTIES POSITION_INDEPENDENT_CODE ON)

add_executable(g1_policy_bench bench_main.cc)
target_link_libraries(g1_policy_bench PRIVATE g1_policy g1_common)
