#include "fovea/shm_reclaim.hpp"

#include <dirent.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

namespace fovea::shm {
namespace {

namespace fs = std::filesystem;

constexpr std::string_view kDataSharingPrefix = "fast_datasharing_";
constexpr std::string_view kTransportPrefix = "fastrtps_";
constexpr std::string_view kPortPrefix = "fastrtps_port";
constexpr std::string_view kSemaphorePrefix = "sem.fastrtps_port";

bool starts_with(std::string_view s, std::string_view p) { return s.substr(0, p.size()) == p; }
bool ends_with(std::string_view s, std::string_view p) {
  return s.size() >= p.size() && s.substr(s.size() - p.size()) == p;
}

std::optional<int> to_int(std::string_view s) {
  int v = 0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (r.ec != std::errc() || r.ptr != s.data() + s.size()) return std::nullopt;
  return v;
}

std::string hex16(std::uint16_t v) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "0x%04x", v);
  return buf;
}

std::string seconds(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f s", s);
  return buf;
}

std::string pid_list(const std::vector<int>& pids) {
  std::string out;
  for (int p : pids) out += (out.empty() ? "" : ", ") + std::to_string(p);
  return out;
}

// A name in /proc/PID/fd or /proc/PID/maps that lies directly inside `dir`, without the
// " (deleted)" the kernel appends once a file is unlinked.
std::optional<std::string> name_inside(std::string_view path, const std::string& dir) {
  if (ends_with(path, " (deleted)")) return std::nullopt;
  if (path.size() <= dir.size() + 1 || !starts_with(path, dir) || path[dir.size()] != '/') {
    return std::nullopt;
  }
  const std::string_view name = path.substr(dir.size() + 1);
  if (name.find('/') != std::string_view::npos) return std::nullopt;
  return std::string(name);
}

// Fills one process's view; false when the process went away meanwhile.
bool read_process(int pid, const std::string& dir, ProcessView& p) {
  const std::string base = "/proc/" + std::to_string(pid);
  p.pid = pid;
  {
    std::ifstream status(base + "/status");
    if (!status) return false;
    for (std::string line; std::getline(status, line);) {
      if (!starts_with(line, "NSpid:")) continue;
      std::istringstream ids(line.substr(6));
      for (int id; ids >> id;) p.ns_pids.push_back(id);
    }
    if (p.ns_pids.empty()) p.ns_pids.push_back(pid);
  }
  // The fds first, then the maps: a file that an owner had open when we listed the directory is
  // then seen in one of them, even if the owner maps it and closes the fd in between.
  if (DIR* fds = opendir((base + "/fd").c_str())) {
    while (const dirent* e = readdir(fds)) {
      if (e->d_name[0] == '.') continue;
      char target[4096];
      const std::string link = base + "/fd/" + e->d_name;
      const ssize_t n = readlink(link.c_str(), target, sizeof target - 1);
      if (n <= 0) continue;
      if (auto name = name_inside(std::string_view(target, static_cast<std::size_t>(n)), dir)) {
        p.files.insert(*name);
      }
    }
    closedir(fds);
  } else if (errno == ENOENT) {
    return false;
  } else {
    p.inspectable = false;
  }
  std::ifstream maps(base + "/maps");
  if (!maps) {
    p.inspectable = false;
    return true;
  }
  for (std::string line; std::getline(maps, line);) {
    // address perms offset dev inode path: the path starts at the first '/' after the inode.
    const auto slash = line.find('/');
    if (slash == std::string::npos) continue;
    if (auto name = name_inside(std::string_view(line).substr(slash), dir)) p.files.insert(*name);
  }
  return true;
}

struct FileStat {
  bool exists = false;
  std::uint64_t dev = 0, ino = 0;
  std::uintmax_t bytes = 0;
  double changed_s = 0;  // ctime: a file's creation, or a later change of its data or size
};

FileStat stat_file(const std::string& path) {
  FileStat f;
  struct stat st {};
  if (::lstat(path.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) return f;
  f.exists = true;
  f.dev = st.st_dev;
  f.ino = st.st_ino;
  f.bytes = static_cast<std::uintmax_t>(st.st_size);
  f.changed_s = static_cast<double>(st.st_ctim.tv_sec) + st.st_ctim.tv_nsec * 1e-9;
  return f;
}

bool is_hex16(std::string_view s) {
  return s.size() == 16 && std::all_of(s.begin(), s.end(), [](char c) {
           return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'z');
         });
}

