// The last few samples of an input by their image's stamp, so that a controller adapter pairs one
// image's result with another input's result for the same image (tracker: the flow; vergence: the
// target; centroid: its guide), whichever arrived first.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>

namespace fovea::components {

/// The last N values added, each with its stamp; fixed-size (no allocation on the per-frame path).
template <class T, std::size_t N>
class StampedRing {
 public:
  void add(std::int64_t stamp_ns, const T& value) noexcept {
    Slot& s = slots_[next_++ % N];
    s.stamp_ns = stamp_ns;
    s.value = value;
    newest_ns_ = std::max(newest_ns_, stamp_ns);
  }

  /// The value stamped `stamp_ns`, else the newest one before it (that image was skipped);
  /// nullptr when none is kept.
  const T* at(std::int64_t stamp_ns) const noexcept {
    const Slot* best = nullptr;
    for (const Slot& s : slots_) {
      if (s.stamp_ns < 0 || s.stamp_ns > stamp_ns) continue;
      if (best == nullptr || s.stamp_ns > best->stamp_ns) best = &s;
    }
    return best != nullptr ? &best->value : nullptr;
  }

  /// The newest stamp ever added, -1 before the first: a value at or after a stamp has arrived.
  std::int64_t newest_ns() const noexcept { return newest_ns_; }

 private:
  struct Slot {
    std::int64_t stamp_ns = -1;
    T value{};
  };
  std::array<Slot, N> slots_{};
  std::size_t next_ = 0;
  std::int64_t newest_ns_ = -1;
};

}  // namespace fovea::components
