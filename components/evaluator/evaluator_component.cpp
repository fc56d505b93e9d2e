// evaluator: scores a simulated run from ground truth and joint states (see evaluator.hpp), fills
// the run report's "metrics" and writes plots (and, on request, the report's sequence of blended
// images showing vergence) into the run's output folder.
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <utility>

#include "evaluator/evaluator.hpp"
#include "fovea/component.hpp"
#include "plot/plot.hpp"

namespace fovea::evaluator {

class EvaluatorComponent : public Component {
 public:
  static void declare(Declaration& d) {
    d.doc("Simulation only: vergence, gaze and fovea metrics against ground truth; plots");
    d.evaluation_only();
    d.input<msg::HeadGroundTruth>("ground_truth", "sim_head's ground truth (only the evaluator reads it)");
    d.input<msg::JointState>("joint_state", "the head's joints, stamped like the ground truth");
    d.input<msg::StereoImage>("stereo", "for the blended image sequence (optional)", /*triggers=*/false);
    d.param<double>("baseline_m").default_value(0.2).unit("m").range(0.02, 1).doc("as in sim_head");
    d.param<double>("settle_band_deg").default_value(0.25).unit("deg").range(0.001, 10)
        .doc("vergence is settled when |error| stays below this");
    d.param<double>("fovea_radius_deg").default_value(2.0).unit("deg").range(0.01, 30)
        .doc("target in the fovea: both optical axes within this angle of it");
    d.param<double>("hold_s").default_value(0.3).unit("s").range(0, 10).doc(
        "fixated: the target stays in the fovea this long (acquisition, re-fixation)");
    d.param<double>("transient_s")
        .default_value(0.5)
        .unit("s")
        .range(0, 10)
        .doc("left out of the tracking metrics after each jump and depth step");
    d.param<double>("depth_step_m_s")
        .default_value(4.0)
        .unit("m/s")
        .range(0.01, 1000)
        .doc("the target's distance changing faster than this between two frames is a depth step");
    d.param<double>("loss_s").default_value(0.5).unit("s").range(0, 10).doc(
        "out of the fovea longer than this while tracking: a loss");
    d.param<double>("blend_every_s").default_value(0).unit("s").range(0, 60)
        .doc("write a blended left/right image this often (0: never)");
    d.param<bool>("plots").default_value(true).doc("write gaze.png, vergence_error.png and run.csv");
  }

  void configure(Context& ctx) override {
    ctx_ = &ctx;
    truth_in_ = ctx.input<msg::HeadGroundTruth>("ground_truth");
    joints_in_ = ctx.input<msg::JointState>("joint_state");
    stereo_in_ = ctx.input<msg::StereoImage>("stereo");
    Config c;
    c.geometry.baseline_m = ctx.param<double>("baseline_m");
    c.settle_band_deg = ctx.param<double>("settle_band_deg");
    c.fovea_radius_deg = ctx.param<double>("fovea_radius_deg");
    c.hold_s = ctx.param<double>("hold_s");
    c.transient_s = ctx.param<double>("transient_s");
    c.loss_s = ctx.param<double>("loss_s");
    c.depth_step_m_s = ctx.param<double>("depth_step_m_s");
    evaluator_ = std::make_unique<Evaluator>(c);
    blend_every_ns_ = static_cast<std::int64_t>(ctx.param<double>("blend_every_s") * 1e9);
    plots_ = ctx.param<bool>("plots");
    // run.csv as the run goes: a run of any length in constant memory, and its frames on disk if
    // it ends badly.
    if (plots_) evaluator_->stream_csv(ctx.output_dir() + "/run.csv");
    for (const auto& [name, value] : reported(Metrics{})) metrics_.push_back(ctx.metric(name));
    unmatched_metric_ = ctx.metric("unmatched_ground_truth");
  }

