# g1_bridge's core: CRC vectors, the byte layout of the generated types, the motor and
# quaternion mapping both ways (bridge and g1_sim --dds), the stale rule, the remote decoder
# (no sockets).
if(NOT SDAMP_WITH_DDS)
  return()
endif()
add_executable(g1_bridge_tests
  bridge_core_test.cc
  dds_plant_test.cc
  hg_wire_test.cc
  remote_test.cc
)
target_link_libraries(g1_bridge_tests PRIVATE g1_bridge_core g1_hg g1_sim_dds GTest::gtest_main)
gtest_discover_tests(g1_bridge_tests DISCOVERY_TIMEOUT 30)

# g1_bridge never links MuJoCo, ONNX or the policy, FSM or plant code (cpp/bridge/CMakeLists.txt).
add_test(NAME g1_bridge_links_no_mujoco_or_onnx
  COMMAND ${CMAKE_COMMAND} -DBIN=$<TARGET_FILE:g1_bridge> -DNM=${CMAKE_NM}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/check_bridge_links.cmake)
