#pragma once
// What a fovea process prints when it dies of a fatal signal.

namespace fovea::cli {

/// On SIGSEGV, SIGBUS, SIGILL, SIGFPE and SIGABRT: one line naming the signal, the faulting
/// address and the thread, then the thread's stack (glibc's backtrace, symbol names from the
/// libraries' dynamic symbols, offsets for addr2line), on stderr; then the signal's default action,
/// so that a supervisor still sees "killed by signal N" and a core is still dumped where enabled.
/// The handler runs on its own stack, so a stack overflow is reported too. Call once, early.
void install_crash_report();

}  // namespace fovea::cli