  void step(const Trigger&) override {
    while (auto j = joints_in_.take()) {
      JointsAt& slot = joints_[joints_next_++ % joints_.size()];
      slot.stamp_ns = j->hdr().stamp_ns();
      slot.joints = {j->pan_deg(), j->tilt_deg(), j->left_vergence_deg(), j->right_vergence_deg()};
    }
    while (auto g = truth_in_.take()) {
      if (pending_count_ == pending_.size()) ++unmatched_;  // the oldest is given up
      pending_[(pending_first_ + pending_count_) % pending_.size()] = *g;
      if (pending_count_ < pending_.size()) ++pending_count_; else pending_first_ = (pending_first_ + 1) % pending_.size();
    }
    // Ground truth and joint state of one frame carry one stamp; they arrive on two topics in
    // either order, so unmatched ground truth waits for its joint state, until a later joint state
    // came: the head writes them in stamp order, so this one was lost (a network dropping packets
    // at random, multihost_test: the oldest ground truth waited for good, and no frame was
    // evaluated from then on).
    while (pending_count_ > 0) {
      const msg::HeadGroundTruth& g = pending_[pending_first_];
      const JointsAt* match = nullptr;
      for (const auto& j : joints_) {
        if (j.stamp_ns == g.hdr().stamp_ns()) match = &j;
      }
      if (match != nullptr) {
        evaluate(g, *match);
      } else if (joints_next_ > 0 &&
                 joints_[(joints_next_ - 1) % joints_.size()].stamp_ns > g.hdr().stamp_ns()) {
        ++unmatched_;  // the newest joint state is later
      } else {
        break;  // its joint state may still come
      }
      pending_first_ = (pending_first_ + 1) % pending_.size();
      --pending_count_;
    }
    if (blend_every_ns_ > 0) blend();
  }

  void deactivate() override {
    const Metrics m = evaluator_->metrics();
    const auto values = reported(m);
    for (std::size_t i = 0; i < metrics_.size(); ++i) metrics_[i].set(values[i].second);
    unmatched_metric_.set(static_cast<double>(unmatched_));
    if (plots_ && m.samples > 0) evaluator_->write_outputs(ctx_->output_dir());
    if (!blends_.empty()) write_blend_sheet();
  }

 private:
  // The metrics the run report gets, by name: configure declares them, deactivate sets them.
  static std::array<std::pair<const char*, double>, 21> reported(const Metrics& m) {
    const auto n = [](std::size_t v) { return static_cast<double>(v); };
    return {{{"vergence_error_deg_final", m.vergence_error_deg_final},
             {"vergence_error_deg_rms", m.vergence_error_deg_rms},
             {"vergence_settle_s", m.vergence_settle_s},
             {"vergence_overshoot_pct", m.vergence_overshoot_pct},
             {"gaze_error_deg_rms", m.gaze_error_deg_rms},
             {"gaze_error_deg_max", m.gaze_error_deg_max},
             {"target_in_fovea_fraction", m.target_in_fovea_fraction},
             {"evaluated_frames", n(m.samples)},
             {"acquire_s", m.acquire_s},
             {"jumps", n(m.jumps)},
             {"refixation_s_median", m.refixation_s_median},
             {"refixation_s_max", m.refixation_s_max},
             {"refixations_failed", n(m.refixations_failed)},
             {"gaze_error_deg_rms_tracking", m.gaze_error_deg_rms_tracking},
             {"gaze_error_deg_max_tracking", m.gaze_error_deg_max_tracking},
             {"target_in_fovea_fraction_tracking", m.target_in_fovea_fraction_tracking},
             {"vergence_error_deg_rms_tracking", m.vergence_error_deg_rms_tracking},
             {"tracking_frames", n(m.tracking_samples)},
             {"losses", n(m.losses)},
             {"occluded_frames", n(m.occluded_frames)},
             {"depth_steps", n(m.depth_steps)}}};
  }

  struct JointsAt {
    std::int64_t stamp_ns = -1;
    hal::PerJoint<double> joints{};
  };

  // One frame: its ground truth and the joints of its stamp.
  void evaluate(const msg::HeadGroundTruth& g, const JointsAt& joints) {
    Sample s;
    s.t_s = seconds_since_start(g.hdr().stamp_ns());
    s.target_m = {g.target_x_m(), g.target_y_m(), g.target_z_m()};
    s.target_azimuth_deg = g.target_azimuth_deg();
    s.target_elevation_deg = g.target_elevation_deg();
    s.fixation_vergence_deg = g.fixation_vergence_deg();
    s.fixation_joints_deg = {g.fixation_pan_deg(), g.fixation_tilt_deg(),
                             g.fixation_left_vergence_deg(), g.fixation_right_vergence_deg()};
    s.joints_deg = joints.joints;
    s.target_jumps = g.target_jumps();
    s.target_occluded = g.target_occluded();
    evaluator_->add(s);
  }

