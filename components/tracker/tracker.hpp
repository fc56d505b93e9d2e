// Pan/tilt tracking of the zero-disparity target (report section 4.2) with Kalman prediction
// across the camera-to-command latency, saccades and smooth pursuit.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>

namespace fovea::tracker {

/// `predictive`: a constant-velocity Kalman filter on the target direction, fed by the centroid
/// and the flow, extrapolated to the time the command takes effect. `reactive`: the report's
/// scheme — the (low-passed) centroid and the flow velocity of the last image, no prediction.
enum class Mode { predictive, reactive };

/// Motion model of the Kalman filter, per axis.
enum class Model {
  /// State [angle, rate]; white acceleration (the brief's model). Extrapolates straight lines.
  constant_velocity,
  /// State [angle, rate, acceleration]; white jerk. Extrapolates the curvature of a sinusoid
  /// too: worth it when the latency is two frames or more (tracker README, measured).
  constant_acceleration,
};

/// What the command asks of the motors.
enum class Phase {
  idle,     ///< no target yet (or lost): hold, velocity 0
  saccade,  ///< fast open-loop jump: send pan_deg / tilt_deg as position commands
  pursuit,  ///< smooth pursuit: send pan/tilt velocities (or the positions, for position servos)
};
const char* to_string(Phase phase) noexcept;

struct Config {
  Mode mode = Mode::predictive;
  /// Focal length, px: centroid and flow (px, px/s) to angles (deg, deg/s).
  double focal_length_px = 534.0;
  /// How far the cameras' optical centres sit in front of the pan and tilt axes, m [0, 1]. A
  /// rotation by d then also moves the cameras sideways, and a target at distance D shifts in the
  /// image by (1 + offset / D) d, not d: the image offset is divided by that factor (D from the
  /// vergence and the baseline), so that the target's direction does not move with the head.
  /// Without it, the pursuit loop's gain grows by the same factor for near targets, and at
  /// 0.63 m (suite 031, 0.07 m offset) tilt oscillated at 5 Hz. 0: off.
  double camera_offset_m = 0.0;
  /// Between the eyes' vergence axes, m (0, 10]: the fixation distance from the vergence.
  double baseline_m = 0.2;
  /// Pursuit: velocity = target rate + gain · (target − gaze), 1/s.
  double position_gain_per_s = 20.0;
  double max_velocity_deg_s = 150.0;
  /// Command-to-motion latency of the motors, s: the predictive mode aims where the target will
  /// be when the command acts. The camera-to-command part comes from the stamps.
  double actuation_latency_s = 0.010;

  Model model = Model::constant_acceleration;
  /// Kalman filter, per axis (azimuth, elevation), constant velocity: white-acceleration
  /// spectral density, deg²/s³.
  double process_noise_deg2_s3 = 30000.0;
  /// Constant acceleration: white-jerk spectral density, deg²/s⁵.
  double jerk_noise_deg2_s5 = 1e6;
  /// Standard deviation of a centroid direction, deg.
  double centroid_noise_deg = 0.15;
  /// Standard deviation of a flow-derived target rate, deg/s.
  double flow_noise_deg_s = 3.0;
  /// The flow of images taken from a saccade's start to this long after its planned end is
  /// ignored, s: the image then moves by far more than the log-polar flow measures (a few px per
  /// frame), and a rate read from it sent the centroid scheme's pursuit off after every saccade
  /// (issue 10's jumps.xml: gaze RMS 25.6 deg; 3.7 with this). A threshold on the gaze rate
  /// instead (40 deg/s) cost the sinusoid's pursuit (31 deg/s) its flow: RMS 0.72 -> 1.15 deg.
  double flow_after_saccade_s = 0.0;
  /// A flow faster than this is ignored, deg/s of retinal slip: the log-polar flow measures a few
  /// px per frame, and what it reads beyond is not the slip (after a saccade, while pursuit catches
  /// up, it sent the centroid scheme's gaze 8 deg past the target). At 20 deg/s the loop of
  /// tests/control_test, 3.6 deg off at the start, lost its flow, saccaded and ran to the limit.
  double flow_max_slip_deg_s = 40.0;
  /// Images taken during a saccade are not measured, and the first after it restarts the filter
  /// (its rate from that image's flow, or 0).
  bool saccadic_suppression = true;

  /// Initial rate uncertainty without flow, deg/s.
  double initial_rate_sigma_deg_s = 30.0;

  /// Reactive mode: low-pass time constant on the centroid direction, s (0 = none).
  double centroid_time_constant_s = 0.0;
  /// Reactive mode: add the flow-measured target rate as velocity feed-forward (report §4.2).
  bool flow_feedforward = true;

  /// Saccade when the target is further than this from the gaze, deg (0 disables saccades).
  double saccade_threshold_deg = 5.0;
  /// A target found further than saccade_threshold_deg from its prediction restarts the filter
  /// there only after this many frames in a row say so; a lone outlier (another object winning
  /// the ZDF for a frame) is dropped instead of being saccaded to. 1 = at once.
  int jump_confirm_frames = 2;
  /// A target found further from its prediction than this many standard deviations of the
  /// prediction (the filter's position variance plus the centroid's) has jumped too, however
  /// small the jump: the filter restarts there, keeping its rate, instead of reading the step as a
  /// burst of velocity (0 = only saccade_threshold_deg counts). A 1.9 deg step of a target's
  /// image when its depth stepped from 2.0 to 1.4 m (issue 10's suite, 012.xml) read as 57 deg/s,
  /// and the saccade aimed with it landed at the tilt limit, 24 deg off.
  double jump_gate_sigma = 4.0;
  /// No new saccade this long after one started, s.
  double saccade_inhibition_s = 0.2;
  /// Joint speed and acceleration a saccade is planned with (the duration estimate), deg/s, deg/s².
  double saccade_velocity_deg_s = 200.0;
  double saccade_acceleration_deg_s2 = 2000.0;

