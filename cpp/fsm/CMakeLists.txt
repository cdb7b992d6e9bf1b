# cpp/fsm: owned by its issue; targets are added here.
