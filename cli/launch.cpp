// fovea launch: every process of a graph as a child `fovea run GRAPH --process P`, started all or
// none and supervised by each process's restart policy; each child's output goes to
// LOG_DIR/<process>.log and, prefixed with [<process>], to the console.
#include <fcntl.h>
#include <poll.h>
#include <sys/prctl.h>
#include <sys/signalfd.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "commands.hpp"
#include "fovea/graph.hpp"
#include "fovea/loader.hpp"
#include "fovea/shm_reclaim.hpp"
#include "fovea/validate.hpp"

namespace fovea::cli {
namespace {

namespace fs = std::filesystem;
using Steady = std::chrono::steady_clock;

// Restart backoff doubles up to this.
constexpr auto kMaxBackoff = std::chrono::seconds(10);
// A process that stayed up this long after it was ready has its backoff and its count of
// restarts in a row reset.
constexpr auto kStableAfter = std::chrono::seconds(10);
// Every process must be ready within this (plug-ins loaded, DDS up, components configured).
constexpr auto kStartTimeout = std::chrono::seconds(60);
// A dead process's transport files are reclaimed once unchanged this long: the reclaimer's grace
// period (ReclaimOptions::grace_s, 5 s) and a margin.
constexpr auto kTransportGrace = std::chrono::milliseconds(5500);

void say(const std::string& line) { std::cerr << "launch: " << line << std::endl; }

std::string describe_exit(int status) {
  if (WIFEXITED(status)) return "exited with code " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status)) {
    const int s = WTERMSIG(status);
    return "was killed by signal " + std::to_string(s) + " (" + strsignal(s) + ")";
  }
  return "ended (status " + std::to_string(status) + ")";
}

bool failed(int status) { return !WIFEXITED(status) || WEXITSTATUS(status) != 0; }

struct Child {
  const ProcessSpec* spec = nullptr;
  pid_t pid = -1;
  int out_fd = -1;    // the child's stdout and stderr
  int ready_fd = -1;  // read end of its readiness pipe (fovea run --ready-fd)
  bool ready = false;
  std::string ready_text;
  std::string partial;  // output after the last newline
  std::ofstream log;
  int restarts_in_row = 0;
  int restarts = 0;
  Steady::time_point ready_at;
  std::optional<Steady::time_point> restart_at;
  bool done = false;  // will not run again (exited under its policy, or given up)
  int last_status = 0;

  const std::string& name() const { return spec->name; }
  bool running() const { return pid > 0; }
};

class Supervisor {
 public:
  Supervisor(const CommonOptions& common, const LaunchArgs& args, const GraphSpec& graph,
             fs::path log_dir)
      : common_(common), args_(args), log_dir_(std::move(log_dir)) {
    for (const auto& p : graph.processes) {
      auto& c = children_.emplace_back();
      c.spec = &p;
      c.log.open(log_dir_ / (p.name + ".log"), std::ios::app);
    }
  }

  ~Supervisor() {
    for (auto& c : children_) close_fds(c);
  }

  int run(int signal_fd) {
    const int rc = supervise(signal_fd);
    // The transport files of a process that was killed are kept by the reclaimer for its grace
    // period after their last change (shm_reclaim.hpp); launch leaves nothing behind, so it waits
    // that out once.
    if (reclaim_at_) {
      const auto left = *reclaim_at_ - Steady::now();
      if (left > Steady::duration::zero()) {
        say("waiting " + format_seconds(std::chrono::duration<double>(left).count()) +
            " to reclaim the shared-memory files of the processes that were killed");
        std::this_thread::sleep_for(left);
      }
      reclaim_shm();
    }
    return rc;
  }

