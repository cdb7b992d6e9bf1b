# g1_fsm_core: states, transition table, safety, operator input, message conversion (no LCM
# sockets, no MuJoCo; tested by tests/cpp/fsm). g1_fsm: the executable (LCM loop, keyboard).
add_library(g1_fsm_core STATIC
  command_shaper.cc
  fsm.cc
  messages.cc
  operator_input.cc
  policy.cc
  states.cc
  status_line.cc
  tick_timer.cc
  transition_table.cc
)
target_include_directories(g1_fsm_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(g1_fsm_core PUBLIC g1_policy g1_common g1_msgs)
# -fno-strict-aliasing for LCM's generated coders comes with g1_msgs.
target_compile_options(g1_fsm_core PRIVATE -Wall -Wextra)

add_executable(g1_fsm fsm_main.cc terminal.cc)
target_link_libraries(g1_fsm PRIVATE g1_fsm_core g1_msgs)
target_compile_options(g1_fsm PRIVATE -Wall -Wextra)
