#include "tracker/tracker.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace fovea::tracker {
namespace {

constexpr double kDegPerRad = 180.0 / std::numbers::pi;

void require_in(const char* name, double value, double lo, double hi, const char* range) {
  if (!(value >= lo && value <= hi)) {  // also rejects NaN
    std::ostringstream s;
    s << "tracker::Tracker: parameter '" << name << "' = " << value << " is out of range " << range;
    throw std::invalid_argument(s.str());
  }
}

double seconds(std::int64_t ns) noexcept { return static_cast<double>(ns) * 1e-9; }
std::int64_t nanoseconds(double s) noexcept {
  return static_cast<std::int64_t>(std::llround(s * 1e9));
}

}  // namespace

const char* to_string(Phase phase) noexcept {
  switch (phase) {
    case Phase::idle:
      return "idle";
    case Phase::saccade:
      return "saccade";
    case Phase::pursuit:
      return "pursuit";
  }
  return "?";
}

Tracker::Tracker(const Config& c) : config_(c) {
  if (c.mode != Mode::predictive && c.mode != Mode::reactive) {
    std::ostringstream s;
    s << "tracker::Tracker: parameter 'mode' = " << static_cast<int>(c.mode)
      << " is not valid; valid values: predictive, reactive";
    throw std::invalid_argument(s.str());
  }
  require_in("focal_length_px", c.focal_length_px, 1.0, 1e5, "[1, 100000]");
  require_in("camera_offset_m", c.camera_offset_m, 0.0, 1.0, "[0, 1]");
  require_in("baseline_m", c.baseline_m, 1e-3, 10.0, "[0.001, 10]");
  require_in("position_gain_per_s", c.position_gain_per_s, 0.0, 1000.0, "[0, 1000]");
  require_in("max_velocity_deg_s", c.max_velocity_deg_s, 1e-3, 1e4, "[0.001, 10000]");
  require_in("actuation_latency_s", c.actuation_latency_s, 0.0, 1.0, "[0, 1]");
  require_in("process_noise_deg2_s3", c.process_noise_deg2_s3, 1e-6, 1e8, "[1e-6, 1e8]");
  if (c.model != Model::constant_velocity && c.model != Model::constant_acceleration) {
    std::ostringstream s;
    s << "tracker::Tracker: parameter 'model' = " << static_cast<int>(c.model)
      << " is not valid; valid values: constant_velocity, constant_acceleration";
    throw std::invalid_argument(s.str());
  }
  require_in("jerk_noise_deg2_s5", c.jerk_noise_deg2_s5, 1e-6, 1e12, "[1e-6, 1e12]");
  require_in("centroid_noise_deg", c.centroid_noise_deg, 1e-6, 90.0, "[1e-6, 90]");
  require_in("flow_noise_deg_s", c.flow_noise_deg_s, 1e-6, 1e4, "[1e-6, 10000]");
  require_in("flow_after_saccade_s", c.flow_after_saccade_s, 0.0, 10.0, "[0, 10]");
  require_in("flow_max_slip_deg_s", c.flow_max_slip_deg_s, 0.0, 1e5, "[0, 100000]");
  require_in("initial_rate_sigma_deg_s", c.initial_rate_sigma_deg_s, 1e-6, 1e4, "[1e-6, 10000]");
  require_in("centroid_time_constant_s", c.centroid_time_constant_s, 0.0, 100.0, "[0, 100]");
  require_in("saccade_threshold_deg", c.saccade_threshold_deg, 0.0, 180.0, "[0, 180]");
  require_in("jump_confirm_frames", c.jump_confirm_frames, 1, 100, "[1, 100]");
  require_in("jump_gate_sigma", c.jump_gate_sigma, 0.0, 1000.0, "[0, 1000]");
  require_in("saccade_inhibition_s", c.saccade_inhibition_s, 0.0, 10.0, "[0, 10]");
  require_in("saccade_velocity_deg_s", c.saccade_velocity_deg_s, 1e-3, 1e5, "[0.001, 100000]");
  require_in("saccade_acceleration_deg_s2", c.saccade_acceleration_deg_s2, 1e-3, 1e6,
             "[0.001, 1000000]");
  require_in("lost_timeout_s", c.lost_timeout_s, 1e-3, 1e3, "[0.001, 1000]");
  require_in("pan_min_deg", c.pan_min_deg, -180.0, 180.0, "[-180, 180]");
  require_in("pan_max_deg", c.pan_max_deg, c.pan_min_deg, 180.0, "[pan_min_deg, 180]");
  require_in("tilt_min_deg", c.tilt_min_deg, -90.0, 90.0, "[-90, 90]");
  require_in("tilt_max_deg", c.tilt_max_deg, c.tilt_min_deg, 90.0, "[tilt_min_deg, 90]");
}