 private:
  int supervise(int signal_fd) {
    signal_fd_ = signal_fd;
    for (auto& c : children_) {
      if (!spawn(c)) {
        stop_all();
        return 1;
      }
    }
    const auto start_deadline = Steady::now() + kStartTimeout;
    // Start-up: all or none.
    while (
        !std::all_of(children_.begin(), children_.end(), [](const Child& c) { return c.ready; })) {
      if (Steady::now() > start_deadline) {
        for (auto& c : children_) {
          if (!c.ready)
            say("process '" + c.name() + "' was not ready within " +
                std::to_string(kStartTimeout.count()) + " s");
        }
        say("stopping the processes that started; nothing is left running");
        stop_all();
        return 1;
      }
      if (const int s = wait_events(std::chrono::milliseconds(200)); s != 0) {
        say(std::string(strsignal(s)) + " during start-up: stopping every process");
        stop_all();
        return 128 + s;
      }
      for (auto& c : children_) {
        if (c.running() || c.ready) continue;
        say("process '" + c.name() + "' failed to start: it " + describe_exit(c.last_status) +
            " (its log: " + (log_dir_ / (c.name() + ".log")).string() + ")");
        say("stopping the processes that started; nothing is left running");
        stop_all();
        return 1;
      }
    }
    say("all " + std::to_string(children_.size()) + " processes are ready" +
        (args_.for_s > 0 ? "; stopping in " + std::to_string(args_.for_s) + " s"
                         : "; SIGINT or SIGTERM stops them"));

    const auto deadline = Steady::now() + std::chrono::duration_cast<Steady::duration>(
                                              std::chrono::duration<double>(args_.for_s));
    for (;;) {
      auto wait = std::chrono::milliseconds(500);
      const auto now = Steady::now();
      if (args_.for_s > 0) {
        if (now >= deadline) {
          say("--for " + format_seconds(args_.for_s) + " elapsed: stopping every process");
          break;
        }
        wait = std::min(wait, std::chrono::ceil<std::chrono::milliseconds>(deadline - now));
      }
      if (reclaim_at_)
        wait = std::min(wait,
                        std::max(std::chrono::milliseconds(0),
                                 std::chrono::ceil<std::chrono::milliseconds>(*reclaim_at_ - now)));
      for (const auto& c : children_) {
        if (c.restart_at)
          wait = std::min(
              wait, std::max(std::chrono::milliseconds(0),
                             std::chrono::ceil<std::chrono::milliseconds>(*c.restart_at - now)));
      }
      if (const int s = wait_events(wait); s != 0) {
        say(std::string(strsignal(s)) + ": stopping every process");
        stop_all();
        return 0;
      }
      if (reclaim_at_ && Steady::now() >= *reclaim_at_) {
        reclaim_at_.reset();
        reclaim_shm();
      }
      for (auto& c : children_) {
        if (c.restart_at && Steady::now() >= *c.restart_at) {
          c.restart_at.reset();
          ++c.restarts;
          ++c.restarts_in_row;
          say("restarting process '" + c.name() + "' (restart " + std::to_string(c.restarts) +
              ", " + std::to_string(c.restarts_in_row) + " in a row)");
          if (!spawn(c)) c.done = true;
        }
      }
      if (std::all_of(children_.begin(), children_.end(), [](const Child& c) { return c.done; })) {
        const bool any_failed = std::any_of(children_.begin(), children_.end(),
                                            [](const Child& c) { return failed(c.last_status); });
        say("no process is left running");
        return any_failed ? 1 : 0;
      }
    }
    stop_all();
    return 0;
  }

  static std::string format_seconds(double s) {
    std::ostringstream o;
    o << s << " s";
    return o.str();
  }

  static void close_fd(int& fd) {
    if (fd >= 0) close(fd);
    fd = -1;
  }
  static void close_fds(Child& c) {
    close_fd(c.out_fd);
    close_fd(c.ready_fd);
  }

  void note(Child& c, const std::string& line) {
    say(line);
    c.log << "launch: " << line << std::endl;
  }

