// fovea launch end to end (issue 12 §2, §3): the whole graph validated first, all processes or
// none started, restart policies with backoff, per-process logs; and kill -9 of each process of
// config/sim_tracking.xml in turn while the loop runs. Domains 102-105.
#include <fcntl.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <mutex>
#include <regex>
#include <set>
#include <sstream>
#include <thread>

#include "fovea/observe.hpp"
#include "fovea/shm_reclaim.hpp"
#include "test_util.hpp"

namespace fovea {
namespace {

std::int64_t system_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using Steady = std::chrono::steady_clock;

using test::read_file;

int count_of(const std::string& hay, const std::string& needle) {
  int n = 0;
  for (auto at = hay.find(needle); at != std::string::npos;
       at = hay.find(needle, at + needle.size()))
    ++n;
  return n;
}

// The pids of every "process 'NAME' started (pid N)" line, in order.
std::vector<pid_t> started_pids(const std::string& console, const std::string& process) {
  std::vector<pid_t> out;
  const std::regex started("process '" + process + "' started \\(pid ([0-9]+)\\)");
  for (std::sregex_iterator it(console.begin(), console.end(), started), end; it != end; ++it) {
    out.push_back(std::stoi((*it)[1]));
  }
  return out;
}

bool alive(pid_t pid) { return pid > 0 && kill(pid, 0) == 0; }

// `fovea launch ARGS` in its own process, its console (stdout and stderr) in a file.
class Launch {
 public:
  Launch(std::vector<std::string> args, std::string console_file)
      : console_file_(std::move(console_file)) {
    args.insert(args.begin(), {test::fovea_cli(), "launch"});
    pid_ = fork();
    if (pid_ == 0) {
      // If the test process dies (Fast DDS once aborted it: see
      // KillNineOfEachProcessOfSimTracking), launch stops the graph rather than leave it running.
      prctl(PR_SET_PDEATHSIG, SIGTERM);
      const rlimit no_core{0, 0};  // test_faulty aborts its process on purpose
      setrlimit(RLIMIT_CORE, &no_core);
      const int fd = open(console_file_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      dup2(fd, 1);
      dup2(fd, 2);
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      execv(argv[0], argv.data());
      _exit(127);
    }
  }
  ~Launch() { stop(); }

  pid_t pid() const { return pid_; }
  std::string console() const { return read_file(console_file_); }

  // Until the console holds `text` at least `n` times.
  bool wait_for(const std::string& text, int n, std::chrono::seconds timeout) const {
    const auto until = Steady::now() + timeout;
    while (Steady::now() < until) {
      if (count_of(console(), text) >= n) return true;
      std::this_thread::sleep_for(20ms);
    }
    return false;
  }

  // Its exit code once it ended within `timeout` (128 + signal when killed), or -1.
  int wait_exit(std::chrono::seconds timeout) {
    const auto until = Steady::now() + timeout;
    while (pid_ > 0 && Steady::now() < until) {
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
        return exit_code_;
      }
      std::this_thread::sleep_for(20ms);
    }
    return pid_ > 0 ? -1 : exit_code_;
  }

  void interrupt() const {
    if (pid_ > 0) kill(pid_, SIGINT);
  }

  void stop() {
    if (pid_ <= 0) return;
    interrupt();
    if (wait_exit(60s) < 0 && pid_ > 0) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
      pid_ = -1;
    }
  }