// The shared-memory transport's files come in groups that live and die together: a segment and
// its lock, or a port, its lock(s) and its semaphore. The group's key is the segment's name.
std::optional<std::string> transport_group(const std::string& name) {
  std::string_view n = name;
  if (starts_with(n, kSemaphorePrefix) && ends_with(n, "_mutex")) {
    const std::string_view port = n.substr(4, n.size() - 4 - 6);  // "fastrtps_portN"
    if (to_int(port.substr(kPortPrefix.size()))) return std::string(port);
    return std::nullopt;
  }
  if (!starts_with(n, kTransportPrefix)) return std::nullopt;
  if (ends_with(n, "_el") || ends_with(n, "_sl")) n = n.substr(0, n.size() - 3);
  if (starts_with(n, kPortPrefix)) {
    if (to_int(n.substr(kPortPrefix.size()))) return std::string(n);
    return std::nullopt;
  }
  if (is_hex16(n.substr(kTransportPrefix.size()))) return std::string(n);
  return std::nullopt;
}

// A wrong-way remove would break a live peer, so a failure is reported rather than retried.
void remove_file(const std::string& dir, FileOutcome& f, const std::string& reason, bool dry_run) {
  if (dry_run) {
    f.removed = false;
    f.reason = "would remove: " + reason;
    return;
  }
  std::error_code ec;
  if (fs::remove(fs::path(dir) / f.name, ec)) {
    f.removed = true;
    f.reason = reason;
  } else if (ec) {
    f.reason = "cannot remove (" + ec.message() + "); " + reason;
  } else {
    f.reason = "already removed by another process";
  }
}

}  // namespace

std::uintmax_t ReclaimReport::removed_bytes() const {
  std::uintmax_t sum = 0;
  for (const auto& f : files) sum += f.removed ? f.bytes : 0;
  return sum;
}

std::size_t ReclaimReport::removed_count() const {
  return static_cast<std::size_t>(
      std::count_if(files.begin(), files.end(), [](const FileOutcome& f) { return f.removed; }));
}

std::optional<DataSharingName> parse_datasharing_name(const std::string& name) {
  if (!starts_with(name, kDataSharingPrefix)) return std::nullopt;
  const std::string_view rest = std::string_view(name).substr(kDataSharingPrefix.size());
  const auto underscore = rest.find('_');
  if (underscore == std::string_view::npos) return std::nullopt;
  const std::string_view prefix = rest.substr(0, underscore);
  const std::string_view entity = rest.substr(underscore + 1);
  std::uint8_t bytes[12];
  std::size_t at = 0;
  for (int i = 0; i < 12; ++i) {
    if (i > 0) {
      if (at >= prefix.size() || prefix[at] != '.') return std::nullopt;
      ++at;
    }
    if (at + 2 > prefix.size()) return std::nullopt;
    unsigned v = 0;
    const auto r = std::from_chars(prefix.data() + at, prefix.data() + at + 2, v, 16);
    if (r.ec != std::errc() || r.ptr != prefix.data() + at + 2) return std::nullopt;
    bytes[i] = static_cast<std::uint8_t>(v);
    at += 2;
  }
  if (at != prefix.size()) return std::nullopt;
  if (bytes[0] != 0x01 || bytes[1] != 0x0f) return std::nullopt;  // vendor eProsima
  // The entity id: four dotted numbers (Fast DDS prints them in hex, without padding).
  int parts = 0;
  for (std::size_t i = 0; i <= entity.size(); ++parts) {
    const auto dot = std::min(entity.find('.', i), entity.size());
    const std::string_view part = entity.substr(i, dot - i);
    unsigned v = 0;
    const auto r = std::from_chars(part.data(), part.data() + part.size(), v, 16);
    if (part.empty() || part.size() > 2 || r.ec != std::errc() ||
        r.ptr != part.data() + part.size()) {
      return std::nullopt;
    }
    i = dot + 1;
  }
  if (parts != 4) return std::nullopt;
  DataSharingName n;
  n.host_id = static_cast<std::uint16_t>(bytes[2] | (bytes[3] << 8));
  n.pid_low16 = static_cast<std::uint16_t>(bytes[4] | (bytes[5] << 8));
  n.participant_id = static_cast<std::uint32_t>(bytes[8]) | (static_cast<std::uint32_t>(bytes[9]) << 8) |
                     (static_cast<std::uint32_t>(bytes[10]) << 16) |
                     (static_cast<std::uint32_t>(bytes[11]) << 24);
  return n;
}

