# g1_bridge: LCM <-> the G1's DDS low-level topics (docs/robot.md). Never links MuJoCo or ONNX.
# Cyclone DDS 0.10 (Debian cyclonedds-dev; idlc from cyclonedds-tools) is found by the top-level
# CMakeLists.txt (option SDAMP_WITH_DDS). The DDS types are generated at build time by idlc
# from unitree_hg.idl, ours, byte for byte the robot's.
set(G1_HG_IDL ${CMAKE_CURRENT_SOURCE_DIR}/unitree_hg.idl)
set(G1_HG_GEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/idl)
add_custom_command(
  OUTPUT ${G1_HG_GEN_DIR}/unitree_hg.c ${G1_HG_GEN_DIR}/unitree_hg.h
  COMMAND ${CMAKE_COMMAND} -E make_directory ${G1_HG_GEN_DIR}
  COMMAND ${SDAMP_IDLC} -l c -o ${G1_HG_GEN_DIR} ${G1_HG_IDL}
  DEPENDS ${G1_HG_IDL}
  COMMENT "idlc unitree_hg.idl (C)")

# g1_hg: the generated types, the packed image and CRC, the remote decoder (no sockets).
add_library(g1_hg STATIC
  ${G1_HG_GEN_DIR}/unitree_hg.c
  hg_wire.cc
  remote.cc
)
target_include_directories(g1_hg PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${G1_HG_GEN_DIR})
target_link_libraries(g1_hg PUBLIC CycloneDDS::ddsc)
target_compile_options(g1_hg PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra>)

# g1_dds_link: participant, reader (eventfd wake-up), writer.
add_library(g1_dds_link STATIC dds_link.cc)
target_include_directories(g1_dds_link PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(g1_dds_link PUBLIC CycloneDDS::ddsc)
target_compile_options(g1_dds_link PRIVATE -Wall -Wextra)

# g1_bridge_core: the mapping, the stale rule, the counters (tests/cpp/bridge).
add_library(g1_bridge_core STATIC bridge_core.cc)
target_link_libraries(g1_bridge_core PUBLIC g1_hg g1_msgs g1_generated_headers)
target_compile_options(g1_bridge_core PRIVATE -Wall -Wextra)

add_executable(g1_bridge bridge_main.cc)
target_link_libraries(g1_bridge PRIVATE g1_bridge_core g1_dds_link g1_common g1_msgs)
target_compile_options(g1_bridge PRIVATE -Wall -Wextra)

# g1_bridge_probe: the other end of the bridge for tests and tools/bench_bridge.py (plays the
# robot's DDS side; never run against a robot).
add_executable(g1_bridge_probe probe_main.cc)
target_link_libraries(g1_bridge_probe PRIVATE g1_bridge_core g1_dds_link g1_msgs)
target_compile_options(g1_bridge_probe PRIVATE -Wall -Wextra)
