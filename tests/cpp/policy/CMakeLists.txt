find_package(nlohmann_json 3 REQUIRED)
find_package(Protobuf REQUIRED)
find_package(ONNX REQUIRED)

add_executable(g1_policy_test
  onnx_model_test.cc
  observation_builder_test.cc
  policy_runner_test.cc
)
target_include_directories(g1_policy_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/tests/cpp/common)
target_link_libraries(g1_policy_test PRIVATE
  g1_policy g1_common onnx_proto protobuf::libprotobuf nlohmann_json::nlohmann_json GTest::gtest_main)
gtest_discover_tests(g1_policy_test DISCOVERY_TIMEOUT 30)
