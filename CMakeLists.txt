cmake_minimum_required(VERSION 3.22)
project(sdamp LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

option(SDAMP_BUILD_TESTS "Build the gtest suites" ON)
option(SDAMP_BUILD_PYTHON "Build the pybind11 module for pytest" ON)
set(SDAMP_MUJOCO_DIR "" CACHE PATH
    "Build g1_sim against another MuJoCo (a folder with include/ and lib/, e.g. the pip wheel); empty = Debian's libmujoco-dev")

option(SDAMP_WITH_DDS "Build g1_bridge and g1_sim --dds (Cyclone DDS 0.10: cyclonedds-dev, cyclonedds-tools)" ON)

enable_testing()

# Cyclone DDS for the real robot's interface (docs/robot.md): the C library and idlc.
if(SDAMP_WITH_DDS)
  find_package(CycloneDDS 0.10 CONFIG QUIET)
  find_program(SDAMP_IDLC idlc)
  set(_dds_missing)
  if(NOT CycloneDDS_FOUND)
    list(APPEND _dds_missing "the CycloneDDS CMake package (cyclonedds-dev)")
  endif()
  if(NOT SDAMP_IDLC)
    list(APPEND _dds_missing "idlc (cyclonedds-tools)")
  endif()
  if(_dds_missing)
    list(JOIN _dds_missing " and " _dds_missing)
    message(FATAL_ERROR
      "Cyclone DDS 0.10 not found (missing: ${_dds_missing}). "
      "g1_bridge and g1_sim --dds need Debian's cyclonedds-dev and cyclonedds-tools: run "
      "`make setup` (or `apt-get install cyclonedds-dev cyclonedds-tools`), or configure with "
      "-DSDAMP_WITH_DDS=OFF to build without them.")
  endif()
  message(STATUS "Cyclone DDS ${CycloneDDS_VERSION}, idlc ${SDAMP_IDLC}")
endif()

add_subdirectory(cpp/msgs)
add_subdirectory(cpp/common)
add_subdirectory(cpp/policy)
add_subdirectory(cpp/fsm)
if(SDAMP_WITH_DDS)
  add_subdirectory(cpp/bridge)
endif()
add_subdirectory(cpp/sim)
if(SDAMP_BUILD_PYTHON)
  add_subdirectory(cpp/python)
endif()
if(SDAMP_BUILD_TESTS)
  add_subdirectory(tests/cpp)
endif()

# The README's commands are ./build/g1_fsm and ./build/g1_sim: links to the binaries in their
# target folders (tests and tools use the target folders).
set(_g1_links)
set(_g1_bins g1_fsm g1_sim)
if(SDAMP_WITH_DDS)
  list(APPEND _g1_bins g1_bridge)
endif()
foreach(_bin ${_g1_bins})
  add_custom_command(OUTPUT ${CMAKE_BINARY_DIR}/${_bin}
    COMMAND ${CMAKE_COMMAND} -E create_symlink $<TARGET_FILE:${_bin}> ${CMAKE_BINARY_DIR}/${_bin}
    DEPENDS ${_bin}
    VERBATIM)
  list(APPEND _g1_links ${CMAKE_BINARY_DIR}/${_bin})
endforeach()
add_custom_target(g1_bin_links ALL DEPENDS ${_g1_links})
