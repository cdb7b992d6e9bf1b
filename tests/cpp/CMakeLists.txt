# gtest suites, one folder per area, each with its own CMakeLists.txt.
find_package(GTest REQUIRED)
foreach(area model common policy fsm sim bridge)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()
