# ctest script: g1_sim (BIN) contains no ONNX, protobuf, policy or bundle-loader code, statically
# or dynamically linked. Usage: cmake -DBIN=path/to/g1_sim -DNM=nm -P check_no_policy_code.cmake
execute_process(COMMAND ${NM} -C ${BIN} OUTPUT_VARIABLE syms RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "${NM} -C ${BIN} failed (${rc})")
endif()
execute_process(COMMAND ${NM} -C -D ${BIN} OUTPUT_VARIABLE dyn)
string(REGEX MATCHALL "[^\n]*(onnx|google::protobuf|g1::policy::|g1::fsm::|g1::common::LoadBundle)[^\n]*"
       hits "${syms}\n${dyn}")
if(hits)
  list(GET hits 0 first)
  message(FATAL_ERROR "g1_sim links policy code, e.g.: ${first}")
endif()
string(REGEX MATCH "g1::sim::Plant::Step" own "${syms}")
if(NOT own)
  message(FATAL_ERROR "no g1::sim::Plant::Step in ${BIN}: not the g1_sim binary, or stripped")
endif()
message(STATUS "${BIN}: no ONNX, protobuf, policy or bundle-loader symbols")
