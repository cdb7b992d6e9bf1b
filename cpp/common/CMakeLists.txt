# g1_common: policy bundle schema + loader, G1 motor table, quaternion math (no LCM/MuJoCo/ONNX).
find_package(nlohmann_json 3 REQUIRED)

add_library(g1_common STATIC
  bundle.cc
  quat.cc
  sha256.cc
)
target_include_directories(g1_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(g1_common PRIVATE nlohmann_json::nlohmann_json)
set_target_properties(g1_common PROPERTIES POSITION_INDEPENDENT_CODE ON)
