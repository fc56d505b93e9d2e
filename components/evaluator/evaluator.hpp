#pragma once
// Scores a fixation and tracking run against the simulator's ground truth: vergence error,
// settling, gaze error, time with the target in the fovea; plots of the run. Simulation only:
// it is the one reader of ground truth, so no controller's score depends on what it may not see.

#include <cmath>
#include <fstream>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "fovea/hal/head_motors.hpp"
#include "hal/sim/head_kinematics.hpp"

namespace fovea::evaluator {

/// One frame: where the target was (ground truth) and where the head was (joint state).
struct Sample {
  double t_s = 0;
  Eigen::Vector3d target_m = Eigen::Vector3d::Zero();  ///< base frame (x right, y up, z forward)
  double target_azimuth_deg = 0, target_elevation_deg = 0;
  double fixation_vergence_deg = 0;  ///< the vergence that fixates the target (left - right)
  hal::PerJoint<double> fixation_joints_deg{};  ///< the joint angles that fixate it
  hal::PerJoint<double> joints_deg{};
  unsigned target_jumps = 0;     ///< scripted jumps of the target's direction up to t_s
  bool target_occluded = false;  ///< another object hides the target's centre from an eye
};

struct Config {
  hal::sim::HeadGeometry geometry{};
  double settle_band_deg = 0.25;    ///< vergence settled: |error| stays below this
  double fovea_radius_deg = 2.0;    ///< target in the fovea: both optical axes within this of it
  double step_threshold_deg = 0.5;  ///< a jump of the fixation vergence between frames is a step
  double hold_s = 0.3;              ///< fixated: the target stays in the fovea this long
  /// Left out of tracking after each jump and depth step, s; for vergence also after the
  /// acquisition (the eyes just on the target, the vergence approaching its depth).
  double transient_s = 0.5;
  /// The target's distance changing faster than this between two frames is a depth step, m/s:
  /// the eyes sit ahead of and above the pan and tilt axes, so the direction they must look in
  /// jumps with it (1.3 -> 2.4 m: 3.6 deg of tilt), and the gaze metrics leave out its transient as
  /// a jump's. The suite's depth ramps are at most 2.5 m/s, its steps 0.3 m or more in one frame.
  double depth_step_m_s = 4.0;
  double loss_s = 0.5;              ///< out of the fovea longer than this while tracking: a loss
};

struct Metrics {
  static constexpr double kNever = -1;
  std::size_t samples = 0;
  double vergence_error_deg_final = 0;
  double vergence_error_deg_rms = 0;
  double vergence_settle_s = kNever;  ///< after the last step (or the start); kNever if not settled
  double vergence_overshoot_pct = 0;  ///< beyond the last step's target, in % of the step
  double gaze_error_deg_rms = 0;      ///< mean of the two eyes' angles between optical axis and target
  double gaze_error_deg_max = 0;
  double target_in_fovea_fraction = 0;

  // Acquisition, re-fixation and tracking (README "Metrics"); kNever where there is nothing to
  // measure (never acquired, no jump re-fixated, no tracking samples).
  double acquire_s = kNever;  ///< first time from which the target stays in the fovea for hold_s
  std::size_t jumps = 0;      ///< increments of the ground truth's jump count
  std::size_t depth_steps = 0;  ///< steps of the target's distance (Config::depth_step_m_s)
  double refixation_s_median = kNever, refixation_s_max = kNever;  ///< over re-fixated jumps
  std::size_t refixations_failed = 0;  ///< jumps not re-fixated before the next one or the end
  std::vector<double> refixations_s;   ///< per jump, kNever for a failure
  std::size_t tracking_samples = 0;    ///< after acquisition, outside every jump's transient
  double gaze_error_deg_rms_tracking = kNever, gaze_error_deg_max_tracking = kNever;
  double target_in_fovea_fraction_tracking = kNever;
  double vergence_error_deg_rms_tracking = kNever;  ///< also outside each depth step's transient
  std::size_t losses = 0;  ///< stretches of tracking samples out of the fovea longer than loss_s
  std::size_t occluded_frames = 0;
};

/// Per frame, what the metrics are made of (for plots and CSV).
struct Record {
  double t_s;
  double vergence_deg, vergence_error_deg;
  double gaze_error_deg;       ///< mean of the two eyes
  double worst_eye_error_deg;  ///< the larger of the two eyes
  double target_azimuth_deg, target_elevation_deg;  ///< from the base origin
  /// Gaze and target in joint terms, so that they compare like with like on a plot: azimuth as
  /// pan + version ((left + right) / 2), elevation as tilt; the target's from its fixation angles.
  double gaze_azimuth_deg, gaze_elevation_deg;
  double fixation_azimuth_deg, fixation_elevation_deg;
  bool in_fovea;  ///< both eyes within fovea_radius_deg of the target
  unsigned target_jumps;
  bool target_occluded;
  double fixation_vergence_deg;  ///< Sample::fixation_vergence_deg
  double target_range_m;         ///< the target's distance from the base origin
};

/// What the plots show of a run, at most kMaxPoints points however long it is: each point stands
/// for `stride` consecutive frames, the first one's angles and the largest error of them all (so a
/// one-frame spike stays in the plot). Runs up to kMaxPoints frames (2 min 16 s at 30 Hz) are
/// plotted frame by frame.
class Series {
 public:
  static constexpr std::size_t kMaxPoints = 4096;
  struct Point {
    double t_s, fixation_azimuth_deg, fixation_elevation_deg, gaze_azimuth_deg, gaze_elevation_deg,
        vergence_error_deg, gaze_error_deg;
  };
  void add(const Record& r);
  /// The points so far, the last one possibly standing for fewer than `stride` frames.
  std::vector<Point> points() const;
  std::size_t stride() const { return stride_; }

