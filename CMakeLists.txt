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

enable_testing()

add_subdirectory(cpp/msgs)
add_subdirectory(cpp/common)
add_subdirectory(cpp/policy)
add_subdirectory(cpp/fsm)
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
foreach(_bin g1_fsm g1_sim)
  add_custom_command(OUTPUT ${CMAKE_BINARY_DIR}/${_bin}
    COMMAND ${CMAKE_COMMAND} -E create_symlink $<TARGET_FILE:${_bin}> ${CMAKE_BINARY_DIR}/${_bin}
    DEPENDS ${_bin}
    VERBATIM)
  list(APPEND _g1_links ${CMAKE_BINARY_DIR}/${_bin})
endforeach()
add_custom_target(g1_bin_links ALL DEPENDS ${_g1_links})
