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
