# cpp/policy: owned by its issue; targets are added here.