void Tracker::reset() noexcept {
  has_target_ = false;
  jump_frames_ = 0;
  in_saccade_ = false;
  suppressed_ = false;
  any_saccade_ = false;
}

void Tracker::transition(double dt, Eigen::Matrix3d& f, Eigen::Matrix3d& q) const noexcept {
  f.setZero();
  q.setZero();
  const double dt2 = dt * dt, dt3 = dt2 * dt;
  if (config_.model == Model::constant_velocity) {
    // F = [1 dt; 0 1] with white acceleration of density q: Q = q [dt³/3 dt²/2; dt²/2 dt]. The
    // acceleration component is unused (row and column 0).
    f(0, 0) = 1.0;
    f(0, 1) = dt;
    f(1, 1) = 1.0;
    q.block<2, 2>(0, 0) << dt3 / 3.0, dt2 / 2.0, dt2 / 2.0, dt;
    q *= config_.process_noise_deg2_s3;
  } else {
    // F = [1 dt dt²/2; 0 1 dt; 0 0 1] with white jerk: Q = q [dt⁵/20 dt⁴/8 dt³/6; dt⁴/8 dt³/3
    // dt²/2; dt³/6 dt²/2 dt].
    f << 1.0, dt, dt2 / 2.0, 0.0, 1.0, dt, 0.0, 0.0, 1.0;
    q << dt3 * dt2 / 20.0, dt2 * dt2 / 8.0, dt3 / 6.0, dt2 * dt2 / 8.0, dt3 / 3.0, dt2 / 2.0,
        dt3 / 6.0, dt2 / 2.0, dt;
    q *= config_.jerk_noise_deg2_s5;
  }
}

double Tracker::predicted_position_variance(double dt) const noexcept {
  Eigen::Matrix3d f, q;
  transition(std::max(dt, 0.0), f, q);
  double v = 0.0;
  for (const Axis& a : axis_) v = std::max(v, (f * a.p * f.transpose() + q)(0, 0));
  return v;
}

void Tracker::predict_to(std::int64_t t_ns) noexcept {
  const double dt = seconds(t_ns - state_ns_);
  if (dt <= 0.0) return;
  Eigen::Matrix3d f, q;
  transition(dt, f, q);
  for (Axis& a : axis_) {
    a.x = f * a.x;
    a.p = f * a.p * f.transpose() + q;
  }
  state_ns_ = t_ns;
}

void Tracker::update_scalar(Axis& a, int i, double value, double variance) noexcept {
  // Scalar measurement of state component i: H = e_i, K = P e_i / (P_ii + R).
  const double s = a.p(i, i) + variance;
  const Eigen::Vector3d k = a.p.col(i) / s;
  a.x += k * (value - a.x(i));
  a.p -= k * a.p.row(i);
  a.p = 0.5 * (a.p + a.p.transpose());  // keep it symmetric against rounding
}

Eigen::Vector2d Tracker::extrapolate(const Axis& a, double dt) noexcept {
  // The acceleration is believed for kAccelerationHorizonS, the rate after that: a target not
  // seen for a while (hidden, or lost in a jump) coasts at its last rate instead of running off
  // along the parabola (0.5 · 100 deg/s² · (0.3 s)² = 4.5 deg in an occlusion of 0.3 s).
  constexpr double kAccelerationHorizonS = 0.15;
  const double ta = std::clamp(dt, -kAccelerationHorizonS, kAccelerationHorizonS);
  return {a.x(0) + a.x(1) * dt + a.x(2) * ta * (dt - 0.5 * ta), a.x(1) + a.x(2) * ta};
}

