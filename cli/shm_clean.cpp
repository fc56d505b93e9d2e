// fovea shm-clean: removes the shared-memory files that dead Fast DDS processes left in /dev/shm
// (both the data-sharing pools and the shared-memory transport's files) and says, for each Fast DDS
// file, what it removed or kept and why. A fovea process does the same when it starts.
#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdio>
#include <memory>
#include <set>
#include <string>

#include "fovea/shm_reclaim.hpp"

namespace fovea::cli {
namespace {

struct ShmCleanOptions {
  std::string dir = "/dev/shm";
  bool dry_run = false;
  double grace_s = 5.0;
  bool quiet = false;
};

std::string size_text(std::uintmax_t bytes) {
  char buf[32];
  if (bytes >= 1'000'000) {
    std::snprintf(buf, sizeof buf, "%.1f MB", static_cast<double>(bytes) / 1e6);
  } else if (bytes >= 1000) {
    std::snprintf(buf, sizeof buf, "%.1f kB", static_cast<double>(bytes) / 1e3);
  } else {
    std::snprintf(buf, sizeof buf, "%ju B", bytes);
  }
  return buf;
}

int shm_clean(const ShmCleanOptions& o) {
  std::error_code ec;
  if (!std::filesystem::is_directory(o.dir, ec)) {
    std::fprintf(stderr, "fovea shm-clean: --dir '%s' is not a directory\n", o.dir.c_str());
    return 2;
  }
  shm::ReclaimOptions options;
  options.dry_run = o.dry_run;
  options.grace_s = o.grace_s;
  // The files first, then the processes (shm::ReclaimOptions::listed_before).
  std::set<std::string> listed;
  for (const auto& entry : std::filesystem::directory_iterator(o.dir, ec)) {
    listed.insert(entry.path().filename().string());
  }
  options.listed_before = &listed;
  const double now_s =
      std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  const shm::ReclaimReport report = shm::reclaim(o.dir, shm::read_system(o.dir), options, now_s);
  // In a dry run nothing is removed: the files that would be count as removed in the summary.
  std::uintmax_t removed_bytes = 0, kept_bytes = 0;
  std::size_t removed = 0, kept = 0;
  int failures = 0;
  for (const auto& f : report.files) {
    const bool goes = f.removed || f.reason.rfind("would remove", 0) == 0;
    (goes ? removed_bytes : kept_bytes) += f.bytes;
    ++(goes ? removed : kept);
    if (f.reason.rfind("cannot remove", 0) == 0) ++failures;
    if (o.quiet && !goes) continue;
    std::printf("%-8s %-70s %9s  %s\n", f.removed ? "removed" : "kept", f.name.c_str(),
                size_text(f.bytes).c_str(), f.reason.c_str());
  }
  std::printf("fovea shm-clean: %s %zu files (%s), kept %zu files (%s) in %s\n",
              o.dry_run ? "would remove" : "removed", removed, size_text(removed_bytes).c_str(),
              kept, size_text(kept_bytes).c_str(), o.dir.c_str());
  return failures == 0 ? 0 : 1;
}

}  // namespace

void add_shm_clean_command(CLI::App& app) {
  const auto o = std::make_shared<ShmCleanOptions>();
  auto* cmd = app.add_subcommand(
      "shm-clean",
      "remove the /dev/shm files of dead Fast DDS processes; list what was removed and kept, and why");
  cmd->add_option("--dir", o->dir, "shared-memory folder (default /dev/shm)");
  cmd->add_flag("--dry-run", o->dry_run, "decide and list, remove nothing");
  cmd->add_option("--grace", o->grace_s,
                  "keep transport files changed less than this many seconds ago (default 5)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_flag("--quiet", o->quiet, "list only the files removed");
  cmd->callback([o] { throw CLI::RuntimeError(shm_clean(*o)); });
}

}  // namespace fovea::cli
