#include "vergence/vergence.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string>

namespace fovea::vergence {
namespace {

constexpr double kDegPerRad = 180.0 / std::numbers::pi;

void require_in(const char* name, double value, double lo, double hi, const char* range) {
  if (!(value >= lo && value <= hi)) {  // also rejects NaN
    std::ostringstream s;
    s << "vergence::Controller: parameter '" << name << "' = " << value << " is out of range "
      << range;
    throw std::invalid_argument(s.str());
  }
}

}  // namespace

double vergence_error_deg(double disparity_px, double focal_length_px) noexcept {
  return 2.0 * std::atan(disparity_px / (2.0 * focal_length_px)) * kDegPerRad;
}

EyeAngles split_eyes(double version_deg, double vergence_deg) noexcept {
  return {version_deg + 0.5 * vergence_deg, version_deg - 0.5 * vergence_deg};
}

Controller::Controller(const Config& c) : config_(c) {
  require_in("focal_length_px", c.focal_length_px, 1.0, 1e5, "[1, 100000]");
  require_in("image_width_px", c.image_width_px, 1.0, 16384.0, "[1, 16384]");
  require_in("kp_per_s", c.kp_per_s, 0.0, 1000.0, "[0, 1000]");
  require_in("ki_per_s2", c.ki_per_s2, 0.0, 1e4, "[0, 10000]");
  require_in("integral_limit_deg_s", c.integral_limit_deg_s, 0.0, 1e4, "[0, 10000]");
  require_in("integration_zone_deg", c.integration_zone_deg, 0.0, 180.0, "[0, 180]");
  require_in("max_velocity_deg_s", c.max_velocity_deg_s, 1e-3, 1e4, "[0.001, 10000]");
  require_in("min_vergence_deg", c.min_vergence_deg, -90.0, 90.0, "[-90, 90]");
  require_in("max_vergence_deg", c.max_vergence_deg, c.min_vergence_deg, 90.0,
             "[min_vergence_deg, 90]");
  require_in("max_lead_deg", c.max_lead_deg, 1e-3, 180.0, "[0.001, 180]");
  require_in("deadband_deg", c.deadband_deg, 0.0, 10.0, "[0, 10]");
  require_in("rate_window_s", c.rate_window_s, 0.0, 1.0, "[0, 1]");
  require_in("rate_gate_deg", c.rate_gate_deg, 0.0, 180.0, "[0, 180]");
  require_in("rate_min_samples", c.rate_min_samples, 2, kMaxDemands, "[2, 64]");
  require_in("max_rate_deg_s", c.max_rate_deg_s, 0.0, 1e4, "[0, 10000]");
}

std::optional<double> Controller::fitted_slope() const noexcept {
  // The least-squares slope b of V = a + b t over the samples within rate_window_s of the newest
  // one.
  if (config_.rate_window_s <= 0.0 || demands_count_ < config_.rate_min_samples) return {};
  const Demand& newest = demands_[(demands_first_ + demands_count_ - 1) % kMaxDemands];
  int n = 0;
  double st = 0.0, sv = 0.0, stt = 0.0, stv = 0.0, oldest_t = newest.t_s;
  for (int i = demands_count_ - 1; i >= 0; --i) {
    const Demand& d = demands_[(demands_first_ + i) % kMaxDemands];
    const double t = d.t_s - newest.t_s;  // <= 0, well conditioned
    if (t < -config_.rate_window_s - 1e-9) break;
    ++n;
    st += t;
    sv += d.vergence_deg;
    stt += t * t;
    stv += t * d.vergence_deg;
    oldest_t = d.t_s;
  }
  const double det = n * stt - st * st;
  if (n < config_.rate_min_samples || newest.t_s - oldest_t < 0.5 * config_.rate_window_s - 1e-6 ||
      det <= 0.0) {
    return {};
  }
  return (n * stv - st * sv) / det;
}

double Controller::rate_deg_s() const noexcept {
  const std::optional<double> slope = fitted_slope();
  return slope ? std::clamp(*slope, -config_.max_rate_deg_s, config_.max_rate_deg_s) : 0.0;
}

void Controller::add_demand(double vergence_deg) noexcept {
  if (config_.rate_window_s <= 0.0) return;  // the feed-forward is off: nothing to fit
  const double t_s = static_cast<double>(time_ns_) * 1e-9;
  if (const std::optional<double> slope = fitted_slope()) {
    const Demand& newest = demands_[(demands_first_ + demands_count_ - 1) % kMaxDemands];
    // From the newest sample, not the line: on an approach the rate grows (b v / z^2), and the
    // line's own value lags the curve.
    const double predicted = newest.vergence_deg + *slope * (t_s - newest.t_s);
    if (std::abs(vergence_deg - predicted) > config_.rate_gate_deg) demands_count_ = 0;
  }
  if (demands_count_ == kMaxDemands) {
    demands_first_ = (demands_first_ + 1) % kMaxDemands;
    --demands_count_;
  }
  demands_[(demands_first_ + demands_count_++) % kMaxDemands] = {t_s, vergence_deg};
}

void Controller::reset(double vergence_deg) noexcept {
  setpoint_deg_ = std::clamp(vergence_deg, config_.min_vergence_deg, config_.max_vergence_deg);
  integral_deg_s_ = 0.0;
  demands_count_ = 0;
  initialised_ = true;
}

Command Controller::update(double normalised_disparity, double measured_vergence_deg,
                           double version_deg, std::int64_t dt_ns) noexcept {
  if (!initialised_ && std::isfinite(measured_vergence_deg)) reset(measured_vergence_deg);
  Command out;
  const double dt_s = static_cast<double>(dt_ns) * 1e-9;
  if (dt_ns > 0) time_ns_ += dt_ns;
  if (!std::isfinite(normalised_disparity) || !std::isfinite(measured_vergence_deg) ||
      dt_s <= 0.0) {
    if (dt_s > 0.0) demands_count_ = 0;  // a held frame: the fit restarts after it
    out.vergence_deg = setpoint_deg_;
    out.eyes = split_eyes(version_deg, setpoint_deg_);
    return out;
  }
  // Section 3.3: d_n = d / width; undo it so the focal length gives the angle.
  const double disparity_px = std::clamp(normalised_disparity, -1.0, 1.0) * config_.image_width_px;
  double error_deg = vergence_error_deg(disparity_px, config_.focal_length_px);
  // The target's own vergence at the image: it does not move with the eyes, so its slope is the
  // target's rate in depth, which P control alone follows only rate / kp behind.
  add_demand(measured_vergence_deg + error_deg);
  const double rate = rate_deg_s();
  if (std::abs(error_deg) < config_.deadband_deg) error_deg = 0.0;

  const double unclamped = config_.kp_per_s * error_deg + integral_deg_s_ + rate;
  const double velocity =
      std::clamp(unclamped, -config_.max_velocity_deg_s, config_.max_velocity_deg_s);
  bool saturated = velocity != unclamped;

  double setpoint = setpoint_deg_ + velocity * dt_s;
  const double lo =
      std::max(config_.min_vergence_deg, measured_vergence_deg - config_.max_lead_deg);
  const double hi =
      std::min(config_.max_vergence_deg, measured_vergence_deg + config_.max_lead_deg);
  const double clamped = std::clamp(setpoint, std::min(lo, hi), std::max(lo, hi));
  saturated = saturated || clamped != setpoint;
  setpoint = clamped;

  // Anti-windup by conditional integration: only near the target (integration zone), and while
  // an output limit is active only errors that drive the output back inside it.
  const bool pushes_out = saturated && ((error_deg > 0.0) == (unclamped > 0.0));
  if (!pushes_out && std::abs(error_deg) < config_.integration_zone_deg) {
    integral_deg_s_ = std::clamp(integral_deg_s_ + config_.ki_per_s2 * error_deg * dt_s,
                                 -config_.integral_limit_deg_s, config_.integral_limit_deg_s);
  }

  out.vergence_velocity_deg_s = (setpoint - setpoint_deg_) / dt_s;
  setpoint_deg_ = setpoint;
  out.vergence_deg = setpoint;
  out.eyes = split_eyes(version_deg, setpoint);
  out.error_deg = error_deg;
  out.rate_deg_s = rate;
  out.saturated = saturated;
  out.valid = true;
  return out;
}

}  // namespace fovea::vergence