  /// The target is dropped after this long without a valid centroid, s.
  double lost_timeout_s = 0.5;
  /// Command limits, deg.
  double pan_min_deg = -60.0, pan_max_deg = 60.0;
  double tilt_min_deg = -30.0, tilt_max_deg = 30.0;
};

/// Head angles relevant to the gaze (deg, deg/s). Gaze azimuth = pan + version (the eyes' mean),
/// gaze elevation = tilt.
struct Gaze {
  double pan_deg = 0.0;
  double tilt_deg = 0.0;
  double version_deg = 0.0;
  double vergence_deg = 0.0;  ///< left eye - right eye (the fixation distance, camera_offset_m)
  double pan_velocity_deg_s = 0.0;
  double tilt_velocity_deg_s = 0.0;
  double version_velocity_deg_s = 0.0;
};

/// What one image said: the (ZDF) centroid and flow, with the head as it was at the image.
struct Observation {
  std::int64_t image_stamp_ns = 0;
  Gaze gaze;  ///< joints at image_stamp_ns
  bool target_valid = false;
  double centroid_x_px = 0.0;  ///< from the image centre, x right
  double centroid_y_px = 0.0;  ///< from the image centre, y down
  bool flow_valid = false;
  double flow_x_px_s = 0.0;  ///< target image velocity, x right
  double flow_y_px_s = 0.0;  ///< y down
};

struct Command {
  Phase phase = Phase::idle;
  double pan_deg = 0.0;  ///< position command (saccade landing point / pursuit aim point)
  double tilt_deg = 0.0;
  double pan_velocity_deg_s = 0.0;  ///< pursuit velocity command (0 in saccade and idle)
  double tilt_velocity_deg_s = 0.0;
  double target_azimuth_deg = 0.0;  ///< estimated target direction when the command acts
  double target_elevation_deg = 0.0;
  double target_azimuth_rate_deg_s = 0.0;
  double target_elevation_rate_deg_s = 0.0;
  double error_deg = 0.0;        ///< |target − gaze| now
  bool saccade_started = false;  ///< a saccade began with this command
};

/// The tracker: observe() each processed image, command() whenever the motors want a command
/// (each image, or faster). Per-frame calls are noexcept and allocation-free.
class Tracker {
 public:
  /// Throws std::invalid_argument naming the parameter, its value and the valid range.
  explicit Tracker(const Config& config);

  /// Forgets the target.
  void reset() noexcept;

  /// Takes in one image's result. Observations older than the last one are ignored.
  void observe(const Observation& observation) noexcept;

  /// The command at `now_ns` given the head's current angles.
  Command command(const Gaze& now, std::int64_t now_ns) noexcept;

  /// observe() then command().
  Command update(const Observation& observation, const Gaze& now, std::int64_t now_ns) noexcept {
    observe(observation);
    return command(now, now_ns);
  }

  bool has_target() const noexcept { return has_target_; }
  /// Kalman state of the azimuth and elevation axes, [angle, rate, acceleration] (deg, deg/s,
  /// deg/s²; the acceleration stays 0 with the constant-velocity model) at state_stamp_ns().
  const Eigen::Vector3d& azimuth_state() const noexcept { return axis_[0].x; }
  const Eigen::Vector3d& elevation_state() const noexcept { return axis_[1].x; }
  const Eigen::Matrix3d& azimuth_covariance() const noexcept { return axis_[0].p; }
  std::int64_t state_stamp_ns() const noexcept { return state_ns_; }
  const Config& config() const noexcept { return config_; }

 private:
  /// The image shift of a target at the fixation distance per degree of head rotation.
  double parallax(double vergence_deg) const noexcept;
  struct Axis {
    Eigen::Vector3d x = Eigen::Vector3d::Zero();
    Eigen::Matrix3d p = Eigen::Matrix3d::Zero();
  };
  void predict_to(std::int64_t t_ns) noexcept;
  static void update_scalar(Axis& axis, int index, double value, double variance) noexcept;
  /// Angle and rate of `axis` extrapolated by dt_s.
  static Eigen::Vector2d extrapolate(const Axis& axis, double dt_s) noexcept;
  // The motion model over dt: state transition F and process noise Q.
  void transition(double dt_s, Eigen::Matrix3d& f, Eigen::Matrix3d& q) const noexcept;
  // The position variance the filter predicts dt_s ahead (the larger of the two axes'), deg².
  double predicted_position_variance(double dt_s) const noexcept;

  Config config_;
  bool has_target_ = false;
  std::int64_t state_ns_ = 0;
  std::int64_t last_seen_ns_ = 0;
  int jump_frames_ = 0;      // consecutive frames that put the target beyond the saccade threshold
  double pending_az_deg_ = 0.0, pending_el_deg_ = 0.0;  // where the last of them put it
  bool suppressed_ = false;  // images were suppressed by a saccade: the next one restarts

  Axis axis_[2];  // azimuth, elevation
  // Reactive mode: the last (low-passed) direction and flow rate.
  Eigen::Vector4d reactive_ = Eigen::Vector4d::Zero();
  // Saccade in flight.
  bool in_saccade_ = false;
  std::int64_t saccade_start_ns_ = 0;
  std::int64_t saccade_end_ns_ = 0;
  double saccade_pan_deg_ = 0.0;
  double saccade_tilt_deg_ = 0.0;
  bool any_saccade_ = false;
};

}  // namespace fovea::tracker
