// Vergence control from disparity (report section 3.3, eq. 3.5).
#pragma once

#include <array>
#include <cstdint>
#include <optional>

namespace fovea::vergence {

/// Controller parameters. Angles in degrees, times in seconds, image sizes in pixels.
struct Config {
  /// Focal length of the eye cameras, px: turns a disparity into an angle (Δv = 2 atan(d / 2f)).
  double focal_length_px = 534.0;
  /// Image width, px: undoes the report's normalisation d_n = d / width (section 3.3).
  double image_width_px = 640.0;
  /// Proportional gain, 1/s: the vergence velocity per degree of vergence error. The loop is an
  /// integrator (set-point integration), so 1 / kp_per_s is the closed-loop time constant.
  double kp_per_s = 7.0;
  /// Integral gain, 1/s^2: removes the lag on targets moving in depth (ramps). 0 = P control.
  double ki_per_s2 = 0.0;
  /// Anti-windup: |ki * integral| is clamped to this, deg/s.
  double integral_limit_deg_s = 20.0;
  /// Anti-windup: the integrator only runs while |error| is below this, deg, so a large step is
  /// taken by the P term and does not charge the integrator (which would overshoot).
  double integration_zone_deg = 1.0;
  /// Output velocity limit, deg/s.
  double max_velocity_deg_s = 100.0;
  /// Vergence set-point limits, deg (0 = parallel eyes, positive converging).
  double min_vergence_deg = 0.0;
  double max_vergence_deg = 50.0;
  /// Anti-windup of the set-point integrator: the set-point is kept within this of the measured
  /// vergence, deg, so a slow or blocked servo does not let it run away.
  double max_lead_deg = 5.0;
  /// Errors below this are treated as zero, deg (keeps the eyes still on matching noise).
  double deadband_deg = 0.0;
  /// Depth-rate feed-forward: the rate of the target's own vergence (measured vergence + error,
  /// both of the image's stamp) is the slope of a line fitted to it over this long, s, and is
  /// added to the velocity command (0 = off). P control alone lags a target coming nearer by
  /// rate / kp: 4 deg at 0.5 m and 1 m/s with kp 11 /s.
  double rate_window_s = 0.0;
  /// A target vergence further than this from its prediction (the newest sample advanced at the
  /// fitted rate) restarts the fit, deg: a step in depth (or another object under the eyes) is
  /// not a rate. So do a held frame (no usable disparity) and reset(). An approach at 1 m/s
  /// curves by about 0.8 deg from one frame to the next at 0.5 m.
  double rate_gate_deg = 1.0;
  /// The fitted rate is used only with at least this many samples, spanning half the window.
  int rate_min_samples = 4;
  /// The feed-forward is clamped to this, deg/s.
  double max_rate_deg_s = 60.0;
};

/// Left and right eye angles, deg (positive turns right).
struct EyeAngles {
  double left_eye_deg = 0.0;
  double right_eye_deg = 0.0;
};

/// One control step's output.
struct Command {
  double vergence_deg = 0.0;             ///< position set-point
  double vergence_velocity_deg_s = 0.0;  ///< velocity command (the set-point's rate)
  EyeAngles eyes;                        ///< set-point split about the version angle
  double error_deg = 0.0;                ///< vergence error seen in this frame
  double rate_deg_s = 0.0;               ///< depth-rate feed-forward in the velocity (0: none)
  bool saturated = false;                ///< velocity, set-point or lead limit was active
  bool valid = false;                    ///< false for a non-finite disparity (command held)
};

/// Vergence change that brings a target at disparity `disparity_px` (x_left - x_right, positive
/// for a target nearer than the fixation point) to zero disparity: each eye turns by
/// atan(d / 2f) (the iCub vergence module's per-eye command), so Δv = 2 atan(d / 2f), deg.
double vergence_error_deg(double disparity_px, double focal_length_px) noexcept;

/// eq. 3.5 inverted: V = θL − θR and version = (θL + θR) / 2 give θL = version + V/2,
/// θR = version − V/2: the vergence is split symmetrically about the current version.
EyeAngles split_eyes(double version_deg, double vergence_deg) noexcept;

/// Vergence from the eye angles, eq. 3.5: V = θL − θR.
inline double vergence_from_eyes(double left_eye_deg, double right_eye_deg) noexcept {
  return left_eye_deg - right_eye_deg;
}

/// PI vergence controller with set-point integration.
///
/// Each frame: e = 2 atan(d / 2f) (d = d_n · width); u = kp e + ki ∫e dt + r (clamped to
/// ±max_velocity_deg_s), r the fitted rate of the target's vergence V + e (rate_window_s);
/// set-point += u dt (clamped to the limits and to ±max_lead_deg of the measured vergence). A
/// position servo that follows the set-point makes the loop an integrator, so P control alone
/// already has zero steady-state error on a depth step.
class Controller {
 public:
  /// Throws std::invalid_argument naming the parameter, its value and the valid range.
  explicit Controller(const Config& config);

  /// Sets the set-point to `vergence_deg` and clears the integrator and the rate's fit.
  void reset(double vergence_deg) noexcept;

  /// One control step. `normalised_disparity` = disparity_px / image width in [−1, 1] (values
  /// outside are clamped; NaN holds the set-point); `measured_vergence_deg` and `version_deg` are
  /// the head's current angles; `dt_ns` the time since the previous step (<= 0 holds).
  Command update(double normalised_disparity, double measured_vergence_deg, double version_deg,
                 std::int64_t dt_ns) noexcept;

  const Config& config() const noexcept { return config_; }
  double setpoint_deg() const noexcept { return setpoint_deg_; }
  /// The fitted rate of the target's vergence over the samples so far, deg/s: the feed-forward
  /// the last update added (0 while the fit is off, too short, or restarted).
  double rate_deg_s() const noexcept;
  double integral_deg_s() const noexcept { return integral_deg_s_; }

 private:
  Config config_;
  double setpoint_deg_ = 0.0;
  double integral_deg_s_ = 0.0;  // ki * ∫e dt, deg/s
  bool initialised_ = false;

  // The target's vergence of the recent frames, for the rate's fit: time (s, from the first
  // sample's stamp) and angle. A fixed ring, so that update() does not allocate.
  struct Demand {
    double t_s = 0.0, vergence_deg = 0.0;
  };
  static constexpr int kMaxDemands = 64;  // rate_window_s (<= 1 s) at up to 60 Hz
  std::array<Demand, kMaxDemands> demands_{};
  int demands_first_ = 0, demands_count_ = 0;
  std::int64_t time_ns_ = 0;  // the steps' time so far (sum of dt_ns), for the samples
  // deg/s; none while the fit is off or too short.
  std::optional<double> fitted_slope() const noexcept;
  void add_demand(double vergence_deg) noexcept;
};

}  // namespace fovea::vergence
