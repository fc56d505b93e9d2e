#pragma once
// Reclaims the shared-memory files that dead Fast DDS processes left in /dev/shm, and never a live
// process's files.
//
// What Fast DDS 2.9 (Debian's 2.9.1) leaves, checked on this machine by running a graph, reading
// /dev/shm, /proc/locks and /proc/PID/maps, and kill -9:
//   fast_datasharing_<GUID prefix>_<entity id>  data-sharing pools: one per writer (its samples,
//       ~20 MB for a stereo image topic) and one per reader (its notification segment). The prefix
//       is printed as 12 dotted hex bytes, 01.0f.HH.HH.PP.PP.RR.RR.II.II.II.II: vendor eProsima
//       (01.0f), a host id, the low 16 bits of the creating process's pid (little endian), 16
//       random bits (SystemInfo::unique_process_id), and the participant id. Nothing locks them.
//       The owner maps its files for as long as it lives; peers map them too (readers map a
//       writer's pool read-only, writers map a reader's notification segment).
//   fastrtps_<16 hex>, fastrtps_<16 hex>_el  a shared-memory transport segment and its lock file,
//       flock()ed by the owner while it lives (visible in /proc/locks).
//   fastrtps_port<N>, fastrtps_port<N>_el or _sl, sem.fastrtps_port<N>_mutex  a transport port,
//       its listener's lock file (flock()ed, exclusive or shared) and its POSIX semaphore.
// After kill -9 every one of them stays: `fastdds shm clean` removes only the fastrtps_* kind.
//
// A data-sharing file's owner is taken as alive when a live process whose pid (in any of its pid
// namespaces) has the name's low 16 bits maps the file or holds it open, or cannot be inspected.
// (Process start times are not compared with file times: a clock stepped forward after boot, as
// on a robot without a real-time clock, would make a live owner look younger than its files.)
//
// a transport file's owner is alive while its lock file is locked; a port left without its lock
// file (its listener exited, a dead sender's reference kept it) while any process maps it.
// Transport files younger than a grace period are kept: their owner may be between creating a
// file and locking it.

#include <cstdint>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

namespace fovea::shm {

/// One live process as the reclaimer sees it.
struct ProcessView {
  int pid = 0;
  std::vector<int> ns_pids;  ///< its pid in each pid namespace it is in (NSpid), outermost first
  bool inspectable = true;   ///< false: its maps and fds could not be read (another user's)
  std::set<std::string> files;  ///< names in the reclaimed directory it maps or holds open
};

/// The processes and file locks of the machine at one moment.
struct SystemView {
  std::vector<ProcessView> processes;
  /// (device, inode) of every file some process holds a flock() or POSIX lock on.
  std::set<std::pair<std::uint64_t, std::uint64_t>> locked;
  /// Processes holding a lock on some file of the reclaimed directory's filesystem: every live
  /// Fast DDS participant with the shared-memory transport does (its ports' lock files).
  std::set<int> lock_holders;
};

/// Reads /proc: every process, what it maps or holds open inside `dir`, and /proc/locks.
SystemView read_system(const std::string& dir);

struct ReclaimOptions {
  double grace_s = 5.0;  ///< files changed less than this long ago are kept
  bool dry_run = false;  ///< decide and report, remove nothing
  /// When set, only data-sharing files of these names may be removed: the names listed before
  /// the processes were read. A file created after that (its owner had not opened it when its
  /// maps and fds were read) would look ownerless; removing one broke a live graph's data
  /// sharing when another fovea process started (suite_run_test: "Failed to open segment").
  const std::set<std::string>* listed_before = nullptr;
};

/// What happened to one file.
struct FileOutcome {
  std::string name;
  std::uintmax_t bytes = 0;
  bool removed = false;
  std::string reason;  ///< why it was removed or kept, for people
};

struct ReclaimReport {
  std::vector<FileOutcome> files;  ///< Fast DDS files only, in name order; others are not listed
  std::uintmax_t removed_bytes() const;
  std::size_t removed_count() const;
};

/// The owner of a data-sharing file: the pid bits and the participant, from its name.
struct DataSharingName {
  std::uint16_t pid_low16 = 0;
  std::uint16_t host_id = 0;
  std::uint32_t participant_id = 0;
};
/// Parses "fast_datasharing_01.0f.HH.HH.PP.PP.RR.RR.II.II.II.II_E.E.E.K"; nullopt for anything
/// else (another vendor, a malformed prefix).
std::optional<DataSharingName> parse_datasharing_name(const std::string& name);

/// Decides for every Fast DDS file in `dir` against `system` and removes the dead ones' files
/// (unless dry_run). `now_s` is the current time since the epoch.
ReclaimReport reclaim(const std::string& dir, const SystemView& system,
                      const ReclaimOptions& options, double now_s);

/// reclaim() of /dev/shm against read_system(), now. Never throws: a directory that cannot be
/// read gives an empty report.
ReclaimReport reclaim_dev_shm(const ReclaimOptions& options = {});

/// reclaim_dev_shm() with one line on stderr when it removed something: what a process runs
/// before it creates its own participant, so a graph restarted after a crash frees the crashed
/// run's memory.
void reclaim_before_participant();

}  // namespace fovea::shm
