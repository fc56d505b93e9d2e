#include "evaluator/evaluator.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

#include "plot/plot.hpp"

namespace fovea::evaluator {

Evaluator::Evaluator(const Config& config, std::size_t expected_samples)
    : config_(config), kinematics_(config.geometry) {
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
  records_.reserve(expected_samples);
  fixation_vergence_.reserve(expected_samples);
  target_range_m_.reserve(expected_samples);
}

double Evaluator::eye_error_deg(const hal::PerJoint<double>& joints_deg, const Eigen::Vector3d& target_m,
                                bool left) const {
  const Eigen::Isometry3d pose = kinematics_.camera_pose(joints_deg, left);
  // OpenCV camera axes: the optical axis is +z of the camera frame.
  const Eigen::Vector3d axis = pose.rotation() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d to_target = (target_m - pose.translation()).normalized();
  return std::acos(std::clamp(axis.dot(to_target), -1.0, 1.0)) * 180.0 / M_PI;
}

void Evaluator::add(const Sample& s) {
  using hal::Joint;
  using hal::index;
  const double vergence = s.joints_deg[index(Joint::left_eye)] - s.joints_deg[index(Joint::right_eye)];
  const double left = eye_error_deg(s.joints_deg, s.target_m, true);
  const double right = eye_error_deg(s.joints_deg, s.target_m, false);
  auto azimuth = [](const hal::PerJoint<double>& j) {
    return j[index(Joint::pan)] + 0.5 * (j[index(Joint::left_eye)] + j[index(Joint::right_eye)]);
  };
  records_.push_back({s.t_s, vergence, vergence - s.fixation_vergence_deg, 0.5 * (left + right),
                      std::max(left, right), s.target_azimuth_deg, s.target_elevation_deg, azimuth(s.joints_deg),
                      s.joints_deg[index(Joint::tilt)], azimuth(s.fixation_joints_deg),
                      s.fixation_joints_deg[index(Joint::tilt)],
                      std::max(left, right) < config_.fovea_radius_deg, s.target_jumps, s.target_occluded});
  fixation_vergence_.push_back(s.fixation_vergence_deg);
  target_range_m_.push_back(s.target_m.norm());
}

Metrics Evaluator::metrics() const {
  Metrics m;
  m.samples = records_.size();
  if (records_.empty()) return m;
  double sum_v = 0, sum_g = 0;
  std::size_t in_fovea = 0;
  for (const Record& r : records_) {
    sum_v += r.vergence_error_deg * r.vergence_error_deg;
    sum_g += r.gaze_error_deg * r.gaze_error_deg;
    m.gaze_error_deg_max = std::max(m.gaze_error_deg_max, r.gaze_error_deg);
    // In the fovea: both eyes, not their mean, have the target within the radius.
    if (r.in_fovea) ++in_fovea;
  }
  const auto n = static_cast<double>(records_.size());
  m.vergence_error_deg_rms = std::sqrt(sum_v / n);
  m.gaze_error_deg_rms = std::sqrt(sum_g / n);
  m.vergence_error_deg_final = records_.back().vergence_error_deg;
  m.target_in_fovea_fraction = static_cast<double>(in_fovea) / n;

  // The last step of the fixation vergence (a target jump in depth), or the start.
  std::size_t step = 0;
  for (std::size_t i = 1; i < fixation_vergence_.size(); ++i) {
    if (std::abs(fixation_vergence_[i] - fixation_vergence_[i - 1]) > config_.step_threshold_deg) step = i;
  }
  const double t_step = records_[step].t_s;
  std::size_t last_outside = records_.size();  // none
  for (std::size_t i = step; i < records_.size(); ++i) {
    if (std::abs(records_[i].vergence_error_deg) >= config_.settle_band_deg) last_outside = i;
  }
  if (last_outside == records_.size()) {
    m.vergence_settle_s = 0;
  } else if (last_outside + 1 < records_.size()) {
    m.vergence_settle_s = records_[last_outside + 1].t_s - t_step;
  }
  if (step > 0) {
    const double before = fixation_vergence_[step - 1], after = fixation_vergence_[step];
    const double size = after - before, sign = size > 0 ? 1.0 : -1.0;
    double worst = 0;
    for (std::size_t i = step; i < records_.size(); ++i) {
      worst = std::max(worst, (records_[i].vergence_deg - fixation_vergence_[i]) * sign);
    }
    m.vergence_overshoot_pct = 100.0 * worst / std::abs(size);
  }
  fixation_metrics(m);
  return m;
}

namespace {

double median_of(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

void Evaluator::fixation_metrics(Metrics& m) const {
  const std::size_t n = records_.size();
  // held_until[i]: the last time of the stretch of in-fovea samples that starts at i (or -inf), so
  // "stays in the fovea for hold_s from sample i" is held_until[i] - t_i >= hold_s.
  std::vector<double> held_until(n, -INFINITY);
  for (std::size_t i = n; i-- > 0;) {
    if (!records_[i].in_fovea) continue;
    held_until[i] = i + 1 < n && records_[i + 1].in_fovea ? held_until[i + 1] : records_[i].t_s;
  }
  // A small tolerance: frame stamps in whole nanoseconds make 9 frames at 30 Hz 0.29999... s.
  auto held = [&](std::size_t i) { return held_until[i] - records_[i].t_s >= config_.hold_s - 1e-6; };

  std::size_t acquired = n;
  for (std::size_t i = 0; i < n && acquired == n; ++i) {
    if (held(i)) acquired = i;
  }
  if (acquired < n) m.acquire_s = records_[acquired].t_s - records_.front().t_s;

  // Jumps: where the ground truth's count goes up. Each is re-fixated at the first sample after it,
  // before the next jump, from which the target stays in the fovea for hold_s.
  std::vector<std::size_t> jump_at;
  for (std::size_t i = 1; i < n; ++i) {
    if (records_[i].target_jumps > records_[i - 1].target_jumps) jump_at.push_back(i);
  }
  m.jumps = jump_at.size();
  std::vector<double> refixated;
  for (std::size_t k = 0; k < jump_at.size(); ++k) {
    const std::size_t end = k + 1 < jump_at.size() ? jump_at[k + 1] : n;
    double r = Metrics::kNever;
    for (std::size_t i = jump_at[k]; i < end && r < 0; ++i) {
      if (held(i)) r = records_[i].t_s - records_[jump_at[k]].t_s;
    }
    m.refixations_s.push_back(r);
    if (r < 0) ++m.refixations_failed; else refixated.push_back(r);
  }
  if (!refixated.empty()) {
    m.refixation_s_median = median_of(refixated);
    m.refixation_s_max = *std::max_element(refixated.begin(), refixated.end());
  }

  // Transients: [t, t + transient_s) after each jump and each step of the target's distance (the
  // eyes' direction to it jumps too); for vergence also after each step of the fixation vergence.
  std::vector<std::size_t> gaze_steps = jump_at;
  for (std::size_t i = 1; i < n; ++i) {
    const double dt = records_[i].t_s - records_[i - 1].t_s;
    if (dt > 0 &&
        std::abs(target_range_m_[i] - target_range_m_[i - 1]) > config_.depth_step_m_s * dt) {
      gaze_steps.push_back(i);
      ++m.depth_steps;
    }
  }
  auto within = [&](const std::vector<std::size_t>& starts, double t) {
    for (std::size_t i : starts) {
      const double t0 = records_[i].t_s;
      if (t >= t0 && t < t0 + config_.transient_s) return true;
    }
    return false;
  };
  std::vector<std::size_t> depth_steps;
  for (std::size_t i = 1; i < n; ++i) {
    if (std::abs(fixation_vergence_[i] - fixation_vergence_[i - 1]) > config_.step_threshold_deg) {
      depth_steps.push_back(i);
    }
  }
  double sum_g = 0, max_g = 0, sum_v = 0;
  std::size_t in_fovea = 0, vergence_samples = 0;
  bool out = false;  // in a stretch of tracking samples out of the fovea
  double out_since = 0, out_last = 0;
  auto end_stretch = [&] {
    if (out && out_last - out_since > config_.loss_s) ++m.losses;
    out = false;
  };
  for (std::size_t i = 0; i < n; ++i) {
    const Record& r = records_[i];
    m.occluded_frames += r.target_occluded;
    if (i < acquired || within(gaze_steps, r.t_s)) {
      end_stretch();  // a jump's transient breaks a stretch: the jump is scored by re-fixation
      continue;
    }
    ++m.tracking_samples;
    sum_g += r.gaze_error_deg * r.gaze_error_deg;
    max_g = std::max(max_g, r.gaze_error_deg);
    if (r.in_fovea) {
      ++in_fovea;
      end_stretch();
    } else {
      if (!out) out_since = r.t_s;
      out = true;
      out_last = r.t_s;
    }
    if (!within(depth_steps, r.t_s)) {
      sum_v += r.vergence_error_deg * r.vergence_error_deg;
      ++vergence_samples;
    }
  }
  end_stretch();
  if (m.tracking_samples > 0) {
    const auto t = static_cast<double>(m.tracking_samples);
    m.gaze_error_deg_rms_tracking = std::sqrt(sum_g / t);
    m.gaze_error_deg_max_tracking = max_g;
    m.target_in_fovea_fraction_tracking = static_cast<double>(in_fovea) / t;
  }
  if (vergence_samples > 0) {
    m.vergence_error_deg_rms_tracking = std::sqrt(sum_v / static_cast<double>(vergence_samples));
  }
}

void Evaluator::write_outputs(const std::string& dir) const {
  {
    const std::string path = dir + "/run.csv";
    std::ofstream csv(path);
    csv << "t_s,vergence_deg,vergence_error_deg,gaze_error_deg,target_azimuth_deg,target_elevation_deg,"
           "gaze_azimuth_deg,gaze_elevation_deg,fixation_azimuth_deg,fixation_elevation_deg,target_jumps,"
           "target_occluded,in_fovea\n";
    for (const Record& r : records_) {
      csv << r.t_s << ',' << r.vergence_deg << ',' << r.vergence_error_deg << ',' << r.gaze_error_deg << ','
          << r.target_azimuth_deg << ',' << r.target_elevation_deg << ',' << r.gaze_azimuth_deg << ','
          << r.gaze_elevation_deg << ',' << r.fixation_azimuth_deg << ',' << r.fixation_elevation_deg << ','
          << r.target_jumps << ',' << int(r.target_occluded) << ',' << int(r.in_fovea) << '\n';
    }
    if (!csv) throw std::runtime_error("cannot write '" + path + "'");
  }
  std::vector<double> t, taz, tel, gaz, gel, verr, gerr;
  for (const Record& r : records_) {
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
