#include "hal/real/gpio_head_motors.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <set>
#include <string>

#include "fovea/hal/detail/validate.hpp"

namespace fovea::hal::real {
namespace {

std::string axis_parameter(Joint j, const char* field) {
  return "axes." + std::string(to_string(j)) + "." + field;
}

// Stepping faster than this cannot be timed by a user-space thread.
constexpr double kMaxStepRateHz = 200'000.0;
// Safety net for one advance() call: more steps than this means time jumped far ahead.
constexpr int kMaxStepsPerAdvance = 1'000'000;

}  // namespace

GpioBoardConfig default_gpio_board_config() {
  GpioBoardConfig c;
  c.limits[index(Joint::pan)] = {-60.0, 60.0, 200.0, 2000.0};
  c.limits[index(Joint::tilt)] = {-30.0, 30.0, 200.0, 2000.0};
  c.limits[index(Joint::left_eye)] = {-30.0, 30.0, 200.0, 2000.0};
  c.limits[index(Joint::right_eye)] = {-30.0, 30.0, 200.0, 2000.0};
  for (Joint j : kAllJoints) {
    GpioAxisConfig& a = c.axes[index(j)];
    const unsigned base = 4 * static_cast<unsigned>(index(j));
    a.step_line = base;
    a.dir_line = base + 1;
    a.enable_line = base + 2;
    a.home_line = base + 3;
    a.home_switch_deg = c.limits[index(j)].min_deg - 2.0;  // just past the soft limit
  }
  return c;
}

void line_requests(const GpioBoardConfig& c, std::vector<LineRequest>& outputs,
                   std::vector<LineRequest>& inputs) {
  outputs.clear();
  inputs.clear();
  for (const GpioAxisConfig& a : c.axes) {
    outputs.push_back({a.step_line, a.step_active_low});
    outputs.push_back({a.dir_line, a.dir_active_low});
    outputs.push_back({a.enable_line, a.enable_active_low});
    inputs.push_back({a.home_line, a.home_active_low});
  }
}

GpioHeadMotors::GpioHeadMotors(const GpioBoardConfig& config, std::unique_ptr<GpioLines> lines)
    : config_(config),
      limits_(config.limits),
      lines_(std::move(lines)),
      guard_(config.limits, config.safety) {
  if (lines_ == nullptr)
    throw std::invalid_argument("parameter 'lines' = null; a GpioLines is required");
  detail::require_in<std::int64_t>("step_pulse_ns", config.step_pulse_ns, 100, 1'000'000);
  std::set<unsigned> used;
  for (Joint j : kAllJoints) {
    const GpioAxisConfig& a = config.axes[index(j)];
    const JointLimits& l = config.limits[index(j)];
    detail::require_positive(axis_parameter(j, "steps_per_deg"), a.steps_per_deg);
    detail::require_in(axis_parameter(j, "steps_per_deg x max_velocity_deg_s"),
                       a.steps_per_deg * l.max_velocity_deg_s, 1.0, kMaxStepRateHz);
    if (a.homing_direction != 1 && a.homing_direction != -1)
      detail::throw_out_of_range(axis_parameter(j, "homing_direction"), a.homing_direction,
                                 "{-1, +1}");
    detail::require_in(axis_parameter(j, "homing_velocity_deg_s"), a.homing_velocity_deg_s, 1e-3,
                       l.max_velocity_deg_s);
    detail::require_positive(axis_parameter(j, "homing_max_travel_deg"), a.homing_max_travel_deg);
    detail::require_in(axis_parameter(j, "home_switch_deg"), a.home_switch_deg, -360.0, 360.0);
    detail::require_in(axis_parameter(j, "park_deg"), a.park_deg, l.min_deg, l.max_deg);
    for (unsigned line : {a.step_line, a.dir_line, a.enable_line, a.home_line}) {
      if (!used.insert(line).second)
        detail::throw_out_of_range(axis_parameter(j, "lines"), line, "(each line used once)");
    }
    axes_[index(j)].planner = StepPlanner(l.max_acceleration_deg_s2 * a.steps_per_deg);
  }
  for (const GpioAxisConfig& a : config_.axes) {
    lines_->set(a.enable_line, false, 0);
    lines_->set(a.step_line, false, 0);
  }
  if (config_.threaded) thread_ = std::thread([this] { run(); });
}

GpioHeadMotors::~GpioHeadMotors() {
  {
    std::lock_guard lock(mutex_);
    quit_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
  for (const GpioAxisConfig& a : config_.axes) lines_->set(a.enable_line, false, now_ns_);
}

std::int64_t GpioHeadMotors::clock_ns() const noexcept {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

std::int64_t GpioHeadMotors::steps(Joint j, double deg) const noexcept {
  return std::llround(deg * config_.axes[index(j)].steps_per_deg);
}

double GpioHeadMotors::rate(Joint j, double deg_s) const noexcept {
  return std::abs(deg_s) * config_.axes[index(j)].steps_per_deg;
}

void GpioHeadMotors::enable(std::int64_t now_ns) noexcept {
  std::lock_guard lock(mutex_);
  for (const GpioAxisConfig& a : config_.axes) lines_->set(a.enable_line, true, now_ns);
  enabled_ = true;
}

void GpioHeadMotors::disable(std::int64_t now_ns) noexcept {
  std::lock_guard lock(mutex_);
  for (const GpioAxisConfig& a : config_.axes) lines_->set(a.enable_line, false, now_ns);
  enabled_ = false;
  for (Axis& a : axes_) {
    a.planner.halt();
    a.mode = ControlMode::idle;
    a.homing = Phase::idle;
  }
  guard_.disarm();
  if (homing_ == HomingState::homing) homing_ = HomingState::not_homed;
}

CommandResult GpioHeadMotors::command_position(Joint j, double position_deg,
                                               std::int64_t now_ns) noexcept {
  std::lock_guard lock(mutex_);
  const CommandResult r =
      guard_.check_position(j, position_deg, enabled_, homing_ == HomingState::homed, now_ns);
  if (r != CommandResult::accepted && r != CommandResult::clamped) return r;
  Axis& a = axes_[index(j)];
  a.mode = ControlMode::position;
  a.planner.move_to(steps(j, position_deg), rate(j, limits_[index(j)].max_velocity_deg_s),
                    config_.threaded ? clock_ns() : now_ns);
  wake_.notify_all();
  return r;
}

CommandResult GpioHeadMotors::command_velocity(Joint j, double velocity_deg_s,
                                               std::int64_t now_ns) noexcept {
  std::lock_guard lock(mutex_);
  const CommandResult r =
      guard_.check_velocity(j, velocity_deg_s, enabled_, homing_ == HomingState::homed, now_ns);
  if (r != CommandResult::accepted && r != CommandResult::clamped) return r;
  Axis& a = axes_[index(j)];
  const std::int64_t t = config_.threaded ? clock_ns() : now_ns;
  a.mode = ControlMode::velocity;
  // Velocity mode is a move toward the soft limit in that direction at the commanded
  // speed, so the limits hold without a separate check.
  const JointLimits& l = limits_[index(j)];
  if (velocity_deg_s == 0.0) {
    a.planner.stop(t);
  } else {
    a.planner.move_to(steps(j, velocity_deg_s > 0.0 ? l.max_deg : l.min_deg),
                      rate(j, velocity_deg_s), t);
  }
  wake_.notify_all();
  return r;
}

void GpioHeadMotors::stop_locked(std::int64_t t_ns) noexcept {
  for (Axis& a : axes_) {
    a.planner.stop(t_ns);
    a.mode = ControlMode::idle;
    if (a.homing != Phase::done) a.homing = Phase::idle;
  }
  guard_.disarm();
  if (homing_ == HomingState::homing) homing_ = HomingState::not_homed;
}

void GpioHeadMotors::stop(std::int64_t now_ns) noexcept {
  std::lock_guard lock(mutex_);
  stop_locked(config_.threaded ? clock_ns() : now_ns);
  wake_.notify_all();
}

void GpioHeadMotors::start_homing(std::int64_t now_ns) noexcept {
  std::lock_guard lock(mutex_);
  if (!enabled_) return;
  const std::int64_t t = config_.threaded ? clock_ns() : now_ns;
  guard_.disarm();
  homing_ = HomingState::homing;
  for (Joint j : kAllJoints) {
    Axis& a = axes_[index(j)];
    const GpioAxisConfig& c = config_.axes[index(j)];
    const std::int64_t travel = steps(j, c.homing_max_travel_deg);
    a.mode = ControlMode::homing;
    a.homing_start_steps = a.planner.position_steps();
    // Already on the switch: leave it first, so the edge is always met moving toward it.
    const bool on_switch = lines_->get(c.home_line, t);
    a.homing = on_switch ? Phase::back_off : Phase::seek;
    const int direction = on_switch ? -c.homing_direction : c.homing_direction;
    a.planner.move_to(a.planner.position_steps() + direction * travel,
                      rate(j, c.homing_velocity_deg_s), t);
  }
  wake_.notify_all();
}

void GpioHeadMotors::emit_step(std::size_t i, std::int64_t t_ns) noexcept {
  Axis& a = axes_[i];
  const GpioAxisConfig& c = config_.axes[i];
  const int level = (a.planner.next_direction() > 0) != c.invert_direction ? 1 : 0;
  if (level != a.dir_level) {
    lines_->set(c.dir_line, level == 1, t_ns);
    a.dir_level = level;
  }
  lines_->set(c.step_line, true, t_ns);
  if (config_.threaded) {
    const auto until =
        std::chrono::steady_clock::now() + std::chrono::nanoseconds(config_.step_pulse_ns);
    while (std::chrono::steady_clock::now() < until) {
    }
  }
  lines_->set(c.step_line, false, t_ns + config_.step_pulse_ns);
  a.planner.take_step();
}

void GpioHeadMotors::after_step(std::size_t i, std::int64_t t_ns) noexcept {
  Axis& a = axes_[i];
  const GpioAxisConfig& c = config_.axes[i];
  const Joint j = kAllJoints[i];
  const std::int64_t travelled = std::abs(a.planner.position_steps() - a.homing_start_steps);
  switch (a.homing) {
    case Phase::back_off:
      if (!lines_->get(c.home_line, t_ns)) {
        a.homing = Phase::seek;
        a.homing_start_steps = a.planner.position_steps();
        a.planner.move_to(
            a.planner.position_steps() + c.homing_direction * steps(j, c.homing_max_travel_deg),
            rate(j, c.homing_velocity_deg_s), t_ns);
      } else if (travelled > steps(j, c.homing_max_travel_deg)) {
        a.planner.stop(t_ns);
        a.homing = Phase::failed;
      }
      break;
    case Phase::seek:
      if (lines_->get(c.home_line, t_ns)) {
        // The switch edge defines the position, to within the one step just taken.
        a.planner.redefine_position(steps(j, c.home_switch_deg));
        a.planner.move_to(steps(j, c.park_deg), rate(j, c.homing_velocity_deg_s), t_ns);
        a.homing = Phase::park;
      } else if (travelled > steps(j, c.homing_max_travel_deg)) {
        a.planner.stop(t_ns);
        a.homing = Phase::failed;
      }
      break;
    default:
      break;
  }
}

void GpioHeadMotors::advance(std::int64_t until_ns) noexcept {
  for (int n = 0; n < kMaxStepsPerAdvance; ++n) {
    std::size_t next = axes_.size();
    std::int64_t next_ns = StepPlanner::kNever;
    for (std::size_t i = 0; i < axes_.size(); ++i) {
      const std::int64_t t = axes_[i].planner.next_step_ns();
      if (t < next_ns) {
        next_ns = t;
        next = i;
      }
    }
    if (next == axes_.size() || next_ns > until_ns || !enabled_) break;
    emit_step(next, next_ns);
    after_step(next, next_ns);
  }
  if (homing_ != HomingState::homing) return;
  bool all_done = true;
  for (Axis& a : axes_) {
    if (a.homing == Phase::park && a.planner.at_rest()) a.homing = Phase::done;
    // A seek or back-off that stopped without meeting its edge (stop(), limits) failed.
    if ((a.homing == Phase::seek || a.homing == Phase::back_off) && a.planner.at_rest())
      a.homing = Phase::failed;
    if (a.homing == Phase::failed) {
      homing_ = HomingState::failed;
      for (Axis& other : axes_) {
        other.planner.stop(until_ns);
        other.mode = ControlMode::idle;
      }
      return;
    }
    all_done = all_done && a.homing == Phase::done;
  }
  if (all_done) {
    homing_ = HomingState::homed;
    for (Axis& a : axes_) {
      a.mode = ControlMode::idle;
      a.homing = Phase::idle;
    }
  }
}

void GpioHeadMotors::update(std::int64_t now_ns) noexcept {
  std::lock_guard lock(mutex_);
  if (now_ns < now_ns_) return;
  const std::int64_t t = config_.threaded ? clock_ns() : now_ns;
  if (guard_.watchdog_expired(now_ns)) stop_locked(t);
  now_ns_ = now_ns;
  if (!config_.threaded) advance(now_ns);
  wake_.notify_all();
}

void GpioHeadMotors::run() {
  std::unique_lock lock(mutex_);
  while (!quit_) {
    const std::int64_t now = clock_ns();
    advance(now);
    std::int64_t next = StepPlanner::kNever;
    for (const Axis& a : axes_) next = std::min(next, a.planner.next_step_ns());
    // Sleep until the next step; wake early for new commands. The 10 ms cap lets homing
    // bookkeeping run even when no step is due.
    const std::int64_t wake_ns = std::min(next, now + 10'000'000);
    wake_.wait_for(lock, std::chrono::nanoseconds(std::max<std::int64_t>(0, wake_ns - now)));
  }
}

HeadState GpioHeadMotors::state() const noexcept {
  std::lock_guard lock(mutex_);
  HeadState s;
  s.stamp_ns = now_ns_;
  for (Joint j : kAllJoints) {
    const Axis& a = axes_[index(j)];
    const double spd = config_.axes[index(j)].steps_per_deg;
    s.joints[index(j)] = {static_cast<double>(a.planner.position_steps()) / spd,
                          a.planner.rate_steps_s() / spd};
    s.modes[index(j)] = a.mode;
  }
  s.enabled = enabled_;
  s.homing = homing_;
  s.safety = guard_.counters();
  return s;
}

std::unique_ptr<GpioHeadMotors> open_gpio_head_motors(const GpioBoardConfig& config) {
  std::vector<LineRequest> outputs, inputs;
  line_requests(config, outputs, inputs);
  return std::make_unique<GpioHeadMotors>(
      config, std::make_unique<GpiodLines>(config.chip, outputs, inputs, config.consumer));
}

}  // namespace fovea::hal::real
