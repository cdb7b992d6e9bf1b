include(GoogleTest)
add_executable(fsm_test
  fsm_test.cc
  fsm_safety_test.cc
  messages_test.cc
  operator_input_test.cc
  status_line_test.cc
  transition_doc_test.cc
)
target_link_libraries(fsm_test PRIVATE g1_fsm_core GTest::gtest_main)
target_compile_definitions(fsm_test PRIVATE G1_FSM_DOC="${PROJECT_SOURCE_DIR}/docs/fsm.md")
gtest_discover_tests(fsm_test)
