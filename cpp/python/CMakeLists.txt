# sdamp_cpp: pybind11 module exposing the C++ policy runner and observation builder to pytest.
find_package(Python COMPONENTS Interpreter Development.Module REQUIRED)
find_package(pybind11 CONFIG REQUIRED)

pybind11_add_module(sdamp_cpp sdamp_cpp.cc)
find_package(ONNX REQUIRED)
find_package(Protobuf REQUIRED)
# onnx (the checker) only here, for the test that Debian's libonnx 1.12 accepts exported models.
target_link_libraries(sdamp_cpp PRIVATE g1_policy g1_common onnx onnx_proto protobuf::libprotobuf)
set_target_properties(sdamp_cpp PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/cpp/python)