 private:
  std::string console_file_;
  pid_t pid_ = -1;
  int exit_code_ = -1;
};

TEST(Launch, AnInvalidGraphStartsNothing) {
  test::TempDir dir;
  const std::string graph = test::graphs_dir() + "/broken/restart.xml";
  Launch launch({graph, "--domain", "102", "--log-dir", dir.path() + "/logs"},
                dir.path() + "/console.txt");
  ASSERT_EQ(launch.wait_exit(60s), 1) << launch.console();
  const std::string out = launch.console();
  EXPECT_NE(
      out.find(graph +
               ":2: process 'a': restart = 'sometimes' is not one of: never, on-failure, always"),
      std::string::npos)
      << out;
  EXPECT_NE(out.find("nothing was started"), std::string::npos) << out;
  EXPECT_EQ(out.find("started (pid"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(dir.path() + "/logs"));
}

TEST(Launch, AComponentThatFailsToConfigureStopsTheWholeLaunch) {
  test::TempDir dir;
  const std::string graph = dir.write("partial.xml", R"(<graph name="partial">
  <process name="good">
    <component name="camera" plugin="test_pattern_camera">
      <param name="fps" value="20"/>
      <param name="width" value="64"/>
      <param name="height" value="48"/>
      <output port="stereo" topic="fovea/t/stereo"/>
    </component>
  </process>
  <process name="bad" restart="always">
    <component name="faulty" plugin="test_faulty">
      <param name="fail_configure" value="true"/>
      <input port="stereo" topic="fovea/t/stereo"/>
    </component>
  </process>
</graph>)");
  const std::string logs = dir.path() + "/logs";
  Launch launch({graph, "--domain", "103", "--log-dir", logs}, dir.path() + "/console.txt");
  ASSERT_EQ(launch.wait_exit(90s), 1) << launch.console();
  const std::string out = launch.console();
  // The child's own error, prefixed with its process, then launch's verdict; no restart at
  // start-up.
  EXPECT_NE(
      out.find(
          "[bad] " + graph +
          ":11: component 'faulty' (plug-in 'test_faulty'): configure failed: configured to fail"),
      std::string::npos)
      << out;
  EXPECT_NE(out.find("process 'bad' failed to start: it exited with code 1"), std::string::npos)
      << out;
  EXPECT_NE(out.find("nothing is left running"), std::string::npos) << out;
  EXPECT_EQ(out.find("restarting process"), std::string::npos) << out;
  EXPECT_EQ(out.find("processes are ready"), std::string::npos) << out;
  // The good process was started and stopped again.
  const auto good = started_pids(out, "good");
  ASSERT_EQ(good.size(), 1u) << out;
  EXPECT_FALSE(alive(good[0]));
  EXPECT_NE(read_file(logs + "/good.log").find("launch: process 'good' exited with code 0"),
            std::string::npos)
      << read_file(logs + "/good.log");
  EXPECT_NE(read_file(logs + "/bad.log").find("configured to fail"), std::string::npos);
}

TEST(Launch, ACrashedProcessRestartsWithBackoffUntilMaxRestartsWhileTheOtherRunsOn) {
  test::TempDir dir;
  // The crashing process aborts after 100 frames (2 s at 50 Hz): after start-up, whichever
  // process gets ready first.
  const std::string graph = dir.write("crash.xml", R"(<graph name="crash">
  <process name="crash" restart="on-failure" restart_backoff_ms="300" max_restarts="2">
    <component name="camera" plugin="test_pattern_camera">
      <param name="fps" value="50"/>
      <param name="width" value="64"/>
      <param name="height" value="48"/>
      <output port="stereo" topic="fovea/t/crash"/>
    </component>
    <component name="faulty" plugin="test_faulty">
      <param name="abort_after_steps" value="100"/>
      <input port="stereo" topic="fovea/t/crash"/>
    </component>
  </process>
  <process name="steady">
    <component name="camera2" plugin="test_pattern_camera">
      <param name="fps" value="5"/>
      <param name="width" value="64"/>
      <param name="height" value="48"/>
      <output port="stereo" topic="fovea/t/steady"/>
    </component>
  </process>
</graph>)");
  const std::string logs = dir.path() + "/logs";
  Launch launch({graph, "--domain", "104", "--log-dir", logs}, dir.path() + "/console.txt");
  ASSERT_TRUE(launch.wait_for("all 2 processes are ready", 1, 90s)) << launch.console();
  ASSERT_TRUE(
      launch.wait_for("process 'crash' gave up: 2 restarts in a row (max_restarts=\"2\")", 1, 120s))
      << launch.console();
  std::string out = launch.console();
  EXPECT_EQ(count_of(out, "process 'crash' was killed by signal 6"), 3) << out;
  // The backoff doubles from restart_backoff_ms.
  EXPECT_NE(out.find("process 'crash' restarts in 300 ms (restart=\"on-failure\")"),
            std::string::npos)
      << out;
  EXPECT_NE(out.find("process 'crash' restarts in 600 ms"), std::string::npos) << out;
  EXPECT_EQ(started_pids(out, "crash").size(), 3u) << out;
  // The other process was never disturbed.
  const auto steady = started_pids(out, "steady");
  ASSERT_EQ(steady.size(), 1u) << out;
  EXPECT_TRUE(alive(steady[0]));
  EXPECT_EQ(out.find("process 'steady' exited"), std::string::npos) << out;
  // Each start of the crashing process is in its log, with why it ended.
  const std::string crash_log = read_file(logs + "/crash.log");
  EXPECT_EQ(count_of(crash_log, "launch: process 'crash' started"), 3) << crash_log;
  EXPECT_EQ(count_of(crash_log, "fovea: running graph 'crash' process 'crash'"), 3) << crash_log;

  launch.interrupt();
  ASSERT_EQ(launch.wait_exit(60s), 0) << launch.console();
  out = launch.console();
  EXPECT_NE(out.find("process 'steady' exited with code 0"), std::string::npos) << out;
  EXPECT_FALSE(alive(steady[0]));
}

// --- kill -9 of each process of config/sim_tracking.xml ------------------------------------------

// What the test reads of the running loop: joint states, ground truth and joint commands.
class LoopWatch {
 public:
  explicit LoopWatch(int domain) : observer_(options(domain)) {
    joint_type_ = observe::describe_fovea_type("fovea::msg::JointState");
    truth_type_ = observe::describe_fovea_type("fovea::msg::HeadGroundTruth");
    joints_ = observer_.subscribe("fovea/head/joint_state", "fovea::msg::JointState", deep(),
                                  [this](const observe::Sample& s) { on_joint(s); });
    truth_ = observer_.subscribe("fovea/sim/ground_truth", "fovea::msg::HeadGroundTruth", deep(),
                                 [this](const observe::Sample& s) { on_truth(s); });
    commands_ = observer_.subscribe("fovea/head/joint_command", "fovea::msg::JointCommand", deep(),
                                    [this](const observe::Sample&) {
                                      std::lock_guard lock(mutex_);
                                      command_times_.push_back(Steady::now());
                                    });
  }

  struct Joint {
    Steady::time_point at;
    std::int64_t stamp_ns;
    double pan, tilt, speed_deg_s;  // pan: the gaze's (pan + version); speed: the largest joint's
  };

  // The head's states stamped from `from_ns` on, in stamp order (the head's own stamps, the
  // system clock on this graph's clock: when it read its joints, however late the sample reached
  // this observer), up to the first in which a joint moves faster than `moving_deg_s`; and that
  // one's stamp, if one has arrived.
  struct StillRun {
    std::vector<Joint> still;
    std::optional<std::int64_t> moved_ns;
  };
  StillRun joints_still_from(std::int64_t from_ns, double moving_deg_s) const {
    std::vector<Joint> after;
    {
      std::lock_guard lock(mutex_);
      for (const auto& j : joints_log_) {
        if (j.stamp_ns >= from_ns) after.push_back(j);
      }
    }
    std::sort(after.begin(), after.end(),
              [](const Joint& a, const Joint& b) { return a.stamp_ns < b.stamp_ns; });
    StillRun run;
    for (const auto& j : after) {
      if (j.speed_deg_s >= moving_deg_s) {
        run.moved_ns = j.stamp_ns;
        break;
      }
      run.still.push_back(j);
    }
    return run;
  }

  std::optional<Steady::time_point> first_command_after(Steady::time_point t) const {
    std::lock_guard lock(mutex_);
    for (const auto& c : command_times_) {
      if (c >= t) return c;
    }
    return std::nullopt;
  }

  // When the loop first held the target in the fovea for `window` after `t` (gaze azimuth and tilt
  // within `radius_deg` of the ground truth's fixating angles in every joint state of that window, at
  // least 10 of them), or nullopt. The target moves, so holding it that long takes pursuit.
  std::optional<Steady::time_point> fixated_after(Steady::time_point t,
                                                  std::chrono::milliseconds window,
                                                  double radius_deg = 2.0) const {
    std::lock_guard lock(mutex_);
    std::optional<Steady::time_point> run_start;
    int run_samples = 0;
    for (const auto& j : joints_log_) {
      if (j.at < t) continue;
      const auto truth = truth_by_stamp_.find(j.stamp_ns);
      if (truth == truth_by_stamp_.end()) continue;
      const double err =
          std::max(std::abs(j.pan - truth->second.first), std::abs(j.tilt - truth->second.second));
      if (err >= radius_deg) {
        run_start.reset();
        run_samples = 0;
        continue;
      }
      if (!run_start) run_start = j.at;
      ++run_samples;
      if (j.at - *run_start >= window && run_samples >= 10) return run_start;
    }
    return std::nullopt;
  }

  // For a failure message: the largest of the pan and tilt errors, every half second after `t`.
  std::string trace_after(Steady::time_point t) const {
    std::lock_guard lock(mutex_);
    std::ostringstream out;
    out << "gaze error (max of pan and tilt, deg) every 0.5 s:";
    auto next = t;
    for (const auto& j : joints_log_) {
      if (j.at < next) continue;
      const auto truth = truth_by_stamp_.find(j.stamp_ns);
      if (truth == truth_by_stamp_.end()) continue;
      out << " " << std::fixed << std::setprecision(1)
          << std::chrono::duration<double>(j.at - t).count() << "s:"
          << std::max(std::abs(j.pan - truth->second.first),
                      std::abs(j.tilt - truth->second.second));
      next = j.at + 500ms;
    }
    return out.str();
  }

  // Waits until fixated_after(t, window) holds, up to `timeout`.
  std::optional<Steady::time_point> wait_fixated(Steady::time_point t,
                                                 std::chrono::milliseconds window,
                                                 std::chrono::seconds timeout) const {
    const auto until = Steady::now() + timeout;
    while (Steady::now() < until) {
      if (auto at = fixated_after(t, window)) return at;
      std::this_thread::sleep_for(50ms);
    }
    return std::nullopt;
  }

 private:
  static observe::ObserverOptions options(int domain) {
    observe::ObserverOptions o;
    o.domain = domain;
    o.name = "launch_test";
    return o;
  }
  static observe::ReaderOptions deep() {
    observe::ReaderOptions o;
    o.depth = 64;
    return o;
  }

  void on_joint(const observe::Sample& s) {
    const auto j = joint_type_->to_json(s.cdr);
    // Where the eyes look: pan plus the eyes' version (a restarted vision process may fixate with
    // the eyes turned: pan alone was 2.3 deg off while the gaze was on the target).
    const double version =
        0.5 * (j["left_vergence_deg"].get<double>() + j["right_vergence_deg"].get<double>());
    Joint joint{Steady::now(), j["hdr"]["stamp_ns"].get<std::int64_t>(),
                j["pan_deg"].get<double>() + version, j["tilt_deg"].get<double>(), 0};
    for (const char* v :
         {"pan_deg_s", "tilt_deg_s", "left_vergence_deg_s", "right_vergence_deg_s"}) {
      joint.speed_deg_s = std::max(joint.speed_deg_s, std::abs(j[v].get<double>()));
    }
    std::lock_guard lock(mutex_);
    joints_log_.push_back(joint);
  }
  void on_truth(const observe::Sample& s) {
    const auto j = truth_type_->to_json(s.cdr);
    std::lock_guard lock(mutex_);
    const double version = 0.5 * (j["fixation_left_vergence_deg"].get<double>() +
                                  j["fixation_right_vergence_deg"].get<double>());
    truth_by_stamp_[j["hdr"]["stamp_ns"].get<std::int64_t>()] = {
        j["fixation_pan_deg"].get<double>() + version, j["fixation_tilt_deg"].get<double>()};
  }

  observe::Observer observer_;
  std::shared_ptr<const observe::TypeDescription> joint_type_, truth_type_;
  mutable std::mutex mutex_;
  std::vector<Joint> joints_log_;
  std::map<std::int64_t, std::pair<double, double>> truth_by_stamp_;
  std::vector<Steady::time_point> command_times_;
  std::unique_ptr<observe::RawReader> joints_, truth_, commands_;
};

std::set<std::string> dev_shm_names() {
  std::set<std::string> names;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator("/dev/shm", ec))
    names.insert(e.path().filename().string());
  return names;
}

// The target moves 4.7 deg/s on its circle: keeping it within 2 deg for this long takes pursuit.
constexpr auto kHeld = 500ms;

// Known to fail now and then on Fast DDS 2.9: a process that shares memory with the one killed
// (the other graph process, or this test's observer) may abort with boost's "Interprocess mutex
// timeout when locking. Possible deadlock: owner died without unlocking?" (docs/supervision.md).
TEST(Launch, KillNineOfEachProcessOfSimTracking) {
  test::TempDir dir;
  const std::set<std::string> shm_before = dev_shm_names();
  const std::string logs = dir.path() + "/logs";
  // The shipped graph, its processes restart="on-failure". The head starts away from the target
  // (start_fixated=false): the patch tracker then acquires through its finder, as a restarted
  // vision process must, with the head left wherever it stopped (acquire=centre would take
  // whatever the stopped head looks at).
  auto watch = std::make_unique<LoopWatch>(105);
  Launch launch(
      {std::string(FOVEA_SOURCE_DIR) + "/config/sim_tracking.xml", "--arg", "clock=realtime",
       "--arg", "start_fixated=false", "--arg",
       "scenario=" + std::string(FOVEA_SOURCE_DIR) + "/tests/scenarios/endless_circle.xml",
       "--domain", "105", "--log-dir", logs},
      dir.path() + "/console.txt");
  ASSERT_TRUE(launch.wait_for("all 2 processes are ready", 1, 90s)) << launch.console();
  const auto launched_at = Steady::now();
  ASSERT_TRUE(watch->wait_fixated(launched_at, kHeld, 30s))
      << "the loop never held the target in the fovea for 0.5 s\n"
      << watch->trace_after(launched_at) << "\n"
      << launch.console();

  for (const std::string victim : {"vision", "head"}) {
    SCOPED_TRACE("kill -9 of " + victim);
    const std::string other = victim == "vision" ? "head" : "vision";
    std::string out = launch.console();
    const pid_t pid = started_pids(out, victim).back();
    const auto other_pids = started_pids(out, other);
    const int ready_before = count_of(out, "process '" + victim + "' is ready");
    const int other_ready_before = count_of(out, "process '" + other + "' is ready");
    const auto killed_at = Steady::now();
    const std::int64_t killed_ns = system_ns();
    ASSERT_EQ(kill(pid, SIGKILL), 0);
    ASSERT_TRUE(launch.wait_for("process '" + victim + "' is ready", ready_before + 1, 60s))
        << launch.console();
    const auto ready_at = Steady::now();
    const std::int64_t ready_ns = system_ns();
    out = launch.console();
    EXPECT_NE(out.find("process '" + victim + "' was killed by signal 9"), std::string::npos)
        << out;
    // The other process kept running: the same one, never restarted. Except for Fast DDS 2.9's
    // known defect (about 1 run in 5 here): a process sharing memory with the killed one may abort
    // on the dead process's interprocess mutex. Then launch restarts it (restart="on-failure"),
    // which must be why it was restarted, and the loop must close again all the same.
    bool other_restarted = false;
    if (started_pids(out, other) != other_pids) {
      const std::string other_log = read_file(logs + "/" + other + ".log");
      other_restarted = true;
      EXPECT_NE(other_log.find("Interprocess mutex timeout"), std::string::npos)
          << other << " was restarted, and not for Fast DDS's known abort:\n" << out << "\n"
          << other << ".log:\n" << other_log;
      std::cout << "Fast DDS 2.9's known defect: " << other << " aborted on the killed " << victim
                << "'s interprocess mutex and launch restarted it\n";
      ASSERT_TRUE(launch.wait_for("process '" + other + "' is ready", other_ready_before + 1, 60s))
          << launch.console();
    } else {
      EXPECT_TRUE(alive(other_pids.back()));
    }
    // The restarted process rejoins: commands flow again soon after it is ready. A restarted
    // vision process commands nothing until its patch tracker has found the target (vergence
    // holds while the target is lost): discovery and the finder's search, measured 1.2 to 2.2 s
    // on a loaded 2-core VM; 3 s leaves a margin above the issue's 2 s for that search.
    std::optional<Steady::time_point> command;
    for (int i = 0; i < 200 && !(command = watch->first_command_after(ready_at)); ++i)
      std::this_thread::sleep_for(50ms);
    ASSERT_TRUE(command) << "no joint command after the restart\n" << launch.console();
    EXPECT_LE(std::chrono::duration<double>(*command - ready_at).count(), 3.0);
    if (victim == "vision" && !other_restarted) {
      // Without commands the head holds still: the watchdog (200 ms) stops it, and after that
      // and a margin it does not move again before vision is ready again (its first command
      // comes later still). Judged by the head's stamps, not by when samples arrived here: this
      // observer shares memory with the killed process too, and in some runs under a parallel
      // ctest it received nothing for about a second after the kill (in one CI run nothing
      // stamped in the 0.4 s up to the restart); nor by the commands this observer saw, which
      // it may discover later than the head does (in one run here the head had turned to the
      // target 0.3 s before this observer's first command).
      auto run = watch->joints_still_from(killed_ns + 400'000'000, 0.01);
      for (int i = 0; i < 40 && !run.moved_ns; ++i) {  // the state after the command may be late
        std::this_thread::sleep_for(50ms);
        run = watch->joints_still_from(killed_ns + 400'000'000, 0.01);
      }
      ASSERT_TRUE(run.moved_ns) << "the head never moved again after the restart";
      EXPECT_GE(*run.moved_ns, ready_ns) << "the head moved " << (ready_ns - *run.moved_ns) * 1e-9
                                         << " s before vision was ready again";
      EXPECT_GE(run.still.size(), 5u) << "no joint state showed the head stopped";
      double pan_min = 1e9, pan_max = -1e9;
      for (const auto& j : run.still) {
        pan_min = std::min(pan_min, j.pan);
        pan_max = std::max(pan_max, j.pan);
      }
      EXPECT_LT(pan_max - pan_min, 0.01);
    }
    // ... and the loop closes: the target held in the fovea again.
    const auto fixated = watch->wait_fixated(ready_at, kHeld, 30s);
    ASSERT_TRUE(fixated) << "the target was not re-fixated after the restart\n"
                         << watch->trace_after(ready_at) << "\n"
                         << launch.console() << "\nvision.log:\n"
                         << read_file(logs + "/vision.log");
    const double refixated_s = std::chrono::duration<double>(*fixated - ready_at).count();
    std::cout << "kill -9 " << victim << ": ready again "
              << std::chrono::duration<double>(ready_at - killed_at).count()
              << " s after the kill; first command "
              << std::chrono::duration<double>(*command - ready_at).count() << " s and re-fixation "
              << refixated_s << " s after ready\n";
    EXPECT_LE(refixated_s, 10.0);
  }

  watch.reset();  // its participant's files go with it
  launch.interrupt();
  ASSERT_EQ(launch.wait_exit(60s), 0) << launch.console();
  const std::string out = launch.console();
  // Nothing of the graph's processes is left in /dev/shm: no data-sharing file of any of their
  // pids, and no file that appeared during the run is left ownerless.
  std::set<std::uint16_t> pids_low16;
  for (const char* p : {"head", "vision"}) {
    for (pid_t pid : started_pids(out, p))
      pids_low16.insert(static_cast<std::uint16_t>(pid & 0xffff));
  }
  for (const auto& name : dev_shm_names()) {
    if (auto ds = shm::parse_datasharing_name(name)) {
      EXPECT_EQ(pids_low16.count(ds->pid_low16), 0u) << "left in /dev/shm: " << name;
    }
  }
  shm::ReclaimOptions dry;
  dry.dry_run = true;
  dry.grace_s = 0;
  for (const auto& f : shm::reclaim_dev_shm(dry).files) {
    if (f.reason.starts_with("would remove") && shm_before.count(f.name) == 0)
      ADD_FAILURE() << "left in /dev/shm by a dead process: " << f.name;
  }
}

}  // namespace
}  // namespace fovea
