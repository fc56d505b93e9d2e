#include "evaluator/evaluator.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

#include "plot/plot.hpp"

namespace fovea::evaluator {

namespace {

double median_of(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

// --- Series ----------------------------------------------------------------------------------

void Series::merge(Point& into, const Point& later) {
  auto larger = [](double a, double b) { return std::abs(b) > std::abs(a) ? b : a; };
  into.vergence_error_deg = larger(into.vergence_error_deg, later.vergence_error_deg);
  into.gaze_error_deg = larger(into.gaze_error_deg, later.gaze_error_deg);
}

void Series::add(const Record& r) {
  const Point p{r.t_s,
                r.fixation_azimuth_deg,
                r.fixation_elevation_deg,
                r.gaze_azimuth_deg,
                r.gaze_elevation_deg,
                r.vergence_error_deg,
                r.gaze_error_deg};
  if (open_frames_ == 0) {
    open_ = p;
  } else {
    merge(open_, p);
  }
  if (++open_frames_ < stride_) return;
  points_.push_back(open_);
  open_frames_ = 0;
  if (points_.size() < kMaxPoints) return;
  // Full: every two points become one, each standing for twice the frames.
  for (std::size_t i = 0; i < points_.size() / 2; ++i) {
    Point p2 = points_[2 * i];
    merge(p2, points_[2 * i + 1]);
    points_[i] = p2;
  }
  points_.resize(points_.size() / 2);
  stride_ *= 2;
}

std::vector<Series::Point> Series::points() const {
  std::vector<Point> out = points_;
  if (open_frames_ > 0) out.push_back(open_);
  return out;
}

// --- Score -----------------------------------------------------------------------------------

void Score::add(const Record& r) {
  const double t = r.t_s;
  ++m_.samples;
  sum_v_ += r.vergence_error_deg * r.vergence_error_deg;
  sum_g_ += r.gaze_error_deg * r.gaze_error_deg;
  m_.gaze_error_deg_max = std::max(m_.gaze_error_deg_max, r.gaze_error_deg);
  // In the fovea: both eyes, not their mean, have the target within the radius.
  if (r.in_fovea) ++in_fovea_;
  m_.vergence_error_deg_final = r.vergence_error_deg;
  m_.occluded_frames += r.target_occluded;

  // Steps: of the fixation vergence (a target jump in depth), of the target's direction (the
  // ground truth's jump count) and of its distance (faster than depth_step_m_s: the eyes' direction
  // to it jumps too).
  bool jumped = false;
  if (!has_previous_) {
    t_first_ = t;
    t_step_ = t;
  } else {
    if (std::abs(r.fixation_vergence_deg - fixation_vergence_previous_) >
        config_.step_threshold_deg) {
      stepped_ = true;
      t_step_ = t;
      step_size_ = r.fixation_vergence_deg - fixation_vergence_previous_;
      worst_overshoot_ = 0;
      outside_seen_ = awaiting_inside_ = false;
      vergence_step_s_ = t;
    }
    if (r.target_jumps > jumps_previous_) {
      jumped = true;
      ++m_.jumps;
      gaze_step_s_ = t;
    }
    const double dt = t - t_previous_;
    if (dt > 0 && std::abs(r.target_range_m - range_previous_) > config_.depth_step_m_s * dt) {
      ++m_.depth_steps;
      gaze_step_s_ = t;
    }
  }
  has_previous_ = true;
  t_previous_ = t;
  fixation_vergence_previous_ = r.fixation_vergence_deg;
  range_previous_ = r.target_range_m;
  jumps_previous_ = r.target_jumps;

  // Settled: the first frame after the last one outside the band since the step.
  if (std::abs(r.vergence_error_deg) >= config_.settle_band_deg) {
    outside_seen_ = awaiting_inside_ = true;
  } else if (awaiting_inside_) {
    inside_after_outside_s_ = t;
    awaiting_inside_ = false;
  }
  if (stepped_) {
    const double sign = step_size_ > 0 ? 1.0 : -1.0;
    worst_overshoot_ =
        std::max(worst_overshoot_, (r.vergence_deg - r.fixation_vergence_deg) * sign);
  }

  // A jump closes the ones before it: a stretch that begins from now on re-fixates this one.
  if (jumped) {
    for (auto it = pending_.begin(); it != pending_.end();) {
      it->closed = true;
      if (std::isnan(it->from_s)) {
        m_.refixations_s[it->k] = Metrics::kNever;
        it = pending_.erase(it);
      } else {
        ++it;
      }
    }
    pending_.push_back({m_.refixations_s.size(), t, false, NAN});
    m_.refixations_s.push_back(Metrics::kNever);
  }

  // Fixated from a frame: the target stays in the fovea from it for hold_s. A small tolerance:
  // frame stamps in whole nanoseconds make 9 frames at 30 Hz 0.29999... s.
  const Tracked f{t,
                  r.gaze_error_deg,
                  r.vergence_error_deg,
                  r.in_fovea,
                  within_transient(t, gaze_step_s_),
                  vergence_transient(t)};
  const double hold = config_.hold_s - 1e-6;
  if (r.in_fovea) {
    if (!in_stretch_) stretch_from_s_ = t;
    in_stretch_ = true;
    for (auto it = pending_.begin(); it != pending_.end();) {
      if (std::isnan(it->from_s) && !it->closed) it->from_s = std::max(stretch_from_s_, it->t_s);
      if (!std::isnan(it->from_s) && t - it->from_s >= hold) {
        m_.refixations_s[it->k] = it->from_s - it->t_s;
        it = pending_.erase(it);
      } else {
        ++it;
      }
    }
  } else {
    in_stretch_ = false;
    for (auto it = pending_.begin(); it != pending_.end();) {
      it->from_s = NAN;
      if (it->closed) {  // re-fixated by no stretch begun before the next jump
        it = pending_.erase(it);
      } else {
        ++it;
      }
    }
  }

  // Tracking: after acquisition (the first frame from which the target is fixated) and outside
  // every jump's and depth step's transient.
  if (acquired_) {
    track(f);
    return;
  }
  if (!r.in_fovea) {
    held_back_.clear();  // before acquisition
    return;
  }
  held_back_.push_back(f);
  if (t - stretch_from_s_ >= hold) {
    acquired_ = true;
    acquired_s_ = stretch_from_s_;
    m_.acquire_s = stretch_from_s_ - t_first_;
    for (Tracked& h : held_back_) {
      h.vergence_transient = vergence_transient(h.t_s) || h.vergence_transient;
      track(h);
    }
    held_back_.clear();
    held_back_.shrink_to_fit();
  }
}

bool Score::within_transient(double t, double t0) const noexcept {
  return t >= t0 && t < t0 + config_.transient_s;
}

bool Score::vergence_transient(double t) const noexcept {
  return within_transient(t, vergence_step_s_) || within_transient(t, acquired_s_);
}

void Score::end_out_stretch() {
  if (out_ && out_last_s_ - out_since_s_ > config_.loss_s) ++m_.losses;
  out_ = false;
}

void Score::track(const Tracked& f) {
  if (f.gaze_transient) {
    end_out_stretch();  // a jump's transient breaks a stretch: the jump is scored by re-fixation
    return;
  }
  ++m_.tracking_samples;
  sum_g_tracking_ += f.gaze_error_deg * f.gaze_error_deg;
  m_.gaze_error_deg_max_tracking = std::max(m_.gaze_error_deg_max_tracking, f.gaze_error_deg);
  if (f.in_fovea) {
    ++in_fovea_tracking_;
    end_out_stretch();
  } else {
    if (!out_) out_since_s_ = f.t_s;
    out_ = true;
    out_last_s_ = f.t_s;
  }
  if (!f.vergence_transient) {
    sum_v_tracking_ += f.vergence_error_deg * f.vergence_error_deg;
    ++vergence_samples_;
  }
}

void Score::close() {
  Metrics& m = m_;
  if (m.samples == 0) {
    m = Metrics{};
    return;
  }
  const auto n = static_cast<double>(m.samples);
  m.vergence_error_deg_rms = std::sqrt(sum_v_ / n);
  m.gaze_error_deg_rms = std::sqrt(sum_g_ / n);
  m.target_in_fovea_fraction = static_cast<double>(in_fovea_) / n;
  if (!outside_seen_) {
    m.vergence_settle_s = 0;
  } else if (!awaiting_inside_) {
    m.vergence_settle_s = inside_after_outside_s_ - t_step_;
  }
  if (stepped_) m.vergence_overshoot_pct = 100.0 * worst_overshoot_ / std::abs(step_size_);
  // Jumps still waiting are not re-fixated: the run ended first.
  pending_.clear();
  std::vector<double> refixated;
  for (double r : m.refixations_s) {
    if (r < 0) {
      ++m.refixations_failed;
    } else {
      refixated.push_back(r);
    }
  }
  if (!refixated.empty()) {
    m.refixation_s_median = median_of(refixated);
    m.refixation_s_max = *std::max_element(refixated.begin(), refixated.end());
  }
  end_out_stretch();
  if (m.tracking_samples > 0) {
    const auto t = static_cast<double>(m.tracking_samples);
    m.gaze_error_deg_rms_tracking = std::sqrt(sum_g_tracking_ / t);
    m.target_in_fovea_fraction_tracking = static_cast<double>(in_fovea_tracking_) / t;
  } else {
    m.gaze_error_deg_max_tracking = Metrics::kNever;
  }
  if (vergence_samples_ > 0) {
    m.vergence_error_deg_rms_tracking =
        std::sqrt(sum_v_tracking_ / static_cast<double>(vergence_samples_));
  }
}

Metrics Score::finish() const {
  Score s = *this;
  s.close();
  return s.m_;
}

// --- Evaluator -------------------------------------------------------------------------------

Evaluator::Evaluator(const Config& config)
    : config_(config), kinematics_(config.geometry), score_(config) {
  if (!(config.settle_band_deg > 0)) {
    throw std::invalid_argument("settle_band_deg = " + std::to_string(config.settle_band_deg) + " must be > 0");
  }
  if (!(config.fovea_radius_deg > 0)) {
    throw std::invalid_argument("fovea_radius_deg = " + std::to_string(config.fovea_radius_deg) + " must be > 0");
  }
  for (const auto& [name, value] : {std::pair{"hold_s", config.hold_s},
                                    {"transient_s", config.transient_s},
                                    {"loss_s", config.loss_s},
                                    {"depth_step_m_s", config.depth_step_m_s}}) {
    if (!(value >= 0)) throw std::invalid_argument(std::string(name) + " = " + std::to_string(value) + " must be >= 0");
  }
}

Evaluator::~Evaluator() = default;

double Evaluator::eye_error_deg(const hal::PerJoint<double>& joints_deg, const Eigen::Vector3d& target_m,
                                bool left) const {
  const Eigen::Isometry3d pose = kinematics_.camera_pose(joints_deg, left);
  // OpenCV camera axes: the optical axis is +z of the camera frame.
  const Eigen::Vector3d axis = pose.rotation() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d to_target = (target_m - pose.translation()).normalized();
  return std::acos(std::clamp(axis.dot(to_target), -1.0, 1.0)) * 180.0 / M_PI;
}

Record Evaluator::record(const Sample& s) const {
  using hal::Joint;
  using hal::index;
  const double vergence = s.joints_deg[index(Joint::left_eye)] - s.joints_deg[index(Joint::right_eye)];
  const double left = eye_error_deg(s.joints_deg, s.target_m, true);
  const double right = eye_error_deg(s.joints_deg, s.target_m, false);
  auto azimuth = [](const hal::PerJoint<double>& j) {
    return j[index(Joint::pan)] + 0.5 * (j[index(Joint::left_eye)] + j[index(Joint::right_eye)]);
  };
  return {s.t_s,
          vergence,
          vergence - s.fixation_vergence_deg,
          0.5 * (left + right),
          std::max(left, right),
          s.target_azimuth_deg,
          s.target_elevation_deg,
          azimuth(s.joints_deg),
          s.joints_deg[index(Joint::tilt)],
          azimuth(s.fixation_joints_deg),
          s.fixation_joints_deg[index(Joint::tilt)],
          std::max(left, right) < config_.fovea_radius_deg,
          s.target_jumps,
          s.target_occluded,
          s.fixation_vergence_deg,
          s.target_m.norm()};
}

void Evaluator::stream_csv(const std::string& path) {
  auto csv = std::make_unique<std::ofstream>(path);
  *csv << "t_s,vergence_deg,vergence_error_deg,gaze_error_deg,target_azimuth_deg,"
          "target_elevation_deg,gaze_azimuth_deg,gaze_elevation_deg,fixation_azimuth_deg,"
          "fixation_elevation_deg,target_jumps,target_occluded,in_fovea\n";
  if (!*csv) throw std::runtime_error("cannot write '" + path + "'");
  csv_path_ = path;
  csv_ = std::move(csv);
}

void Evaluator::add(const Sample& sample) {
  const Record r = record(sample);
  score_.add(r);
  series_.add(r);
  if (!csv_) return;
  *csv_ << r.t_s << ',' << r.vergence_deg << ',' << r.vergence_error_deg << ',' << r.gaze_error_deg
        << ',' << r.target_azimuth_deg << ',' << r.target_elevation_deg << ',' << r.gaze_azimuth_deg
        << ',' << r.gaze_elevation_deg << ',' << r.fixation_azimuth_deg << ','
        << r.fixation_elevation_deg << ',' << r.target_jumps << ',' << int(r.target_occluded) << ','
        << int(r.in_fovea) << '\n';
}

void Evaluator::write_outputs(const std::string& dir) {
  if (csv_) {
    csv_->flush();
    if (!*csv_) throw std::runtime_error("cannot write '" + csv_path_ + "'");
  }
  std::vector<double> t, taz, tel, gaz, gel, verr, gerr;
  for (const Series::Point& r : series_.points()) {
    t.push_back(r.t_s);
    taz.push_back(r.fixation_azimuth_deg);
    tel.push_back(r.fixation_elevation_deg);
    gaz.push_back(r.gaze_azimuth_deg);
    gel.push_back(r.gaze_elevation_deg);
    verr.push_back(r.vergence_error_deg);
    gerr.push_back(r.gaze_error_deg);
  }
  const double t0 = t.empty() ? 0 : t.front(), t1 = t.empty() || t.back() <= t0 ? t0 + 1 : t.back();
  {
    cv::Mat canvas(760, 900, CV_8UC3, cv::Scalar(255, 255, 255));
    const auto [a0, a1] = plot::range_of({&taz, &gaz});
    const auto [e0, e1] = plot::range_of({&tel, &gel});
    const plot::Panel az{{90, 50, 780, 280}, t0, t1, a0, a1};
    const plot::Panel el{{90, 410, 780, 280}, t0, t1, e0, e1};
    az.draw(canvas, "time [s]", "pan + version [deg]", 10, 6, 1, 1);
    el.draw(canvas, "time [s]", "tilt [deg]", 10, 6, 1, 1);
    az.line(canvas, t, taz, plot::colour(0), 3);
    az.line(canvas, t, gaz, plot::colour(1), 1);
    el.line(canvas, t, tel, plot::colour(0), 3);
    el.line(canvas, t, gel, plot::colour(1), 1);
    plot::legend(canvas, {az.box.x + 12, az.box.y + 12}, {"target (the angles that fixate it)", "gaze"}, {3, 1});
    plot::title(canvas, "Target and gaze, in joint angles", {90, 32});
    plot::write_png(canvas, dir + "/gaze.png");
  }
  {
    cv::Mat canvas(420, 900, CV_8UC3, cv::Scalar(255, 255, 255));
    const auto [v0, v1] = plot::range_of({&verr, &gerr});
    const plot::Panel p{{90, 50, 780, 300}, t0, t1, std::min(v0, -config_.settle_band_deg * 2), std::max(v1, config_.settle_band_deg * 2)};
    p.draw(canvas, "time [s]", "error [deg]", 10, 6, 1, 2);
    for (double band : {config_.settle_band_deg, -config_.settle_band_deg}) {
      cv::line(canvas, p.at(t0, band), p.at(t1, band), cv::Scalar(170, 170, 170), 1, cv::LINE_AA);
    }
    p.line(canvas, t, verr, plot::colour(0), 2);
    p.line(canvas, t, gerr, plot::colour(1), 1);
    plot::legend(canvas, {p.box.x + 12, p.box.y + 12}, {"vergence error", "gaze error"}, {2, 1});
    plot::title(canvas, "Vergence and gaze error (grey: settling band)", {90, 32});
    plot::write_png(canvas, dir + "/vergence_error.png");
  }
}

}  // namespace fovea::evaluator
