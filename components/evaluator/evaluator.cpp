#include "evaluator/evaluator.hpp"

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
  records_.reserve(expected_samples);
  fixation_vergence_.reserve(expected_samples);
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
                      s.fixation_joints_deg[index(Joint::tilt)]});
  fixation_vergence_.push_back(s.fixation_vergence_deg);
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
    if (r.worst_eye_error_deg < config_.fovea_radius_deg) ++in_fovea;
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
  return m;
}

void Evaluator::write_outputs(const std::string& dir) const {
  {
    const std::string path = dir + "/run.csv";
    std::ofstream csv(path);
    csv << "t_s,vergence_deg,vergence_error_deg,gaze_error_deg,target_azimuth_deg,target_elevation_deg,"
           "gaze_azimuth_deg,gaze_elevation_deg,fixation_azimuth_deg,fixation_elevation_deg\n";
    for (const Record& r : records_) {
      csv << r.t_s << ',' << r.vergence_deg << ',' << r.vergence_error_deg << ',' << r.gaze_error_deg << ','
          << r.target_azimuth_deg << ',' << r.target_elevation_deg << ',' << r.gaze_azimuth_deg << ','
          << r.gaze_elevation_deg << ',' << r.fixation_azimuth_deg << ',' << r.fixation_elevation_deg << '\n';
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
