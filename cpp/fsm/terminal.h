// The terminal keyboard of g1_fsm: raw (non-canonical, no echo, non-blocking) while the
// object lives; the saved settings are restored by the destructor, at exit(), and on
// SIGINT/SIGTERM/SIGHUP/SIGQUIT (which also set the stop flag) and on fatal signals (restored,
// then the default action). Ctrl-C still sends SIGINT.
#pragma once

#include <csignal>

namespace g1::fsm {

// Set by the termination signals; the main loop polls it.
extern volatile std::sig_atomic_t g_stop_requested;

// Installs the termination-signal handlers (also without a keyboard).
void InstallSignalHandlers();

class RawTerminal {
 public:
  // fd: the terminal (stdin). ok() is false when fd is not a terminal.
  explicit RawTerminal(int fd);
  ~RawTerminal();
  RawTerminal(const RawTerminal&) = delete;
  RawTerminal& operator=(const RawTerminal&) = delete;

  bool ok() const { return ok_; }
  int fd() const { return fd_; }
  // Non-blocking read of whatever bytes are waiting; returns the count (0 none, -1 EOF/error).
  int Read(unsigned char* buf, int max);

 private:
  int fd_;
  bool ok_ = false;
};

}  // namespace g1::fsm