  // Time since the first ground truth (the scenario's start: lockstep stamps start at 0, realtime
  // ones are the system clock's), for the samples, the plots and the blended images' labels.
  double seconds_since_start(std::int64_t stamp_ns) noexcept {
    if (origin_ns_ < 0) origin_ns_ = stamp_ns;
    return static_cast<double>(stamp_ns - origin_ns_) / 1e9;
  }

  // The report's "sequence of blended images showing vergence": left and right averaged, so a
  // fixated target shows sharp and everything at another depth shows double.
  void blend() {
    auto s = stereo_in_.take_latest();
    // Images before the scenario's start (sim_head's realtime warm-up) are not part of the run.
    if (!s || origin_ns_ < 0 || s->hdr().stamp_ns() < std::max(next_blend_ns_, origin_ns_)) return;
    next_blend_ns_ = s->hdr().stamp_ns() + blend_every_ns_;
    const int w = static_cast<int>(s->width()), h = static_cast<int>(s->height());
    const cv::Mat left(h, w, CV_8UC3, const_cast<std::uint8_t*>(s->left().data()));
    const cv::Mat right(h, w, CV_8UC3, const_cast<std::uint8_t*>(s->right().data()));
    cv::Mat blended;
    cv::addWeighted(left, 0.5, right, 0.5, 0, blended);
    if (!s.still_valid()) return;
    char name[64];
    std::snprintf(name, sizeof name, "/blend_%03llu.png",
                  static_cast<unsigned long long>(written_));
    plot::write_png(blended, ctx_->output_dir() + name);
    // The sheet: every stride-th image, the stride doubled (every other one dropped) whenever it
    // would hold more than kSheetImages, so that it spans the whole run in constant memory.
    if (written_++ % sheet_stride_ != 0) return;
    cv::putText(blended, plot::number(seconds_since_start(s->hdr().stamp_ns()), 2) + " s", {10, 30},
                cv::FONT_HERSHEY_SIMPLEX, 0.9, cv::Scalar(255, 255, 255), 2, cv::LINE_AA);
    cv::Mat small;
    cv::resize(blended, small, {w / 2, h / 2}, 0, 0, cv::INTER_AREA);
    blends_.push_back(small);
    if (blends_.size() > kSheetImages) {
      std::size_t kept = 0;
      for (std::size_t i = 0; i < blends_.size(); i += 2) blends_[kept++] = blends_[i];
      blends_.resize(kept);
      sheet_stride_ *= 2;
    }
  }

  void write_blend_sheet() const {
    const int cols = std::min<int>(4, static_cast<int>(blends_.size()));
    const int rows = (static_cast<int>(blends_.size()) + cols - 1) / cols;
    const cv::Size cell = blends_.front().size();
    cv::Mat sheet(rows * cell.height, cols * cell.width, CV_8UC3, cv::Scalar(255, 255, 255));
    for (std::size_t i = 0; i < blends_.size(); ++i) {
      const int r = static_cast<int>(i) / cols, c = static_cast<int>(i) % cols;
      blends_[i].copyTo(sheet(cv::Rect(c * cell.width, r * cell.height, cell.width, cell.height)));
    }
    plot::write_png(sheet, ctx_->output_dir() + "/blended_sequence.png");
  }

  Context* ctx_ = nullptr;
  Input<msg::HeadGroundTruth> truth_in_;
  Input<msg::JointState> joints_in_;
  Input<msg::StereoImage> stereo_in_;
  std::unique_ptr<Evaluator> evaluator_;
  std::array<JointsAt, 64> joints_{};
  std::size_t joints_next_ = 0;
  std::array<msg::HeadGroundTruth, 64> pending_{};
  std::size_t pending_first_ = 0, pending_count_ = 0;
  std::int64_t origin_ns_ = -1;  // the first ground truth's stamp
  std::uint64_t unmatched_ = 0;  // ground truth given up: its joint state never came
  std::int64_t blend_every_ns_ = 0, next_blend_ns_ = 0;
  bool plots_ = true;
  static constexpr std::size_t kSheetImages = 12;
  std::vector<cv::Mat> blends_;  // the sheet's, at most kSheetImages
  std::uint64_t written_ = 0;    // blend_NNN.png written
  std::uint64_t sheet_stride_ = 1;
  std::vector<Metric> metrics_;
  Metric unmatched_metric_;
};

}  // namespace fovea::evaluator

FOVEA_COMPONENT(fovea::evaluator::EvaluatorComponent, "evaluator")
