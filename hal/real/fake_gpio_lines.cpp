#include "hal/real/fake_gpio_lines.hpp"

namespace fovea::hal::real {

FakeGpioLines::FakeGpioLines(std::vector<FakeAxis> axes)
    : axes_(std::move(axes)), steps_(axes_.size()), levels_(256, false) {
  writes_.reserve(1 << 16);
}

bool FakeGpioLines::level(unsigned offset) const noexcept {
  return offset < levels_.size() && levels_[offset];
}

void FakeGpioLines::set(unsigned offset, bool active, std::int64_t t_ns) noexcept {
  if (offset >= levels_.size()) {
    ++unknown_;
    return;
  }
  writes_.push_back({t_ns, offset, active});
  const bool rising = active && !levels_[offset];
  levels_[offset] = active;
  if (!rising) return;
  for (std::size_t i = 0; i < axes_.size(); ++i) {
    FakeAxis& a = axes_[i];
    if (a.step != offset || !levels_[a.enable]) continue;
    a.position_steps += levels_[a.dir] ? 1 : -1;
    steps_[i].push_back(t_ns);
  }
}

bool FakeGpioLines::get(unsigned offset, std::int64_t) noexcept {
  for (const FakeAxis& a : axes_)
    if (a.home == offset) return a.position_steps <= a.switch_at_steps;
  ++unknown_;
  return false;
}

}  // namespace fovea::hal::real