SystemView read_system(const std::string& dir) {
  SystemView view;
  std::error_code ec;
  const std::string canonical = fs::weakly_canonical(dir, ec).string();
  const std::string resolved = ec ? dir : canonical;
  if (DIR* proc = opendir("/proc")) {
    while (const dirent* e = readdir(proc)) {
      const auto pid = to_int(e->d_name);
      if (!pid) continue;
      ProcessView p;
      if (read_process(*pid, resolved, p)) view.processes.push_back(std::move(p));
    }
    closedir(proc);
  }
  // "1: FLOCK  ADVISORY  WRITE 17221 00:29:14 0 EOF": major and minor in hex, then the inode;
  // a waiter's line has "->" after the number.
  struct stat dir_st {};
  const bool have_dir = ::stat(resolved.c_str(), &dir_st) == 0;
  std::ifstream locks("/proc/locks");
  for (std::string line; std::getline(locks, line);) {
    std::istringstream words(line);
    std::vector<std::string> w;
    for (std::string s; words >> s;) w.push_back(s);
    if (w.size() < 6 || w[1] == "->") continue;
    const std::string& id = w[5];
    const auto c1 = id.find(':');
    const auto c2 = id.find(':', c1 + 1);
    if (c1 == std::string::npos || c2 == std::string::npos) continue;
    try {
      const unsigned maj = static_cast<unsigned>(std::stoul(id.substr(0, c1), nullptr, 16));
      const unsigned min = static_cast<unsigned>(std::stoul(id.substr(c1 + 1, c2 - c1 - 1), nullptr, 16));
      const std::uint64_t ino = std::stoull(id.substr(c2 + 1));
      const auto dev = static_cast<std::uint64_t>(makedev(maj, min));
      view.locked.insert({dev, ino});
      if (have_dir && dev == static_cast<std::uint64_t>(dir_st.st_dev)) {
        if (const auto pid = to_int(w[4])) view.lock_holders.insert(*pid);
      }
    } catch (const std::exception&) {
      continue;
    }
  }
  return view;
}

