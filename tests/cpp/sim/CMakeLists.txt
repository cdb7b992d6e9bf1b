get_filename_component(G1_SIM_TEST_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/../../.. ABSOLUTE)
find_package(nlohmann_json 3 REQUIRED)

add_executable(g1_sim_tests
  cli_test.cc
  sim_keys_test.cc
  motor_pd_test.cc
  plant_params_test.cc
  plant_test.cc
)
target_compile_definitions(g1_sim_tests PRIVATE SDAMP_SOURCE_DIR="${G1_SIM_TEST_ROOT}")
target_link_libraries(g1_sim_tests PRIVATE g1_sim_core g1_generated_headers GTest::gtest_main nlohmann_json::nlohmann_json)

# The stand test reads its gains from a fixture bundle written from g1.py by the project's tool.
if(Python_EXECUTABLE)
  set(g1_sim_test_python ${Python_EXECUTABLE})
else()
  set(g1_sim_test_python ${G1_SIM_TEST_ROOT}/.venv/bin/python)
endif()
set(g1_sim_test_bundle ${CMAKE_CURRENT_BINARY_DIR}/fixture_bundle)
add_test(NAME g1_sim_fixture_bundle
  COMMAND ${g1_sim_test_python} ${G1_SIM_TEST_ROOT}/tools/make_fixture_bundle.py --out ${g1_sim_test_bundle})
set_tests_properties(g1_sim_fixture_bundle PROPERTIES FIXTURES_SETUP g1_sim_bundle)
gtest_discover_tests(g1_sim_tests DISCOVERY_TIMEOUT 30
  PROPERTIES FIXTURES_REQUIRED g1_sim_bundle ENVIRONMENT G1_SIM_TEST_BUNDLE=${g1_sim_test_bundle})

# g1_sim never links ONNX, protobuf or the policy code (cpp/sim/CMakeLists.txt).
add_test(NAME g1_sim_links_no_policy_code
  COMMAND ${CMAKE_COMMAND} -DBIN=$<TARGET_FILE:g1_sim> -DNM=${CMAKE_NM}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/check_no_policy_code.cmake)
