# g1_common: policy bundle schema + loader, G1 motor table, quaternion math (no LCM/MuJoCo/ONNX).
find_package(nlohmann_json 3 REQUIRED)

# g1_generated_headers: the headers tools/make_cpp_headers.py writes from the Python facts
# (g1_motor_table.h, g1_deploy_defaults.h, g1_obs_terms.h: no code, no dependencies), for g1_sim,
# which must not link the bundle loader, ONNX or the policy code.
add_library(g1_generated_headers INTERFACE)
target_include_directories(g1_generated_headers INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})

add_library(g1_common STATIC
  bundle.cc
  quat.cc
  sha256.cc
)
target_include_directories(g1_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(g1_common PUBLIC g1_generated_headers PRIVATE nlohmann_json::nlohmann_json)
set_target_properties(g1_common PROPERTIES POSITION_INDEPENDENT_CODE ON)
