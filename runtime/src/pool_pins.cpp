#include "pool_pins.hpp"

#include <algorithm>
#include <cinttypes>
#include <cstdio>
#include <cstring>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

namespace fovea::dds {

namespace {

// The line of /proc/self/maps whose range holds `addr`, when it maps a data-sharing pool file.
struct PoolLine {
  std::uintptr_t lo = 0, hi = 0;
  std::size_t offset = 0;
  std::uint64_t inode = 0;
  std::string path;
};

bool find_pool_line(std::uintptr_t addr, PoolLine& out) {
  std::FILE* maps = std::fopen("/proc/self/maps", "re");
  if (maps == nullptr) return false;
  char line[1024];
  bool found = false;
  while (std::fgets(line, sizeof line, maps) != nullptr) {
    std::uintptr_t lo = 0, hi = 0;
    unsigned long long offset = 0, inode = 0;
    int path_at = 0;
    if (std::sscanf(line, "%" SCNxPTR "-%" SCNxPTR " %*s %llx %*s %llu %n", &lo, &hi, &offset,
                    &inode, &path_at) < 4) {
      continue;
    }
    if (addr < lo || addr >= hi) continue;
    std::string path = path_at > 0 ? std::string(line + path_at) : std::string();
    while (!path.empty() && (path.back() == '\n' || path.back() == ' ')) path.pop_back();
    if (path.rfind("/dev/shm/fast_datasharing_", 0) == 0) {
      out = {lo, hi, static_cast<std::size_t>(offset), inode, std::move(path)};
      found = true;
    }
    break;
  }
  std::fclose(maps);
  return found;
}

}  // namespace

PoolMapping::PoolMapping(const std::string& path, std::uint64_t inode, std::size_t offset,
                         std::size_t length)
    : path_(path), inode_(inode), length_(length) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return;
  struct stat st {};
  // The file must be the one Fast DDS maps (not a new file of the same name).
  if (::fstat(fd, &st) == 0 && static_cast<std::uint64_t>(st.st_ino) == inode) {
    void* p = ::mmap(nullptr, length, PROT_READ, MAP_SHARED, fd, static_cast<off_t>(offset));
    if (p != MAP_FAILED) base_ = static_cast<const std::byte*>(p);
  }
  ::close(fd);
}

PoolMapping::~PoolMapping() {
  if (base_ != nullptr) ::munmap(const_cast<std::byte*>(base_), length_);
}

const void* PoolMapping::at(std::size_t offset, std::size_t bytes) const noexcept {
  // A new mapping has no page tables: read through it, the first pass over each pool slot would
  // fault on every page inside a component's step (a 1.8 MB image is 450 faults, over the 250 us
  // that keeps a step on the DDS thread). One call makes those of the sample's pages at once, and
  // costs a walk of the page tables once they exist. (Kernels before 5.14 refuse it: the step
  // takes the faults.) Making all of a 20 MB pool's at once, on another thread, competed with the
  // steps on 2 cores: a reader at 100 Hz lost frames.
  static const auto page = static_cast<std::size_t>(::sysconf(_SC_PAGESIZE));
  const std::size_t first = offset / page * page;
  const std::size_t end = std::min(length_, offset + bytes);
  if (end > first)
    (void)::madvise(const_cast<std::byte*>(base_ + first), end - first, MADV_POPULATE_READ);
  return base_ + offset;
}

bool PoolMapping::file_still_there() const {
  struct stat st {};
  return ::stat(path_.c_str(), &st) == 0 && static_cast<std::uint64_t>(st.st_ino) == inode_;
}

PoolPins::Pinned PoolPins::pin(const void* sample, std::size_t bytes,
                               const eprosima::fastrtps::rtps::GUID_t& writer) noexcept {
  const auto addr = reinterpret_cast<std::uintptr_t>(sample);
  try {
    std::lock_guard lock(mutex_);
    // Fast DDS maps a writer's pool once for each reader matched with it, so a writer read by two
    // components of this process has two entries, one per mapping.
    for (const Entry& e : entries_) {
      if (e.writer != writer) continue;
      if (!e.map) return {sample, nullptr};  // this writer's samples are not in a pool file
      if (addr >= e.lo && addr < e.hi) return {e.map->at(addr - e.lo, bytes), e.map};
    }
    sweep();
    Entry entry;
    entry.writer = writer;
    PoolLine line;
    ++lookups_;
    if (find_pool_line(addr, line)) {
      auto map =
          std::make_shared<PoolMapping>(line.path, line.inode, line.offset, line.hi - line.lo);
      // A pool that cannot be mapped again (gone already) is remembered as unpinned, so that its
      // writer's later samples do not read /proc/self/maps each time.
      if (map->ok()) {
        entry.lo = line.lo;
        entry.hi = line.hi;
        entry.map = std::move(map);
      }
    }
    entries_.push_back(entry);
    if (!entry.map) return {sample, nullptr};
    return {entry.map->at(addr - entry.lo, bytes), entry.map};
  } catch (...) {  // allocation failure: the sample as Fast DDS gave it
    return {sample, nullptr};
  }
}

void PoolPins::sweep() {
  // A departed writer's pool file is removed (its owner's exit, or the reclaimer after a crash);
  // its mapping goes once no held sample uses it.
  std::erase_if(entries_, [](const Entry& e) {
    return e.map && e.map.use_count() == 1 && !e.map->file_still_there();
  });
}

std::size_t PoolPins::mapped() const {
  std::lock_guard lock(mutex_);
  return static_cast<std::size_t>(std::count_if(entries_.begin(), entries_.end(),
                                                [](const Entry& e) { return e.map != nullptr; }));
}

std::size_t PoolPins::lookups() const {
  std::lock_guard lock(mutex_);
  return lookups_;
}

}  // namespace fovea::dds