double Tracker::parallax(double vergence_deg) const noexcept {
  // Eyes verged by less than 0.1 deg (beyond 115 m at 0.2 m) look at infinity: no parallax.
  if (config_.camera_offset_m <= 0.0 || !(vergence_deg > 0.1)) return 1.0;
  const double distance_m = 0.5 * config_.baseline_m / std::tan(0.5 * vergence_deg / kDegPerRad);
  return 1.0 + config_.camera_offset_m / distance_m;
}

void Tracker::observe(const Observation& o) noexcept {
  if (!o.target_valid || !std::isfinite(o.centroid_x_px) || !std::isfinite(o.centroid_y_px)) return;
  if (has_target_ && o.image_stamp_ns < state_ns_) return;  // out of order
  const double f = config_.focal_length_px;
  // The target direction: the gaze at the image plus the centroid's angle off the optical axis
  // (image y points down, elevation up), divided by the parallax of cameras in front of the axes
  // (camera_offset_m): the rotation that brings the target to the image centre. Small-tilt
  // approximation: the horizontal offset is taken as azimuth, exact at zero tilt.
  const double k = 1.0 / parallax(o.gaze.vergence_deg);
  const double az =
      o.gaze.pan_deg + o.gaze.version_deg + k * std::atan(o.centroid_x_px / f) * kDegPerRad;
  const double el = o.gaze.tilt_deg - k * std::atan(o.centroid_y_px / f) * kDegPerRad;
  // The flow is retinal slip: the target's rate is the gaze rate plus the slip.
  const bool saccade_blur =
      any_saccade_ && o.image_stamp_ns >= saccade_start_ns_ &&
      o.image_stamp_ns <= saccade_end_ns_ + nanoseconds(config_.flow_after_saccade_s);
  const bool flow =
      o.flow_valid && std::isfinite(o.flow_x_px_s) && std::isfinite(o.flow_y_px_s) &&
      !saccade_blur &&
      std::hypot(o.flow_x_px_s, o.flow_y_px_s) / f * kDegPerRad <= config_.flow_max_slip_deg_s;

  const double az_rate = o.gaze.pan_velocity_deg_s + o.gaze.version_velocity_deg_s +
                         k * o.flow_x_px_s / f * kDegPerRad;
  const double el_rate = o.gaze.tilt_velocity_deg_s - k * o.flow_y_px_s / f * kDegPerRad;

  const double r_pos = config_.centroid_noise_deg * config_.centroid_noise_deg;
  const double r_rate = config_.flow_noise_deg_s * config_.flow_noise_deg_s;
  const bool lost =
      has_target_ && seconds(o.image_stamp_ns - last_seen_ns_) > config_.lost_timeout_s;
  // A target that appears further from its prediction than a saccade threshold has jumped (or
  // another object won the ZDF): restart the filter there instead of reading the jump as a burst
  // of velocity and acceleration, which would overshoot the saccade and pursuit after it.
  // Saccadic suppression: images taken while a saccade is in flight are not measured (a target
  // seen from a head turning at 200 deg/s, through a chain of stages that each pair it with the
  // joints of its stamp, is where the least error would send the filter's rate); the first one
  // after it restarts the filter where the target is then. Without this the report's scheme read
  // 100 deg/s into the landing of jumps.xml's 15 deg saccade and ran 15 deg past the target.
  if (has_target_ && config_.saccadic_suppression && any_saccade_ &&
      o.image_stamp_ns >= saccade_start_ns_ && o.image_stamp_ns < saccade_end_ns_) {
    suppressed_ = true;
    last_seen_ns_ = o.image_stamp_ns;
    return;
  }
  bool jumped = false;
  if (has_target_ && !lost && !suppressed_ &&
      (config_.saccade_threshold_deg > 0.0 || config_.jump_gate_sigma > 0.0)) {
    const double dt = seconds(o.image_stamp_ns - state_ns_);
    const Eigen::Vector2d pa = extrapolate(axis_[0], dt);
    const Eigen::Vector2d pe = extrapolate(axis_[1], dt);
    const double innovation_deg = std::hypot(az - pa(0), el - pe(0));
    jumped = config_.saccade_threshold_deg > 0.0 && innovation_deg > config_.saccade_threshold_deg;
    if (config_.jump_gate_sigma > 0.0 && config_.mode == Mode::predictive) {
      // The validation gate of a Kalman filter: the innovation against its predicted spread.
      const double s_deg2 = predicted_position_variance(dt) + r_pos;
      jumped = jumped || innovation_deg > config_.jump_gate_sigma * std::sqrt(s_deg2);
    }
    // While a jump waits for confirmation the prediction's spread grows with the time since the
    // last update (the skipped frame): a measurement nearer the pending jump than the old track
    // confirms it.
    if (!jumped && jump_frames_ > 0) {
      jumped = std::hypot(az - pending_az_deg_, el - pending_el_deg_) < innovation_deg;
    }
    jump_frames_ = jumped ? jump_frames_ + 1 : 0;
    pending_az_deg_ = az;
    pending_el_deg_ = el;
    if (jumped && jump_frames_ < config_.jump_confirm_frames) return;  // not confirmed yet
  }
  jump_frames_ = 0;
  if (!has_target_ || lost || jumped || suppressed_) {
    // A target that jumped, or that a saccade looked away from, still moves at the rate it had;
    // a new or lost one starts at rest (unless the flow says otherwise).
    const bool keep_rate = has_target_ && !lost && (jumped || suppressed_);
    suppressed_ = false;
    const double rate_var =
        flow ? r_rate : config_.initial_rate_sigma_deg_s * config_.initial_rate_sigma_deg_s;
    const double az_rate0 = flow ? az_rate : keep_rate ? axis_[0].x(1) : 0.0;
    const double el_rate0 = flow ? el_rate : keep_rate ? axis_[1].x(1) : 0.0;
    axis_[0].x << az, az_rate0, 0.0;
    axis_[1].x << el, el_rate0, 0.0;
    // The acceleration starts unknown at about a 0.5 Hz, 10 deg sinusoid's peak (100 deg/s²).
    const double acc_var = config_.model == Model::constant_acceleration ? 1e4 : 0.0;
    for (Axis& a : axis_) a.p = Eigen::Vector3d(r_pos, rate_var, acc_var).asDiagonal();
    state_ns_ = o.image_stamp_ns;
    reactive_ << az, flow ? az_rate : 0.0, el, flow ? el_rate : 0.0;
  } else {
    predict_to(o.image_stamp_ns);
    update_scalar(axis_[0], 0, az, r_pos);
    update_scalar(axis_[1], 0, el, r_pos);
    if (flow) {
      update_scalar(axis_[0], 1, az_rate, r_rate);
      update_scalar(axis_[1], 1, el_rate, r_rate);
    }
    // Reactive mode's state: the low-passed direction and the last flow rate.
    const double tau = config_.centroid_time_constant_s;
    const double dt = seconds(o.image_stamp_ns - last_seen_ns_);
    const double a = tau > 0.0 ? -std::expm1(-std::max(dt, 0.0) / tau) : 1.0;
    reactive_(0) += a * (az - reactive_(0));
    reactive_(2) += a * (el - reactive_(2));
    reactive_(1) = flow ? az_rate : 0.0;
    reactive_(3) = flow ? el_rate : 0.0;
  }
  has_target_ = true;
  last_seen_ns_ = o.image_stamp_ns;
}

