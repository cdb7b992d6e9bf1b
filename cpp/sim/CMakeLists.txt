# g1_sim: MuJoCo plant of the G1 on LCM. Never links ONNX or the policy code: of cpp/common it
# takes only the generated headers (g1_generated_headers, an INTERFACE target without code).
# MuJoCo: Debian's libmujoco-dev (find_package(mujoco)), or SDAMP_MUJOCO_DIR (a folder with
# include/mujoco/mujoco.h and libmujoco.so* in lib/ or at its top, as the pip wheel ships it).
if(SDAMP_MUJOCO_DIR)
  find_path(G1_SIM_MUJOCO_INCLUDE mujoco/mujoco.h PATHS ${SDAMP_MUJOCO_DIR}/include NO_DEFAULT_PATH)
  file(GLOB g1_sim_mujoco_libs ${SDAMP_MUJOCO_DIR}/lib/libmujoco.so* ${SDAMP_MUJOCO_DIR}/libmujoco.so*)
  if(NOT G1_SIM_MUJOCO_INCLUDE OR NOT g1_sim_mujoco_libs)
    message(FATAL_ERROR "SDAMP_MUJOCO_DIR=${SDAMP_MUJOCO_DIR}: no include/mujoco/mujoco.h or libmujoco.so*")
  endif()
  list(GET g1_sim_mujoco_libs 0 g1_sim_mujoco_lib)
  add_library(g1_sim_mujoco SHARED IMPORTED)
  set_target_properties(g1_sim_mujoco PROPERTIES
    IMPORTED_LOCATION ${g1_sim_mujoco_lib}
    INTERFACE_INCLUDE_DIRECTORIES ${G1_SIM_MUJOCO_INCLUDE})
  message(STATUS "g1_sim: MuJoCo from ${g1_sim_mujoco_lib}")
else()
  find_package(mujoco REQUIRED CONFIG)
  add_library(g1_sim_mujoco INTERFACE)
  target_link_libraries(g1_sim_mujoco INTERFACE mujoco::mujoco)
endif()

get_filename_component(G1_SIM_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/../.. ABSOLUTE)

add_library(g1_sim_core STATIC
  cli.cc
  dds_args.cc
  motor_pd.cc
  plant.cc
  sim_keys.cc
)
target_include_directories(g1_sim_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(g1_sim_core PUBLIC g1_sim_mujoco g1_generated_headers)

# The viewer (viewer.cc): Debian's libglfw3-dev when present; without it g1_sim is headless only.
find_package(glfw3 3.3 CONFIG QUIET)
add_library(g1_sim_viewer STATIC viewer.cc)
target_include_directories(g1_sim_viewer PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
find_package(Threads REQUIRED)
target_link_libraries(g1_sim_viewer PUBLIC g1_sim_mujoco PRIVATE Threads::Threads)
if(glfw3_FOUND)
  target_compile_definitions(g1_sim_viewer PRIVATE G1_SIM_HAVE_VIEWER=1)
  target_link_libraries(g1_sim_viewer PRIVATE glfw)
  message(STATUS "g1_sim: viewer with GLFW ${glfw3_VERSION}")
else()
  message(STATUS "g1_sim: no GLFW (libglfw3-dev): built without a viewer, always headless")
endif()

# --dds (dds_io.cc, the robot's DDS interface; docs/robot.md), or a stub that refuses it.
if(SDAMP_WITH_DDS)
  add_library(g1_sim_dds STATIC dds_io.cc dds_plant.cc)
  target_link_libraries(g1_sim_dds PUBLIC g1_sim_core g1_bridge_core g1_dds_link)
else()
  add_library(g1_sim_dds STATIC dds_io_none.cc)
  target_link_libraries(g1_sim_dds PUBLIC g1_sim_core)
endif()

add_executable(g1_sim sim_main.cc)
target_link_libraries(g1_sim PRIVATE g1_sim_dds)
target_compile_definitions(g1_sim PRIVATE SDAMP_SOURCE_DIR="${G1_SIM_ROOT}")
target_link_libraries(g1_sim PRIVATE g1_sim_core g1_sim_viewer g1_msgs g1_generated_headers)
