#include <gpiod.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

#include "hal/real/gpio_lines.hpp"

namespace fovea::hal::real {
namespace {

gpiod_chip* open_chip(const std::string& chip) {
  gpiod_chip* c = chip.find('/') != std::string::npos ? gpiod_chip_open(chip.c_str())
                                                      : gpiod_chip_open_by_name(chip.c_str());
  if (c == nullptr)
    throw std::runtime_error("GPIO chip '" + chip + "' cannot be opened: " + std::strerror(errno));
  return c;
}

}  // namespace

struct GpiodLines::Chip {
  gpiod_chip* handle = nullptr;
  ~Chip() {
    if (handle != nullptr) gpiod_chip_close(handle);  // also releases its lines
  }
};

struct GpiodLines::Line {
  unsigned offset = 0;
  bool active_low = false;
  bool output = false;
  gpiod_line* handle = nullptr;
};

GpiodLines::GpiodLines(const std::string& chip, const std::vector<LineRequest>& outputs,
                       const std::vector<LineRequest>& inputs, const std::string& consumer)
    : chip_(std::make_unique<Chip>()) {
  chip_->handle = open_chip(chip);
  auto request = [&](const LineRequest& r, bool output) {
    gpiod_line* line = gpiod_chip_get_line(chip_->handle, r.offset);
    // Polarity is applied here in software rather than with the ACTIVE_LOW request flag,
    // so the fake and the hardware see the same logical levels.
    const int rc = line == nullptr ? -1
                   : output
                       ? gpiod_line_request_output(line, consumer.c_str(), r.active_low ? 1 : 0)
                       : gpiod_line_request_input(line, consumer.c_str());
    if (rc != 0)
      throw std::runtime_error("GPIO chip '" + chip + "' line " + std::to_string(r.offset) +
                               " cannot be requested as " + (output ? "output" : "input") + ": " +
                               std::strerror(errno));
    lines_.push_back({r.offset, r.active_low, output, line});
  };
  for (const LineRequest& r : outputs) request(r, true);
  for (const LineRequest& r : inputs) request(r, false);
}

GpiodLines::~GpiodLines() = default;

GpiodLines::Line* GpiodLines::find(unsigned offset) noexcept {
  for (Line& l : lines_)
    if (l.offset == offset) return &l;
  return nullptr;
}

void GpiodLines::set(unsigned offset, bool active, std::int64_t) noexcept {
  Line* l = find(offset);
  if (l == nullptr || !l->output ||
      gpiod_line_set_value(l->handle, active != l->active_low ? 1 : 0) != 0)
    ++io_errors_;
}

bool GpiodLines::get(unsigned offset, std::int64_t) noexcept {
  Line* l = find(offset);
  const int value = l == nullptr ? -1 : gpiod_line_get_value(l->handle);
  if (value < 0) {
    ++io_errors_;
    return false;
  }
  return (value != 0) != l->active_low;
}

GpioChipInfo probe_gpio_chip(const std::string& chip) {
  gpiod_chip* c = open_chip(chip);
  GpioChipInfo info{gpiod_chip_name(c), gpiod_chip_label(c), gpiod_chip_num_lines(c)};
  gpiod_chip_close(c);
  return info;
}

}  // namespace fovea::hal::real
