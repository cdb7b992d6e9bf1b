# cpp/sim: owned by its issue; targets are added here.
