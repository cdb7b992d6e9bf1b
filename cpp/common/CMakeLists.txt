# cpp/common: owned by its issue; targets are added here.