  bool spawn(Child& c) {
    int out[2], ready[2];
    if (pipe2(out, O_CLOEXEC) != 0) {
      say(std::string("cannot make a pipe: ") + std::strerror(errno));
      return false;
    }
    if (pipe2(ready, O_CLOEXEC) != 0) {
      say(std::string("cannot make a pipe: ") + std::strerror(errno));
      close(out[0]);
      close(out[1]);
      return false;
    }
    std::vector<std::string> argv{self_,
                                  "run",
                                  args_.graph,
                                  "--process",
                                  c.name(),
                                  "--domain",
                                  std::to_string(args_.domain),
                                  "--ready-fd",
                                  "3"};
    for (const auto& [k, v] : args_.args) {
      argv.push_back("--arg");
      argv.push_back(k + "=" + v);
    }
    for (const auto& d : common_.plugin_dirs) {
      argv.push_back("--plugin-path");
      argv.push_back(d);
    }
    std::vector<char*> cargv;
    for (auto& a : argv) cargv.push_back(a.data());
    cargv.push_back(nullptr);
    const pid_t parent = getpid();
    const pid_t pid = fork();
    if (pid < 0) {
      say(std::string("cannot fork: ") + std::strerror(errno));
      for (int fd : {out[0], out[1], ready[0], ready[1]}) close(fd);
      return false;
    }
    if (pid == 0) {
      // Its own process group: a Ctrl-C in the terminal reaches launch alone, which stops the
      // children in order. If launch dies, SIGTERM stops the child as cleanly as SIGINT would.
      setpgid(0, 0);
      prctl(PR_SET_PDEATHSIG, SIGTERM);
      if (getppid() != parent) _exit(1);
      sigset_t none;
      sigemptyset(&none);
      sigprocmask(SIG_SETMASK, &none, nullptr);
      const int null = open("/dev/null", O_RDONLY);
      if (null >= 0) dup2(null, 0);
      dup2(out[1], 1);
      dup2(out[1], 2);
      if (ready[1] == 3) {
        fcntl(3, F_SETFD, 0);
      } else {
        dup2(ready[1], 3);
      }
      execv(cargv[0], cargv.data());
      const std::string msg =
          std::string("cannot run ") + cargv[0] + ": " + std::strerror(errno) + "\n";
      [[maybe_unused]] const ssize_t n = write(2, msg.data(), msg.size());
      _exit(127);
    }
    close(out[1]);
    close(ready[1]);
    c.out_fd = out[0];
    c.ready_fd = ready[0];
    fcntl(c.out_fd, F_SETFL, O_NONBLOCK);
    fcntl(c.ready_fd, F_SETFL, O_NONBLOCK);
    c.pid = pid;
    c.ready = false;
    c.ready_text.clear();
    note(c, "process '" + c.name() + "' started (pid " + std::to_string(pid) + ")");
    return true;
  }

  // Reads what is there of a child's output; complete lines go to its log and the console.
  void read_output(Child& c) {
    char buf[8192];
    for (;;) {
      const ssize_t n = read(c.out_fd, buf, sizeof buf);
      if (n > 0) {
        c.partial.append(buf, static_cast<std::size_t>(n));
        std::size_t start = 0;
        for (std::size_t nl; (nl = c.partial.find('\n', start)) != std::string::npos;
             start = nl + 1) {
          emit(c, std::string_view(c.partial).substr(start, nl - start));
        }
        c.partial.erase(0, start);
        continue;
      }
      if (n == 0) {  // the child and anything it started closed the pipe
        if (!c.partial.empty()) emit(c, c.partial);
        c.partial.clear();
        close_fd(c.out_fd);
      }
      return;  // EAGAIN, or EOF handled
    }
  }

  void emit(Child& c, std::string_view line) {
    c.log << line << '\n';
    c.log.flush();
    std::string out = "[" + c.name() + "] ";
    out += line;
    out += '\n';
    std::cout << out << std::flush;
  }

  void read_ready(Child& c) {
    char buf[64];
    for (;;) {
      const ssize_t n = read(c.ready_fd, buf, sizeof buf);
      if (n > 0) {
        c.ready_text.append(buf, static_cast<std::size_t>(n));
        continue;
      }
      if (n == 0) close_fd(c.ready_fd);
      break;
    }
    if (!c.ready && c.ready_text.find("ready\n") != std::string::npos) {
      c.ready = true;
      c.ready_at = Steady::now();
      close_fd(c.ready_fd);
      note(c, "process '" + c.name() + "' is ready (pid " + std::to_string(c.pid) + ")");
    }
  }

