# ctest script: g1_bridge (BIN) contains no MuJoCo, ONNX, protobuf, policy or FSM code, statically
# or dynamically linked (STYLE.md: the bridge never links MuJoCo or ONNX).
# Usage: cmake -DBIN=path/to/g1_bridge -DNM=nm -P check_bridge_links.cmake
execute_process(COMMAND ${NM} -C ${BIN} OUTPUT_VARIABLE syms RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "${NM} -C ${BIN} failed (${rc})")
endif()
execute_process(COMMAND ${NM} -C -D ${BIN} OUTPUT_VARIABLE dyn)
string(REGEX MATCHALL "[^\n]*(mj_step|mjModel|onnx|google::protobuf|g1::policy::|g1::fsm::|g1::sim::)[^\n]*"
       hits "${syms}\n${dyn}")
if(hits)
  list(GET hits 0 first)
  message(FATAL_ERROR "g1_bridge links code it must not, e.g.: ${first}")
endif()
string(REGEX MATCH "g1::bridge::BridgeCore::OnLowState" own "${syms}")
if(NOT own)
  message(FATAL_ERROR "no g1::bridge::BridgeCore::OnLowState in ${BIN}: not the g1_bridge binary, or stripped")
endif()
message(STATUS "${BIN}: no MuJoCo, ONNX, protobuf, policy, FSM or plant symbols")
