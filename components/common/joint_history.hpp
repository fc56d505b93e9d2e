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

  /// How at_time() found the joints.
  enum class Match { none, exact, interpolated, newest_before, oldest };

  /// The joints at `stamp_ns`, into `out`: the sample stamped so (sim_head stamps the joint state
  /// like the frame); else interpolated between the samples either side of it, positions and
  /// velocities linearly (a motor board's joint states between two images; or an image's own
  /// joint state lost: one sent while a link was still down, 40 ms before its image, whose
  /// newest joint state before it is from before the outage, a second old, while the head's
  /// watchdog stopped it 3 deg away, which sent the loop to the tilt limit in multihost_test);
  /// else the newest one before it; else the oldest kept.
  Match at_time(std::int64_t stamp_ns, msg::JointState& out) const noexcept {
    const msg::JointState* after = nullptr;
    const std::size_t n = next_ < kCapacity ? next_ : kCapacity;
    for (std::size_t i = 0; i < n; ++i) {
      const msg::JointState& s = states_[(next_ - 1 - i) % kCapacity];  // newest first
      const std::int64_t t = s.hdr().stamp_ns();
      if (t == stamp_ns) {
        out = s;
        return Match::exact;
      }
      if (t < stamp_ns) {
        out = s;
        if (after == nullptr) return Match::newest_before;
        const double f =
            static_cast<double>(stamp_ns - t) / static_cast<double>(after->hdr().stamp_ns() - t);
        const auto mix = [f](double a, double b) { return a + f * (b - a); };
        out.hdr().stamp_ns(stamp_ns);
        out.pan_deg(mix(s.pan_deg(), after->pan_deg()));
        out.tilt_deg(mix(s.tilt_deg(), after->tilt_deg()));
        out.left_vergence_deg(mix(s.left_vergence_deg(), after->left_vergence_deg()));
        out.right_vergence_deg(mix(s.right_vergence_deg(), after->right_vergence_deg()));
        out.pan_deg_s(mix(s.pan_deg_s(), after->pan_deg_s()));
        out.tilt_deg_s(mix(s.tilt_deg_s(), after->tilt_deg_s()));
        out.left_vergence_deg_s(mix(s.left_vergence_deg_s(), after->left_vergence_deg_s()));
        out.right_vergence_deg_s(mix(s.right_vergence_deg_s(), after->right_vergence_deg_s()));
        return Match::interpolated;
      }
      after = &s;
    }
    if (after == nullptr) return Match::none;
    out = *after;
    return Match::oldest;
  }

 private:
  std::array<msg::JointState, kCapacity> states_{};
  std::size_t next_ = 0;
};

}  // namespace fovea::components
