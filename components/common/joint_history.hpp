// The head's recent joint states, kept by the controller adapters (vergence, tracker) so that an
// image's result is combined with the joints at that image's stamp, not the newest ones: the
// image's processing takes time while the head moves on.
#pragma once

#include <array>
#include <cstdint>

#include "fovea/component.hpp"

namespace fovea::components {

/// The last kCapacity JointState samples, fixed-size (no allocation on the per-frame path).
class JointHistory {
 public:
  static constexpr std::size_t kCapacity = 32;

  /// Takes every unread sample of `input`.
  void drain(Input<msg::JointState>& input) noexcept {
    while (auto s = input.take()) add(*s);
  }

  void add(const msg::JointState& state) noexcept {
    states_[next_ % kCapacity] = state;
    ++next_;
  }

  bool empty() const noexcept { return next_ == 0; }

  /// The newest sample (undefined when empty()).
  const msg::JointState& latest() const noexcept { return states_[(next_ - 1) % kCapacity]; }

  /// The sample stamped `stamp_ns` (sim_head stamps the joint state like the frame); else the
  /// newest one not after it; else the oldest kept. nullptr when empty().
  const msg::JointState* at(std::int64_t stamp_ns) const noexcept {
    const msg::JointState* best = nullptr;
    const std::size_t n = next_ < kCapacity ? next_ : kCapacity;
    for (std::size_t i = 0; i < n; ++i) {
      const msg::JointState& s = states_[(next_ - 1 - i) % kCapacity];  // newest first
      if (s.hdr().stamp_ns() <= stamp_ns) return &s;
      best = &s;
    }
    return best;
  }

 private:
  std::array<msg::JointState, kCapacity> states_{};
  std::size_t next_ = 0;
};

}  // namespace fovea::components
