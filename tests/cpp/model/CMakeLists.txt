# Loads assets/g1/scene.xml with Debian's MuJoCo (libmujoco-dev, 2.2) and checks the model's
# contract: sizes, names, keyframe, that it steps. (Debian's mujoco CMake config names
# /usr/include/libqhull_r/, which is why setup installs libqhull-dev.)
find_package(mujoco CONFIG REQUIRED)

add_executable(g1_model_test g1_model_test.cc)
target_link_libraries(g1_model_test PRIVATE mujoco::mujoco GTest::gtest GTest::gtest_main)
get_filename_component(_g1_scene "${CMAKE_CURRENT_SOURCE_DIR}/../../../assets/g1/scene.xml" ABSOLUTE)
target_compile_definitions(g1_model_test PRIVATE SDAMP_G1_SCENE="${_g1_scene}")
include(GoogleTest)
gtest_discover_tests(g1_model_test)
