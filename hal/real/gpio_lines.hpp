#pragma once
// The seam between the stepper board logic and the GPIO hardware: logical line levels
// (active = true), polarity handled below the seam. One libgpiod implementation for the
// real board, one recording fake for tests (there is no GPIO chip on the build machine).

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace fovea::hal::real {

class GpioLines {
 public:
  virtual ~GpioLines() = default;
  /// Drives output line `offset` active or inactive. `t_ns` is the planned time of the
  /// edge, for recording; hardware writes happen when called.
  virtual void set(unsigned offset, bool active, std::int64_t t_ns) noexcept = 0;
  /// Reads input line `offset`; true when active.
  virtual bool get(unsigned offset, std::int64_t t_ns) noexcept = 0;
};

struct LineRequest {
  unsigned offset = 0;
  bool active_low = false;
};

/// Lines of one chip requested through libgpiod 1.6.
class GpiodLines final : public GpioLines {
 public:
  /// Opens `chip` (a name such as "gpiochip0", or a path such as "/dev/gpiochip0") and
  /// requests the outputs (driven inactive) and inputs under `consumer`. Throws
  /// std::runtime_error naming the chip, the line and errno's text on failure.
  GpiodLines(const std::string& chip, const std::vector<LineRequest>& outputs,
             const std::vector<LineRequest>& inputs, const std::string& consumer);
  ~GpiodLines() override;
  GpiodLines(const GpiodLines&) = delete;
  GpiodLines& operator=(const GpiodLines&) = delete;

  void set(unsigned offset, bool active, std::int64_t t_ns) noexcept override;
  bool get(unsigned offset, std::int64_t t_ns) noexcept override;

  /// Write or read failures since opening (reported, never thrown, on the step path).
  std::uint64_t io_errors() const noexcept { return io_errors_; }

 private:
  struct Line;
  Line* find(unsigned offset) noexcept;

  struct Chip;
  std::unique_ptr<Chip> chip_;
  std::vector<Line> lines_;
  std::uint64_t io_errors_ = 0;
};

/// What a GPIO chip says about itself.
struct GpioChipInfo {
  std::string name;
  std::string label;
  unsigned num_lines = 0;
};
/// Opens a chip read-only-ish (no line is requested) and describes it; throws
/// std::runtime_error if it cannot be opened.
GpioChipInfo probe_gpio_chip(const std::string& chip);

}  // namespace fovea::hal::real