  // Waits up to `timeout` for output, readiness or a signal; reaps children that ended and
  // schedules their restarts. Returns SIGINT or SIGTERM when one came, else 0.
  int wait_events(std::chrono::milliseconds timeout) {
    std::vector<pollfd> fds{{signal_fd_, POLLIN, 0}};
    std::vector<std::pair<Child*, bool>> owners{{nullptr, false}};
    for (auto& c : children_) {
      if (c.out_fd >= 0) {
        fds.push_back({c.out_fd, POLLIN, 0});
        owners.emplace_back(&c, false);
      }
      if (c.ready_fd >= 0) {
        fds.push_back({c.ready_fd, POLLIN, 0});
        owners.emplace_back(&c, true);
      }
    }
    const int r = poll(fds.data(), fds.size(), static_cast<int>(timeout.count()));
    if (r < 0 && errno != EINTR) say(std::string("poll: ") + std::strerror(errno));
    int stop_signal = 0;
    for (std::size_t i = 1; r > 0 && i < fds.size(); ++i) {
      if (fds[i].revents == 0) continue;
      if (owners[i].second)
        read_ready(*owners[i].first);
      else
        read_output(*owners[i].first);
    }
    if (r > 0 && (fds[0].revents & POLLIN) != 0) {
      signalfd_siginfo info{};
      while (read(signal_fd_, &info, sizeof info) == static_cast<ssize_t>(sizeof info)) {
        if (info.ssi_signo == SIGINT || info.ssi_signo == SIGTERM)
          stop_signal = static_cast<int>(info.ssi_signo);
      }
    }
    reap();
    return stop_signal;
  }

  void reap() {
    for (;;) {
      int status = 0;
      const pid_t pid = waitpid(-1, &status, WNOHANG);
      if (pid <= 0) return;
      for (auto& c : children_) {
        if (c.pid == pid) ended(c, status);
      }
    }
  }

  void ended(Child& c, int status) {
    // What it still wrote comes first, then why it ended.
    if (c.out_fd >= 0) read_output(c);
    if (c.ready_fd >= 0) read_ready(c);
    close_fds(c);
    c.pid = -1;
    c.last_status = status;
    note(c, "process '" + c.name() + "' " + describe_exit(status));
    // A process killed (kill -9, a crash) leaves its Fast DDS files in /dev/shm; they go now
    // rather than only when something starts next. One that exited deleted its own.
    if (WIFSIGNALED(status)) {
      reclaim_shm();
      reclaim_at_ = Steady::now() + kTransportGrace;
      killed_any_ = true;
    }
    if (stopping_) {
      c.done = true;
      return;
    }
    if (!c.ready) {
      // Before all were ready, run() decides; a restarted child that never got ready counts as
      // one more restart in a row below.
      if (!started_all()) return;
    } else if (Steady::now() - c.ready_at >= kStableAfter) {
      c.restarts_in_row = 0;
    }
    const RestartSpec& r = c.spec->restart;
    const bool restart = r.policy == RestartPolicy::kAlways ||
                         (r.policy == RestartPolicy::kOnFailure && failed(status));
    if (!restart) {
      note(c, "process '" + c.name() + "' stays stopped (restart=\"" + to_string(r.policy) + "\")");
      c.done = true;
      return;
    }
    if (c.restarts_in_row >= r.max_restarts) {
      note(c, "process '" + c.name() + "' gave up: " + std::to_string(c.restarts_in_row) +
                  " restarts in a row (max_restarts=\"" + std::to_string(r.max_restarts) + "\")");
      c.done = true;
      return;
    }
    auto backoff = std::chrono::milliseconds(r.backoff_ms);
    for (int i = 0; i < c.restarts_in_row && backoff < kMaxBackoff; ++i) backoff *= 2;
    backoff = std::min<std::chrono::milliseconds>(backoff, kMaxBackoff);
    c.restart_at = Steady::now() + backoff;
    note(c, "process '" + c.name() + "' restarts in " + std::to_string(backoff.count()) +
                " ms (restart=\"" + to_string(r.policy) + "\")");
  }

  bool started_all() const {
    return started_all_ ||
           (started_all_ = std::all_of(children_.begin(), children_.end(),
                                       [](const Child& c) { return c.ready || c.restarts > 0; }));
  }

  static void reclaim_shm() {
    const shm::ReclaimReport report = shm::reclaim_dev_shm();
    if (report.removed_count() > 0) {
      say("reclaimed " + std::to_string(report.removed_count()) + " Fast DDS files (" +
          std::to_string(report.removed_bytes() / 1024) + " KiB) of dead processes from /dev/shm");
    }
  }

