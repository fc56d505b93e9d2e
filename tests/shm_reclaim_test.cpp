// Reclaiming what dead Fast DDS processes left in /dev/shm (runtime/src/shm_reclaim): the naming
// and ownership rules on a fake directory, then real fovea processes, one of them killed with -9.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/file.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <set>
#include <sstream>

#include "fovea/shm_reclaim.hpp"
#include "test_util.hpp"

namespace fovea {
namespace {

// A name as Fast DDS 2.9 writes it for a pool of a process whose pid has these low 16 bits.
std::string datasharing_name(int pid, const char* entity = "0.0.2.3") {
  char buf[128];
  std::snprintf(buf, sizeof buf, "fast_datasharing_01.0f.78.fd.%02x.%02x.20.12.01.00.00.00_%s",
                pid & 0xff, (pid >> 8) & 0xff, entity);
  return buf;
}

double ctime_of(const std::string& path) {
  struct stat st {};
  EXPECT_EQ(::stat(path.c_str(), &st), 0) << path;
  return static_cast<double>(st.st_ctim.tv_sec) + st.st_ctim.tv_nsec * 1e-9;
}

std::pair<std::uint64_t, std::uint64_t> id_of(const std::string& path) {
  struct stat st {};
  EXPECT_EQ(::stat(path.c_str(), &st), 0) << path;
  return {st.st_dev, st.st_ino};
}

const shm::FileOutcome* outcome(const shm::ReclaimReport& r, const std::string& name) {
  for (const auto& f : r.files) {
    if (f.name == name) return &f;
  }
  return nullptr;
}

bool exists(const test::TempDir& dir, const std::string& name) {
  return std::filesystem::exists(dir.path() + "/" + name);
}

// A pid that belonged to a process which has exited and been reaped.
int dead_pid() {
  const pid_t child = fork();
  if (child == 0) _exit(0);
  int status = 0;
  waitpid(child, &status, 0);
  return child;
}

TEST(ShmReclaimNames, ReadsTheOwnersPidBitsFromADataSharingName) {
  // As a graph process with pid 17221 (0x4345) named its pool on this machine.
  const auto n = shm::parse_datasharing_name(
      "fast_datasharing_01.0f.78.fd.45.43.20.12.00.00.00.00_0.0.2.3");
  ASSERT_TRUE(n.has_value());
  EXPECT_EQ(n->pid_low16, 0x4345);
  EXPECT_EQ(n->host_id, 0xfd78);
  EXPECT_EQ(n->participant_id, 0u);
  EXPECT_EQ(shm::parse_datasharing_name(datasharing_name(0x1234, "0.0.1c.c1"))->participant_id, 1u);
  for (const char* bad : {
           "fast_datasharing_01.0f.78.fd.45.43.20.12.00.00.00_0.0.2.3",      // 11 bytes
           "fast_datasharing_01.10.78.fd.45.43.20.12.00.00.00.00_0.0.2.3",   // another vendor
           "fast_datasharing_01.0f.78.fd.45.43.20.12.00.00.00.00_0.0.2",     // 3-part entity
           "fast_datasharing_01.0f.78.fd.4g.43.20.12.00.00.00.00_0.0.2.3",   // not hex
           "fast_datasharing_01.0f.78.fd.45.43.20.12.00.00.00.00.00_0.0.2.3",// 13 bytes
           "fast_datasharing_01.0f.78.fd.45.43.20.12.00.00.00.00",           // no entity
           "fastrtps_port7411"}) {
    EXPECT_FALSE(shm::parse_datasharing_name(bad).has_value()) << bad;
  }
}

// The rules against a made-up view of the machine, so that each case is exact.
TEST(ShmReclaimRules, RemovesOnlyWhatNoLiveOwnerHolds) {
  test::TempDir dir;
  const std::string live_pool = datasharing_name(0x1111);      // owner 0x1111 maps it
  const std::string dead_pool = datasharing_name(0x2222);      // owner gone, a peer maps it
  const std::string reused_pool = datasharing_name(0x3333);    // pid reused by another process
  const std::string hidden_pool = datasharing_name(0x4444);    // pid of a process we cannot read
  const std::string foreign = "fast_datasharing_01.10.78.fd.55.55.20.12.00.00.00.00_0.0.2.3";
  for (const auto& n : {live_pool, dead_pool, reused_pool, hidden_pool, foreign}) dir.write(n, "pool");
  dir.write("fastrtps_0123456789abcdef", "segment");
  dir.write("fastrtps_0123456789abcdef_el", "");
  dir.write("fastrtps_port7411", "port");
  dir.write("fastrtps_port7411_el", "");
  dir.write("sem.fastrtps_port7411_mutex", "sem");
  dir.write("fastrtps_port7413", "port");  // its lock is held
  dir.write("fastrtps_port7413_sl", "");
  dir.write("fastrtps_fedcba9876543210", "segment without a lock file");
  dir.write("fastrtps_port7421", "port");  // its listener left, a sender still maps it
  dir.write("sem.fastrtps_port7421_mutex", "sem");
  dir.write("another_program_segment", "not Fast DDS");
  const double created_s = ctime_of(dir.path() + "/" + live_pool);

  shm::SystemView system;
  system.processes.push_back({0x1111, {0x1111}, true, {live_pool, dead_pool, "fastrtps_port7421"}});
  system.processes.push_back({0x3333, {0x3333}, true, {"another_program_segment"}});
  system.processes.push_back({0x19999, {0x19999, 0x4444}, false, {}});  // 0x4444 in its container
  system.locked.insert(id_of(dir.path() + "/fastrtps_port7413_sl"));
  system.lock_holders = {0x1111, 0x19999};
  system.processes.push_back({1, {1}, false, {}});  // uninspectable, holds no lock: no Fast DDS

  shm::ReclaimOptions options;
  options.grace_s = 5;
  const auto report = shm::reclaim(dir.path(), system, options, created_s + 60);

  auto expect = [&](const std::string& name, bool removed, const std::string& why) {
    const auto* f = outcome(report, name);
    ASSERT_NE(f, nullptr) << name << " is not in the report";
    EXPECT_EQ(f->removed, removed) << name << ": " << f->reason;
    EXPECT_NE(f->reason.find(why), std::string::npos) << name << ": " << f->reason;
    EXPECT_EQ(exists(dir, name), !removed) << name;
  };
  expect(live_pool, false, "its owner, pid 4369, is alive and maps it");
  expect(dead_pool, true, "owner gone: no live process with pid bits 0x2222 maps it (still mapped by peer pid 4369)");
  expect(reused_pool, true, "owner gone");
  expect(hidden_pool, false, "pid 104857 may own it and cannot be inspected");
  expect(foreign, false, "not an eProsima GUID prefix");
  expect("fastrtps_0123456789abcdef", true, "lock file fastrtps_0123456789abcdef_el is not locked");
  expect("fastrtps_0123456789abcdef_el", true, "is not locked");
  expect("fastrtps_port7411", true, "lock file fastrtps_port7411_el is not locked");
  expect("fastrtps_port7411_el", true, "is not locked");
  expect("sem.fastrtps_port7411_mutex", true, "is not locked");
  expect("fastrtps_port7413", false, "lock file fastrtps_port7413_sl is locked");
  expect("fastrtps_port7413_sl", false, "is locked");
  expect("fastrtps_fedcba9876543210", false, "no lock file, and pid 104857 may map it (cannot be inspected)");
  expect("fastrtps_port7421", false, "no lock file, and pid 4369 maps it");
  expect("sem.fastrtps_port7421_mutex", false, "no lock file, and pid 4369 maps it");
  EXPECT_EQ(outcome(report, "another_program_segment"), nullptr);
  EXPECT_TRUE(exists(dir, "another_program_segment"));
  EXPECT_EQ(report.removed_count(), 7u);
  EXPECT_EQ(report.removed_bytes(), 2 * 4 + 7 + 4 + 3u);
}

TEST(ShmReclaimRules, KeepsTransportFilesWithinTheGracePeriodAndRemovesNothingInADryRun) {
  test::TempDir dir;
  dir.write("fastrtps_port7415", "port");
  dir.write("fastrtps_port7415_el", "");
  dir.write("fastrtps_port7423", "port");  // no lock file, and nobody maps it
  dir.write("sem.fastrtps_port7423_mutex", "sem");
  const double created_s = ctime_of(dir.path() + "/fastrtps_port7415_el");
  shm::ReclaimOptions options;
  options.grace_s = 5;
  // Fast DDS creates a lock file and flock()s it a moment later: a young unlocked one may be live.
  auto report = shm::reclaim(dir.path(), {}, options, created_s + 1);
  ASSERT_EQ(report.files.size(), 4u);
  for (const auto& f : report.files) {
    EXPECT_FALSE(f.removed) << f.name;
    EXPECT_NE(f.reason.find("grace period"), std::string::npos) << f.name << ": " << f.reason;
  }
  EXPECT_TRUE(exists(dir, "fastrtps_port7415"));
  const std::string pool = datasharing_name(0x2222);
  dir.write(pool, "pool");
  options.dry_run = true;
  report = shm::reclaim(dir.path(), {}, options, created_s + 60);
  ASSERT_EQ(report.files.size(), 5u);
  for (const auto& f : report.files) {
    EXPECT_FALSE(f.removed) << f.name;
    EXPECT_EQ(f.reason.rfind("would remove: owner gone", 0), 0u) << f.name << ": " << f.reason;
    EXPECT_TRUE(exists(dir, f.name)) << f.name;
  }
  EXPECT_NE(outcome(report, "fastrtps_port7423")->reason.find("no lock file, and no process maps it"),
            std::string::npos);
  options.dry_run = false;
  report = shm::reclaim(dir.path(), {}, options, created_s + 60);
  EXPECT_EQ(report.removed_count(), 5u);
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

// The real view of this machine (read_system) on a fake directory: this process maps one pool,
// holds one lock, and a reaped child owned the rest.
TEST(ShmReclaimSystem, SeesThisProcesssMappingsAndLocks) {
  test::TempDir dir;
  const std::string mine = datasharing_name(getpid());
  const std::string dead = datasharing_name(dead_pid());
  dir.write(dead, "pool of a dead process");
  const int fd = ::open((dir.path() + "/" + mine).c_str(), O_RDWR | O_CREAT, 0644);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(::ftruncate(fd, 4096), 0);
  void* map = ::mmap(nullptr, 4096, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  ASSERT_NE(map, MAP_FAILED);
  ::close(fd);  // the mapping alone must keep it, as it does for Fast DDS's pools
  dir.write("fastrtps_port7417", "port");
  const int lock = ::open((dir.path() + "/fastrtps_port7417_el").c_str(), O_RDONLY | O_CREAT, 0644);
  ASSERT_GE(lock, 0);
  ASSERT_EQ(::flock(lock, LOCK_EX | LOCK_NB), 0);

  const auto system = shm::read_system(dir.path());
  const auto self = std::find_if(system.processes.begin(), system.processes.end(),
                                 [](const shm::ProcessView& p) { return p.pid == getpid(); });
  ASSERT_NE(self, system.processes.end());
  EXPECT_TRUE(self->files.count(mine)) << "this process maps " << mine;
  EXPECT_TRUE(self->files.count("fastrtps_port7417_el")) << "and holds the lock file open";
  EXPECT_TRUE(system.locked.count(id_of(dir.path() + "/fastrtps_port7417_el")));
  EXPECT_TRUE(system.lock_holders.count(getpid()));

  shm::ReclaimOptions options;
  options.grace_s = 0;
  const double now_s =
      std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  auto report = shm::reclaim(dir.path(), system, options, now_s);
  EXPECT_FALSE(outcome(report, mine)->removed) << outcome(report, mine)->reason;
  EXPECT_TRUE(outcome(report, dead)->removed) << outcome(report, dead)->reason;
  EXPECT_FALSE(outcome(report, "fastrtps_port7417")->removed);

  // Once this process lets go, its files are a dead process's files too.
  ::munmap(map, 4096);
  ::close(lock);
  report = shm::reclaim(dir.path(), shm::read_system(dir.path()), options, now_s + 1);
  EXPECT_TRUE(outcome(report, "fastrtps_port7417")->removed) << outcome(report, "fastrtps_port7417")->reason;
  EXPECT_TRUE(outcome(report, "fastrtps_port7417_el")->removed);
  // This process is alive but no longer maps `mine`: a live process with the pid bits that does
  // not map the file is not its owner.
  EXPECT_TRUE(outcome(report, mine)->removed) << outcome(report, mine)->reason;
}

TEST(ShmCleanCli, ReportsWhatItRemovedAndKeptAndWhy) {
  test::TempDir dir;
  const std::string dead = datasharing_name(dead_pid());
  dir.write(dead, "pool");
  dir.write("fastrtps_port7419", "port");  // no lock file, just made: within the grace period
  auto r = test::run_command(test::fovea_cli() + " shm-clean --dir " + dir.path() + " --dry-run");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("would remove: owner gone"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("would remove 1 files (4 B), kept 1 files (4 B) in " + dir.path()),
            std::string::npos)
      << r.output;
  EXPECT_TRUE(exists(dir, dead));
  r = test::run_command(test::fovea_cli() + " shm-clean --dir " + dir.path());
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("removed  " + dead), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("kept     fastrtps_port7419"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("ago, within the 5.0 s grace period"), std::string::npos) << r.output;
  EXPECT_FALSE(exists(dir, dead));
  r = test::run_command(test::fovea_cli() + " shm-clean --dir " + dir.path() + "/nothing");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("--dir '" + dir.path() + "/nothing' is not a directory"), std::string::npos)
      << r.output;
}

std::vector<std::string> section(const std::string& output, const std::string& marker) {
  std::vector<std::string> lines;
  const auto at = output.find("@@" + marker + "\n");
  if (at == std::string::npos) return lines;
  std::istringstream in(output.substr(at + marker.size() + 3));
  for (std::string line; std::getline(in, line) && line.rfind("@@", 0) != 0;) {
    if (!line.empty()) lines.push_back(line);
  }
  return lines;
}

// A live graph process (domain 196) and one that is killed with -9 (domain 197); a third graph
// process starts on the dead one's domain and must reclaim the dead one's files only. (A live peer
// still mapping a dead process's pool is covered above, on a made-up view.)
TEST(ShmReclaimProcesses, AProcessStartingAfterAKillRemovesTheDeadOnesFilesAndNoLiveOnes) {
  const std::string graph = test::graphs_dir() + "/vision.xml";
  const std::string run = test::fovea_cli() + " run " + graph + " --arg fps=5";
  const std::string script = R"sh(
owned() {  # the files of pid $1: pools named with its pid bits, and transport files it locks
  bits=$(printf '%02x.%02x' $(( $1 & 255 )) $(( ($1 >> 8) & 255 )))
  ls /dev/shm | grep "^fast_datasharing_01\.0f\.[0-9a-f]*\.[0-9a-f]*\.$bits\."
  for l in $(ls -l /proc/$1/fd | grep -o 'fastrtps_[0-9a-z]*_[es]l$'); do
    b=${l%_?l}; ls /dev/shm | grep -x -e "$b" -e "${b}_el" -e "${b}_sl" -e "sem.${b}_mutex"
  done
}
pools() { owned $1 | grep -c '^fast_datasharing_'; }
)sh" + run + R"sh( --domain 196 --for 120 >a.log 2>&1 & A=$!
)sh" + run + R"sh( --domain 197 --for 120 >b.log 2>&1 & B=$!
trap 'kill -9 $A $B 2>/dev/null' EXIT
for i in $(seq 300); do [ "$(pools $A)" -ge 6 ] && [ "$(pools $B)" -ge 6 ] && break; sleep 0.1; done
sleep 6  # past the grace period of the transport's lock files
inodes() { for f in $(sort -u); do echo "$(stat -c %i /dev/shm/$f) $f"; done; }
owned $A | inodes >a.files; owned $B | inodes >b.files
kill -9 $B; wait $B
)sh" + "timeout 60 " + run + R"sh( --domain 197 --for 2 >c.log 2>&1; echo "c exit $?"
ls /dev/shm | inodes >left.files
kill -TERM $A; wait $A; echo "a exit $?"
sleep 5  # what A leaves, past the grace period
)sh" + test::fovea_cli() + R"sh( shm-clean >clean.log; echo "clean exit $?"
echo @@a; cat a.files; echo @@b; cat b.files; echo @@left; cat left.files; echo @@c; cat c.log
echo @@clean; cat clean.log; echo @@end
)sh";
  test::TempDir work;
  test::CommandResult r;
  std::vector<std::string> leftover;
  if (!test::run_with_private_shm("cd " + work.path() + " && " + script, r, leftover)) {
    GTEST_SKIP() << "cannot make a mount namespace here (unshare --mount)";
  }
  const auto a = section(r.output, "a");
  const auto b = section(r.output, "b");
  const auto left = section(r.output, "left");
  const std::set<std::string> a_set(a.begin(), a.end()), left_set(left.begin(), left.end());
  EXPECT_NE(r.output.find("c exit 0"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("a exit 0"), std::string::npos) << "the live process was hurt\n" << r.output;
  EXPECT_NE(r.output.find("that dead Fast DDS processes left in /dev/shm"), std::string::npos)
      << r.output;
  auto count = [](const std::vector<std::string>& names, const std::string& prefix) {
    return std::count_if(names.begin(), names.end(),
                         [&](const std::string& n) { return n.find(" " + prefix) != std::string::npos; });
  };
  ASSERT_GE(count(b, "fast_datasharing_"), 6) << r.output;
  EXPECT_GE(count(b, "fastrtps_"), 2) << r.output;
  ASSERT_GE(count(a, "fast_datasharing_"), 6) << r.output;
  // Files are "INODE NAME": a port name C took again after B is a new file.
  for (const auto& f : b) {
    // A port both processes listened on is still the live one's.
    if (!a_set.count(f)) {
      EXPECT_FALSE(left_set.count(f)) << "the dead process's " << f << " is left";
    }
  }
  for (const auto& f : a) EXPECT_TRUE(left_set.count(f)) << "the live process's " << f << " is gone";
  // What Fast DDS leaves after A's clean exit (ports the dead B held references to) goes too.
  EXPECT_NE(r.output.find("clean exit 0"), std::string::npos) << r.output;
  for (const auto& f : leftover) ADD_FAILURE() << "left in /dev/shm at the end: " << f;
}

}  // namespace
}  // namespace fovea
