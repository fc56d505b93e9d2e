#pragma once
// A recording fake of GpioLines that also simulates the mechanics behind the lines: each
// configured axis counts the STEP pulses sent while its driver is enabled, and its home
// switch is active while the axis is at or below the switch position.

#include <cstdint>
#include <vector>

#include "hal/real/gpio_lines.hpp"

namespace fovea::hal::real {

struct FakeAxis {
  unsigned step = 0, dir = 1, enable = 2, home = 3;
  std::int64_t position_steps = 0;            ///< true mechanical position
  std::int64_t switch_at_steps = -1'000'000;  ///< home switch active at or below this
};

class FakeGpioLines final : public GpioLines {
 public:
  struct Write {
    std::int64_t t_ns;
    unsigned offset;
    bool active;
  };

  explicit FakeGpioLines(std::vector<FakeAxis> axes);

  void set(unsigned offset, bool active, std::int64_t t_ns) noexcept override;
  bool get(unsigned offset, std::int64_t t_ns) noexcept override;

  const std::vector<FakeAxis>& axes() const noexcept { return axes_; }
  /// Rising STEP edges of axis `i` (times), while enabled.
  const std::vector<std::int64_t>& step_times(std::size_t i) const noexcept { return steps_[i]; }
  const std::vector<Write>& writes() const noexcept { return writes_; }
  bool level(unsigned offset) const noexcept;
  std::uint64_t unknown_line_accesses() const noexcept { return unknown_; }

 private:
  std::vector<FakeAxis> axes_;
  std::vector<std::vector<std::int64_t>> steps_;
  std::vector<Write> writes_;
  std::vector<bool> levels_;  // by offset
  std::uint64_t unknown_ = 0;
};

}  // namespace fovea::hal::real