  // SIGINT to every child, SIGKILL to those still running after the grace period.
  void stop_all() {
    stopping_ = true;
    for (auto& c : children_) {
      c.restart_at.reset();
      if (c.running()) kill(c.pid, SIGINT);
    }
    const auto grace_until = Steady::now() + std::chrono::duration_cast<Steady::duration>(
                                                 std::chrono::duration<double>(args_.grace_s));
    bool killed = false;
    while (std::any_of(children_.begin(), children_.end(),
                       [](const Child& c) { return c.running(); })) {
      if (!killed && Steady::now() >= grace_until) {
        for (auto& c : children_) {
          if (c.running()) {
            note(c, "process '" + c.name() + "' still runs " + format_seconds(args_.grace_s) +
                        " after SIGINT: SIGKILL");
            kill(c.pid, SIGKILL);
          }
        }
        killed = true;
      }
      wait_events(std::chrono::milliseconds(100));  // a second SIGINT changes nothing
    }
    // Output written just before the end.
    for (auto& c : children_) {
      if (c.out_fd >= 0) read_output(c);
    }
    // The live processes kept writing to a killed one's transport ports until they stopped
    // (until its DDS lease ran out), which kept those files within the reclaimer's grace: once
    // nothing runs, they are reclaimed after it.
    if (killed_any_) reclaim_at_ = Steady::now() + kTransportGrace;
  }

  const CommonOptions& common_;
  const LaunchArgs& args_;
  fs::path log_dir_;
  std::vector<Child> children_;
  int signal_fd_ = -1;
  bool stopping_ = false;
  mutable bool started_all_ = false;
  bool killed_any_ = false;  // a child was killed by a signal during this launch
  std::optional<Steady::time_point> reclaim_at_;  // a second reclaim after a process was killed
  const std::string self_ = fs::read_symlink("/proc/self/exe").string();
};

// $XDG_STATE_HOME/fovea/launch/GRAPH-YYYYmmdd-HHMMSS, else ./fovea-logs/GRAPH-...; "-2", "-3"...
// when that exists (two launches in one second).
fs::path default_log_dir(const std::string& graph) {
  const char* state = std::getenv("XDG_STATE_HOME");
  const fs::path base = state != nullptr && *state != '\0' ? fs::path(state) / "fovea" / "launch"
                                                           : fs::path("fovea-logs");
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  localtime_r(&now, &tm);
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "%Y%m%d-%H%M%S", &tm);
  const std::string name = graph + "-" + stamp;
  fs::path dir = base / name;
  std::error_code ec;
  for (int i = 2; fs::exists(dir, ec); ++i) dir = base / (name + "-" + std::to_string(i));
  return dir;
}

}  // namespace

int launch_graph(const CommonOptions& common, const LaunchArgs& launch) {
  // SIGINT, SIGTERM and SIGCHLD come through a signalfd in the supervisor's poll loop. Blocked
  // before anything else so that no signal is lost or handled elsewhere.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGCHLD);
  sigprocmask(SIG_BLOCK, &signals, nullptr);

  // The whole graph is validated first: an error in any process starts none.
  PluginRegistry registry;
  load_plugins(common, registry);
  GraphSpec graph;
  std::vector<ResolvedComponent> components;
  if (!load_graph(registry, launch.graph, "", launch.args, graph, components)) return 1;
  if (graph.processes.empty()) {
    std::cerr << launch.graph << ": graph '" << graph.name
              << "' has no <process>; nothing to launch\n";
    return 1;
  }
  const fs::path log_dir =
      launch.log_dir.empty() ? default_log_dir(graph.name) : fs::path(launch.log_dir);
  std::error_code ec;
  fs::create_directories(log_dir, ec);
  if (ec || !fs::is_directory(log_dir)) {
    std::cerr << "--log-dir '" << log_dir.string() << "': cannot create the folder"
              << (ec ? ": " + ec.message() : "") << "; nothing was started\n";
    return 2;
  }
  const int signal_fd = signalfd(-1, &signals, SFD_CLOEXEC | SFD_NONBLOCK);
  if (signal_fd < 0) {
    std::cerr << "launch: signalfd: " << std::strerror(errno) << "\n";
    return 1;
  }
  std::string names;
  for (const auto& p : graph.processes) {
    names +=
        (names.empty() ? "" : ", ") + p.name + " (restart=" + to_string(p.restart.policy) + ")";
  }
  say("graph '" + graph.name + "' on DDS domain " + std::to_string(launch.domain) + ": " + names +
      "; logs in " + fs::absolute(log_dir).string());
  int rc = 0;
  {
    Supervisor supervisor(common, launch, graph, log_dir);
    rc = supervisor.run(signal_fd);
  }
  close(signal_fd);
  say("stopped; logs in " + fs::absolute(log_dir).string());
  return rc;
}

}  // namespace fovea::cli
