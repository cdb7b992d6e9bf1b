# cpp/python: owned by its issue; targets are added here.
