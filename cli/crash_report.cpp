#include "crash_report.hpp"

#include <csignal>
#include <cstdint>
#include <cstring>

#include <execinfo.h>
#include <sys/syscall.h>
#include <unistd.h>

namespace fovea::cli {
namespace {

// Everything below runs inside a signal handler: only async-signal-safe calls (write, the
// formatting by hand), and backtrace(), whose one unsafe step (loading libgcc_s on its first call)
// install_crash_report() takes ahead of time.

void put(const char* s) noexcept {
  std::size_t n = std::strlen(s);
  while (n > 0) {
    const ssize_t w = ::write(STDERR_FILENO, s, n);
    if (w <= 0) return;
    s += w;
    n -= static_cast<std::size_t>(w);
  }
}

void put_number(std::uintmax_t v, unsigned base) noexcept {
  char buf[32];
  char* p = buf + sizeof buf;
  *--p = '\0';
  do {
    *--p = "0123456789abcdef"[v % base];
    v /= base;
  } while (v != 0 && p > buf);
  if (base == 16) put("0x");
  put(p);
}

const char* signal_name(int sig) noexcept {
  switch (sig) {
    case SIGSEGV:
      return "SIGSEGV (segmentation fault)";
    case SIGBUS:
      return "SIGBUS (bus error)";
    case SIGILL:
      return "SIGILL (illegal instruction)";
    case SIGFPE:
      return "SIGFPE (arithmetic exception)";
    case SIGABRT:
      return "SIGABRT (aborted)";
    default:
      return "a fatal signal";
  }
}

constexpr int kSignals[] = {SIGSEGV, SIGBUS, SIGILL, SIGFPE, SIGABRT};
volatile std::sig_atomic_t g_reporting = 0;

void on_fatal_signal(int sig, siginfo_t* info, void*) {
  // A second fault while reporting (or in another thread at once) goes straight to the default.
  if (g_reporting == 0) {
    g_reporting = 1;
    put("fovea[");
    put_number(static_cast<std::uintmax_t>(::getpid()), 10);
    put("]: ");
    put(signal_name(sig));
    if (sig != SIGABRT && info != nullptr) {
      put(" at address ");
      put_number(reinterpret_cast<std::uintptr_t>(info->si_addr), 16);
    }
    put(" in thread ");
    put_number(static_cast<std::uintmax_t>(::syscall(SYS_gettid)), 10);
    put("; its stack (addr2line -f -C -e LIBRARY OFFSET names a line):\n");
    void* frames[64];
    const int n = ::backtrace(frames, 64);
    ::backtrace_symbols_fd(frames, n, STDERR_FILENO);
  }
  // The default action, for the same signal: the process ends as it would have without us.
  struct sigaction dfl {};
  dfl.sa_handler = SIG_DFL;
  sigemptyset(&dfl.sa_mask);
  ::sigaction(sig, &dfl, nullptr);
  ::raise(sig);
}

}  // namespace

void install_crash_report() {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  return;  // the sanitizer's own report (with its stack) is better, and it owns these signals
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
  return;
#endif
#endif
  void* warm[1];
  ::backtrace(warm, 1);  // loads libgcc_s now, outside any handler
  static char alt_stack[64 * 1024];
  stack_t ss{};
  ss.ss_sp = alt_stack;
  ss.ss_size = sizeof alt_stack;
  ::sigaltstack(&ss, nullptr);  // the main thread's; other threads report on their own stacks
  struct sigaction sa {};
  sa.sa_sigaction = on_fatal_signal;
  sa.sa_flags = SA_SIGINFO | SA_ONSTACK;
  sigemptyset(&sa.sa_mask);
  for (int sig : kSignals) ::sigaction(sig, &sa, nullptr);
}

}  // namespace fovea::cli
