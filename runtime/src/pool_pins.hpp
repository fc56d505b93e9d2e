#pragma once
// Keeps the loaned samples of a data-sharing writer readable after the writer is gone.
//
// With data sharing, a loaned sample lies inside the writer's pool, /dev/shm/fast_datasharing_*,
// which the reader's Fast DDS maps once per matched writer. When the writer leaves (its process
// exits, or deletes the writer), Fast DDS unmatches it and unmaps that pool at once, also while a
// component still holds a loan in it: the component then reads unmapped memory (measured here:
// SIGSEGV in a sink holding a stereo pair for 700 ms when the camera's process ended; in CI, the
// vision process of replay_test when `fovea replay` exited). Fast DDS 2.9 has no hook before the
// unmapping, and a copy of every image would give up the zero copy.
//
// So the runtime maps each writer's pool a second time, itself, read-only, and hands components a
// pointer to the same bytes through its own mapping: the same physical pages, no copy. Its mapping
// lives while some held sample uses it, whatever Fast DDS does with its own. A pool that is not a
// data-sharing file (a sample received over UDP lies in the reader's own history) is used as is.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <fastdds/rtps/common/Guid.h>

namespace fovea::dds {

/// One read-only mapping of a data-sharing pool file, unmapped when the last holder lets it go.
class PoolMapping {
 public:
  PoolMapping(const std::string& path, std::uint64_t inode, std::size_t offset, std::size_t length);
  ~PoolMapping();
  PoolMapping(const PoolMapping&) = delete;
  PoolMapping& operator=(const PoolMapping&) = delete;
  bool ok() const { return base_ != nullptr; }
  /// The sample `bytes` long at `offset`, its pages' tables made.
  const void* at(std::size_t offset, std::size_t bytes) const noexcept;
  const std::string& path() const { return path_; }
  /// False once the file was removed or replaced (its writer is gone).
  bool file_still_there() const;

 private:
  std::string path_;
  std::uint64_t inode_ = 0;
  std::size_t length_ = 0;
  const std::byte* base_ = nullptr;
};

/// The process's second mappings of the pools its readers take loans from.
class PoolPins {
 public:
  struct Pinned {
    const void* sample = nullptr;            ///< the same bytes, through `pin` when set
    std::shared_ptr<const PoolMapping> pin;  ///< hold while the sample is in use
  };
  /// `sample` (`bytes` long) as given by a take() of `writer`'s data; thread-safe. Never throws:
  /// when the pool cannot be mapped again, the sample is returned as is, unpinned.
  Pinned pin(const void* sample, std::size_t bytes,
             const eprosima::fastrtps::rtps::GUID_t& writer) noexcept;
  /// Number of pool mappings held now.
  std::size_t mapped() const;
  /// Times a sample's pool was looked up in /proc/self/maps: once per writer and reader's mapping
  /// of its pool, not per sample.
  std::size_t lookups() const;

 private:
  struct Entry {
    eprosima::fastrtps::rtps::GUID_t writer;
    std::uintptr_t lo = 0, hi = 0;  // Fast DDS's mapping of the pool, when `map` is set
    std::shared_ptr<PoolMapping> map;
  };
  void sweep();  // drops the mappings of departed writers that no sample uses any more
  mutable std::mutex mutex_;
  std::vector<Entry> entries_;
  std::size_t lookups_ = 0;
};

}  // namespace fovea::dds
