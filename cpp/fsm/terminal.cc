#include "terminal.h"

#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <initializer_list>

namespace g1::fsm {

volatile std::sig_atomic_t g_stop_requested = 0;

namespace {

termios g_saved{};
int g_saved_fd = -1;

void RestoreTerminal() {
  if (g_saved_fd >= 0) tcsetattr(g_saved_fd, TCSANOW, &g_saved);
}

void OnStopSignal(int /*sig*/) {
  RestoreTerminal();
  g_stop_requested = 1;
}

void OnFatalSignal(int sig) {
  RestoreTerminal();
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

}  // namespace

void InstallSignalHandlers() {
  struct sigaction sa {};
  sa.sa_handler = OnStopSignal;
  sigemptyset(&sa.sa_mask);
  for (int sig : {SIGINT, SIGTERM, SIGHUP, SIGQUIT}) sigaction(sig, &sa, nullptr);
  for (int sig : {SIGSEGV, SIGABRT, SIGFPE, SIGBUS, SIGILL}) std::signal(sig, OnFatalSignal);
  std::signal(SIGPIPE, SIG_IGN);
}

RawTerminal::RawTerminal(int fd) : fd_(fd) {
  if (!isatty(fd) || tcgetattr(fd, &g_saved) != 0) return;
  g_saved_fd = fd;
  std::atexit(RestoreTerminal);
  termios raw = g_saved;
  raw.c_lflag &= static_cast<tcflag_t>(~(ICANON | ECHO));
  raw.c_iflag &= static_cast<tcflag_t>(~(IXON | ICRNL));
  raw.c_cc[VMIN] = 0;
  raw.c_cc[VTIME] = 0;
  ok_ = tcsetattr(fd, TCSANOW, &raw) == 0;
}

RawTerminal::~RawTerminal() {
  RestoreTerminal();
  g_saved_fd = -1;
}

int RawTerminal::Read(unsigned char* buf, int max) {
  const ssize_t n = read(fd_, buf, static_cast<size_t>(max));
  if (n > 0) return static_cast<int>(n);
  if (n == 0) return -1;
  return (errno == EAGAIN || errno == EINTR) ? 0 : -1;
}

}  // namespace g1::fsm