 private:
  static void merge(Point& into, const Point& later);
  std::vector<Point> points_;
  Point open_{};
  std::size_t open_frames_ = 0;  // frames in open_
  std::size_t stride_ = 1;
};

/// The metrics of a run, computed as frames come (a run of any length in constant memory): what
/// a definition needs of the future (whether the target stays in the fovea for hold_s from a
/// frame) is waited for, and the frames it decides (the tracking frames before acquisition) are
/// held back until then, at most hold_s of them.
class Score {
 public:
  explicit Score(const Config& config) : config_(config) {}
  void add(const Record& r);
  /// The metrics as if the run ended after the last frame added.
  Metrics finish() const;

 private:
  struct Tracked {  // a frame as the tracking metrics read it
    double t_s, gaze_error_deg, vergence_error_deg;
    bool in_fovea, gaze_transient, vergence_transient;
  };
  struct Jump {
    std::size_t k;  // its index in Metrics::refixations_s
    double t_s;     // its first frame's time
    bool closed;    // the next jump came: only a stretch begun before it can re-fixate it
    double from_s;  // the first frame of the current stretch at or after the jump, or NaN
  };
  void track(const Tracked& f);  // a frame after acquisition
  // t within [t0, t0 + transient_s): the transient of a jump, a step or the acquisition at t0.
  bool within_transient(double t, double t0) const noexcept;
  // Within transient_s of the last step of the fixation vergence, or of the acquisition: until the
  // eyes first fixate the target the vergence cannot approach its depth, so that approach is a
  // transient as a depth step's is.
  bool vergence_transient(double t) const noexcept;
  void end_out_stretch();
  void close();  // what the end of the run decides

  Config config_;
  Metrics m_;
  // The whole run.
  double sum_v_ = 0, sum_g_ = 0;
  std::size_t in_fovea_ = 0;
  bool has_previous_ = false;
  double t_first_ = 0, t_previous_ = 0, fixation_vergence_previous_ = 0, range_previous_ = 0;
  unsigned jumps_previous_ = 0;
  // Settling and overshoot, from the last step of the fixation vergence (or the start).
  double t_step_ = 0, step_size_ = 0, worst_overshoot_ = 0;
  bool stepped_ = false, outside_seen_ = false, awaiting_inside_ = false;
  double inside_after_outside_s_ = 0;  // the first frame after the last one outside the band
  // Stretches of frames in the fovea; acquisition and re-fixations.
  bool in_stretch_ = false;
  double stretch_from_s_ = 0;
  bool acquired_ = false;
  double acquired_s_ = INFINITY;    // the acquisition's time (the first frame of its stretch)
  std::vector<Tracked> held_back_;  // the current stretch's frames, before acquisition
  std::vector<Jump> pending_;       // jumps not yet re-fixated nor failed
  // Transients: the last jump or depth step, the last step of the fixation vergence.
  double gaze_step_s_ = -INFINITY, vergence_step_s_ = -INFINITY;
  // Tracking.
  double sum_g_tracking_ = 0, sum_v_tracking_ = 0;
  std::size_t in_fovea_tracking_ = 0, vergence_samples_ = 0;
  bool out_ = false;  // in a stretch of tracking frames out of the fovea
  double out_since_s_ = 0, out_last_s_ = 0;
};

class Evaluator {
 public:
  /// Throws std::invalid_argument for non-positive bands or radii, or negative durations.
  explicit Evaluator(const Config& config);
  ~Evaluator();
  /// Opens run.csv at `path`: from the next frame on, each frame's record is a line of it, written
  /// as it comes. Throws std::runtime_error naming the file if it cannot be written.
  void stream_csv(const std::string& path);
  void add(const Sample& sample);
  Metrics metrics() const { return score_.finish(); }
  /// The frame's record (its eyes' errors from the head's kinematics).
  Record record(const Sample& sample) const;
  /// Angle between an eye's optical axis and the direction from that eye to the target.
  double eye_error_deg(const hal::PerJoint<double>& joints_deg, const Eigen::Vector3d& target_m, bool left) const;
  const Series& series() const { return series_; }

  /// gaze.png (target and gaze azimuth and elevation over time) and vergence_error.png in `dir`,
  /// and completes run.csv (stream_csv). Throws std::runtime_error naming a file that cannot be
  /// written.
  void write_outputs(const std::string& dir);

 private:
  Config config_;
  hal::sim::HeadKinematics kinematics_;
  Score score_;
  Series series_;
  std::string csv_path_;
  std::unique_ptr<std::ofstream> csv_;  // stream_csv's
};

}  // namespace fovea::evaluator