Command Tracker::command(const Gaze& now, std::int64_t now_ns) noexcept {
  Command out;
  const double gaze_az = now.pan_deg + now.version_deg;
  const double gaze_el = now.tilt_deg;
  out.pan_deg = now.pan_deg;
  out.tilt_deg = now.tilt_deg;
  if (has_target_ && seconds(now_ns - last_seen_ns_) > config_.lost_timeout_s) reset();
  if (!has_target_) return out;

  // Where the target is when this command acts.
  Eigen::Vector4d target;
  const double lead_s = config_.actuation_latency_s;
  if (config_.mode == Mode::predictive) {
    const double dt = seconds(now_ns - state_ns_) + lead_s;
    const Eigen::Vector2d az = extrapolate(axis_[0], dt);
    const Eigen::Vector2d el = extrapolate(axis_[1], dt);
    target << az(0), az(1), el(0), el(1);
  } else {
    target = reactive_;
    if (!config_.flow_feedforward) target(1) = target(3) = 0.0;
  }
  const double err_az = target(0) - gaze_az;
  const double err_el = target(2) - gaze_el;
  out.error_deg = std::hypot(err_az, err_el);

  const auto clamp_pan = [&](double v) {
    return std::clamp(v, config_.pan_min_deg, config_.pan_max_deg);
  };
  const auto clamp_tilt = [&](double v) {
    return std::clamp(v, config_.tilt_min_deg, config_.tilt_max_deg);
  };

  // A saccade in flight keeps its landing point until the planned duration has passed.
  if (in_saccade_ && now_ns < saccade_end_ns_) {
    out.phase = Phase::saccade;
    out.pan_deg = saccade_pan_deg_;
    out.tilt_deg = saccade_tilt_deg_;
  } else {
    in_saccade_ = false;
    const bool inhibited =
        any_saccade_ && seconds(now_ns - saccade_start_ns_) < config_.saccade_inhibition_s;
    if (config_.saccade_threshold_deg > 0.0 && out.error_deg > config_.saccade_threshold_deg &&
        !inhibited) {
      // Plan: a bang-bang (or trapezoidal) move over the larger joint excursion, aimed at where
      // the target will be when it lands.
      const double v = config_.saccade_velocity_deg_s;
      const double a = config_.saccade_acceleration_deg_s2;
      const double distance = std::max(std::abs(err_az), std::abs(err_el));
      const double duration_s =
          distance > v * v / a ? distance / v + v / a : 2.0 * std::sqrt(distance / a);
      const double land_s = config_.mode == Mode::predictive ? duration_s : 0.0;
      saccade_pan_deg_ = clamp_pan(target(0) + target(1) * land_s - now.version_deg);
      saccade_tilt_deg_ = clamp_tilt(target(2) + target(3) * land_s);
      in_saccade_ = true;
      any_saccade_ = true;
      saccade_start_ns_ = now_ns;
      saccade_end_ns_ = now_ns + nanoseconds(lead_s + duration_s);
      out.phase = Phase::saccade;
      out.saccade_started = true;
      out.pan_deg = saccade_pan_deg_;
      out.tilt_deg = saccade_tilt_deg_;
    } else {
      // Pursuit: the target's rate as feed-forward plus a proportional pull onto it. The gaze
      // is extrapolated over the actuation latency like the target.
      out.phase = Phase::pursuit;
      const double k = config_.position_gain_per_s;
      const double az_lag =
          target(0) - (gaze_az + (now.pan_velocity_deg_s + now.version_velocity_deg_s) * lead_s);
      const double el_lag = target(2) - (gaze_el + now.tilt_velocity_deg_s * lead_s);
      const double vmax = config_.max_velocity_deg_s;
      out.pan_velocity_deg_s = std::clamp(target(1) + k * az_lag, -vmax, vmax);
      out.tilt_velocity_deg_s = std::clamp(target(3) + k * el_lag, -vmax, vmax);
      out.pan_deg = clamp_pan(target(0) - now.version_deg);
      out.tilt_deg = clamp_tilt(target(2));
    }
  }
  out.target_azimuth_deg = target(0);
  out.target_elevation_deg = target(2);
  out.target_azimuth_rate_deg_s = target(1);
  out.target_elevation_rate_deg_s = target(3);
  return out;
}

}  // namespace fovea::tracker