ReclaimReport reclaim(const std::string& dir, const SystemView& system,
                      const ReclaimOptions& options, double now_s) {
  ReclaimReport report;
  std::vector<std::string> names;
  if (DIR* d = opendir(dir.c_str())) {
    while (const dirent* e = readdir(d)) names.emplace_back(e->d_name);
    closedir(d);
  }
  std::sort(names.begin(), names.end());

  std::map<std::string, std::vector<std::string>> groups;  // transport files by segment
  for (const auto& name : names) {
    if (starts_with(name, kDataSharingPrefix)) {
      const FileStat st = stat_file(dir + "/" + name);
      if (!st.exists) continue;
      FileOutcome f{name, st.bytes, false, ""};
      const auto parsed = parse_datasharing_name(name);
      if (!parsed) {
        f.reason = "kept: not an eProsima GUID prefix in the name, owner unknown";
        report.files.push_back(std::move(f));
        continue;
      }
      if (options.listed_before != nullptr && options.listed_before->count(name) == 0) {
        f.reason = "kept: created after the processes were read";
        report.files.push_back(std::move(f));
        continue;
      }
      // The owner maps its file for as long as it lives; a live process with the same pid bits
      // that does not map it is another process (the pid was reused, or only its low bits match).
      std::vector<int> mappers;
      std::string kept;
      for (const auto& p : system.processes) {
        const bool maps = p.files.count(name) > 0;
        if (maps) mappers.push_back(p.pid);
        const bool pid_matches = std::any_of(p.ns_pids.begin(), p.ns_pids.end(), [&](int id) {
          return static_cast<std::uint16_t>(id & 0xffff) == parsed->pid_low16;
        });
        if (!pid_matches) continue;
        if (!p.inspectable) {
          kept = "kept: pid " + std::to_string(p.pid) + " may own it and cannot be inspected";
          break;
        }
        if (maps) {
          kept = "kept: its owner, pid " + std::to_string(p.pid) + ", is alive and maps it";
          break;
        }
      }
      if (!kept.empty()) {
        f.reason = kept;
      } else {
        std::string reason = "owner gone: no live process with pid bits " + hex16(parsed->pid_low16) +
                             " maps it";
        // Unlinking leaves a peer's mapping intact: Fast DDS itself unlinks a writer's pool at
        // the writer's deletion while readers still map it.
        if (!mappers.empty()) reason += " (still mapped by peer pid " + pid_list(mappers) + ")";
        remove_file(dir, f, reason, options.dry_run);
      }
      report.files.push_back(std::move(f));
    } else if (auto group = transport_group(name)) {
      groups[*group].push_back(name);
    }
  }

  for (const auto& [segment, members] : groups) {
    std::vector<std::pair<std::string, FileStat>> files;
    std::vector<std::string> locks_held, lock_files;
    double newest_s = 0;
    for (const auto& name : members) {
      const FileStat st = stat_file(dir + "/" + name);
      if (!st.exists) continue;
      newest_s = std::max(newest_s, st.changed_s);
      if (ends_with(name, "_el") || ends_with(name, "_sl")) {
        lock_files.push_back(name);
        if (system.locked.count({st.dev, st.ino})) locks_held.push_back(name);
      }
      files.emplace_back(name, st);
    }
    // A port whose listener is gone keeps its segment and semaphore after its lock file: a
    // process killed while it had the port open as a sender never drops its reference, so the
    // listener's clean exit leaves them (seen here after kill -9 of one of two graph processes).
    // Without a lock file, it is in use while any process maps it or holds it open. A process
    // that cannot be inspected (here: the container's init, even for root without
    // CAP_SYS_PTRACE) is taken as a possible user only if it holds locks in the directory, as
    // every live Fast DDS participant with the shared-memory transport does.
    std::string user;
    if (lock_files.empty()) {
      for (const auto& p : system.processes) {
        const bool uses = std::any_of(files.begin(), files.end(),
                                      [&](const auto& f) { return p.files.count(f.first) > 0; });
        if (uses || (!p.inspectable && system.lock_holders.count(p.pid) > 0)) {
          user = "kept: no lock file, and pid " + std::to_string(p.pid) +
                 (uses ? " maps it" : " may map it (cannot be inspected)");
          break;
        }
      }
    }
    std::string kept;
    if (!locks_held.empty()) {
      kept = "kept: lock file " + locks_held.front() + " is locked (its owner is alive)";
    } else if (!user.empty()) {
      kept = user;
    } else if (now_s - newest_s < options.grace_s) {
      // Fast DDS creates a lock file and flock()s it a moment later.
      kept = "kept: changed " + seconds(now_s - newest_s) + " ago, within the " +
             seconds(options.grace_s) + " grace period";
    }
    const std::string why = lock_files.empty()
                                ? "owner gone: no lock file, and no process maps it"
                                : "owner gone: lock file " + lock_files.front() + " is not locked";
    for (const auto& [name, st] : files) {
      FileOutcome f{name, st.bytes, false, kept};
      if (kept.empty()) remove_file(dir, f, why, options.dry_run);
      report.files.push_back(std::move(f));
    }
  }
  std::sort(report.files.begin(), report.files.end(),
            [](const FileOutcome& a, const FileOutcome& b) { return a.name < b.name; });
  return report;
}

ReclaimReport reclaim_dev_shm(const ReclaimOptions& options) {
  const std::string dir = "/dev/shm";
  try {
    // Reading every process costs a few milliseconds; a directory without Fast DDS files
    // (the usual case) is answered without it.
    bool any = false;
    std::set<std::string> listed;
    if (DIR* d = opendir(dir.c_str())) {
      while (const dirent* e = readdir(d)) {
        const std::string name = e->d_name;
        if (starts_with(name, kDataSharingPrefix)) listed.insert(name);
        if (starts_with(name, kDataSharingPrefix) || transport_group(name)) any = true;
      }
      closedir(d);
    }
    if (!any) return {};
    const double now_s =
        std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
    // The directory is listed before the processes are read (fds first, then maps): a file in the
    // listing was open or mapped by a live owner when its process was read.
    const SystemView system = read_system(dir);
    ReclaimOptions only_listed = options;
    only_listed.listed_before = &listed;
    return reclaim(dir, system, only_listed, now_s);
  } catch (const std::exception&) {
    return {};
  }
}

void reclaim_before_participant() {
  const ReclaimReport report = reclaim_dev_shm();
  if (report.removed_count() == 0) return;
  std::fprintf(stderr,
               "fovea: removed %zu files (%.1f MB) that dead Fast DDS processes left in /dev/shm\n",
               report.removed_count(), static_cast<double>(report.removed_bytes()) / 1e6);
}

}  // namespace fovea::shm
