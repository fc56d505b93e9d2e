// A simulated head that publishes log-polar maps: until the logpolar component is on this branch,
// it stands in for sim_head -> logpolar in the control tests. It renders both eyes of a scenario
// (hal::sim::SimHead), maps them with logpolar::Retina into LogPolarStereoImage loans, publishes
// the joint state and a synthetic Disparity (the target's projection into both eyes,
// x_left - x_right) stamped like the frame, and runs sim_head's lockstep protocol: frame k+1 is
// rendered when `answers` commands stamped with frame k's stamp arrived.
//
// It also scores what the controllers see, from the ground truth it owns, as metrics: the target's
// image offset and disparity at the first and last frames, how much of each ZDF mask lies on the
// target while it is fixated, and the centroid next to the true offset.
#include <array>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>

#include "common/logpolar_io.hpp"
#include "fovea/component.hpp"
#include "hal/plugins/head_io.hpp"
#include "hal/sim/sim_head.hpp"
#include "logpolar/logpolar.hpp"

namespace fovea::test {

class LogPolarHead : public Component {
 public:
  static void declare(Declaration& d) {
    d.doc(
        "Test head: sim_head's renders as log-polar maps, a synthetic disparity, lockstep, "
        "scoring");
    d.input<msg::JointCommand>("command",
                               "joint commands; hdr.stamp_ns = the stamp of the frame answered");
    d.input<msg::LogPolarMask>("mask", "ZDF masks to score", /*triggers=*/false);
    d.input<msg::TargetEstimate>("target", "centroids to score", /*triggers=*/false);
    d.output<msg::LogPolarStereoImage>("logpolar", "both eyes' log-polar maps");
    d.output<msg::JointState>("joint_state", "joints at each frame");
    d.output<msg::Disparity>("disparity", "the target's true disparity, x_left - x_right");
    d.output<msg::ClockTick>("clock", "graph time");
    d.param<std::string>("scenario").doc("target motion script (hal/README.md)");
    d.param<double>("fps").default_value(30).unit("Hz").range(1, 1000).doc(
        "frame rate in graph time");
    d.param<int>("answers").default_value(1).range(0, 16).doc("commands that answer each frame");
    d.param<double>("answer_timeout_s")
        .default_value(2)
        .unit("s")
        .range(0.05, 600)
        .doc("wall time to wait");
    d.param<std::string>("encoding")
        .default_value("bgr8")
        .choices({"bgr8", "mono8"})
        .doc("cells' encoding");
    d.param<double>("pan_deg").default_value(0).unit("deg").range(-60, 60).doc("initial pan");
    d.param<double>("tilt_deg").default_value(0).unit("deg").range(-30, 30).doc("initial tilt");
    d.param<double>("vergence_deg")
        .default_value(0)
        .unit("deg")
        .range(0, 40)
        .doc("initial vergence");
    d.param<double>("noise_sigma").default_value(0).unit("grey").range(0, 50).doc("image noise");
    d.param<bool>("trace").default_value(false).doc(
        "log joints and the target's offset at every frame");
    d.periodic("fps", Declaration::Pacing::kWallClock);
  }

  void configure(Context& ctx) override {
    ctx_ = &ctx;
    command_in_ = ctx.input<msg::JointCommand>("command");
    mask_in_ = ctx.input<msg::LogPolarMask>("mask");
    target_in_ = ctx.input<msg::TargetEstimate>("target");
    image_out_ = ctx.output<msg::LogPolarStereoImage>("logpolar");
    state_out_ = ctx.output<msg::JointState>("joint_state");
    disparity_out_ = ctx.output<msg::Disparity>("disparity");
    clock_out_ = ctx.output<msg::ClockTick>("clock");
    if (!ctx.clock().simulated())
      throw std::invalid_argument("test_logpolar_head needs <clock source=\"topic\">");
    period_ns_ = static_cast<std::int64_t>(std::llround(1e9 / ctx.param<double>("fps")));
    answers_needed_ = ctx.param<int>("answers");
    timeout_ticks_ = static_cast<int>(
        std::ceil(ctx.param<double>("answer_timeout_s") * ctx.param<double>("fps")));
    mono_ = ctx.param<std::string>("encoding") == "mono8";
    trace_ = ctx.param<bool>("trace");
    hal::sim::SimHeadConfig c;
    c.scenario_path = ctx.param<std::string>("scenario");
    c.camera.effects.noise_sigma = ctx.param<double>("noise_sigma");
    const double vergence = ctx.param<double>("vergence_deg");
    c.servo.initial_position_deg = {ctx.param<double>("pan_deg"), ctx.param<double>("tilt_deg"),
                                    vergence / 2, -vergence / 2};
    head_ = std::make_unique<hal::sim::SimHead>(c);
    duration_ns_ = static_cast<std::int64_t>(head_->scenario().duration_s * 1e9);
    const auto& k = c.camera.left;
    focal_px_ = k.fx_px;
    cx_px_ = k.cx_px;
    cy_px_ = k.cy_px;
    width_px_ = k.width_px;
    retina_ = std::make_unique<logpolar::Retina>(k.width_px, k.height_px);
    for (const char* name :
         {"frames", "offset_px_first", "offset_px_last", "disparity_px_first", "disparity_px_last",
          "mask_on_target_fraction", "masks_scored", "centroid_x_px_mean", "centroid_y_px_mean",
          "true_x_px_mean", "true_y_px_mean", "centroids_scored", "pan_deg_last", "tilt_deg_last",
          "fixation_pan_deg", "fixation_tilt_deg"}) {
      metrics_[metric_count_++] = ctx.metric(std::string("head_") + name);
    }
  }

  void step(const Trigger& trigger) override {
    score();
    if (finished_) {
      drain_commands();
      return;
    }
    drain_commands();
    if (frames_ == 0) {
      render(0);
      return;
    }
    if (trigger.kind == Trigger::Kind::kPeriod) ++ticks_waiting_;
    if (answers_ < answers_needed_ && ticks_waiting_ <= timeout_ticks_) return;
    render(frame_ns_ + period_ns_);
  }

 private:
  struct Truth {
    std::int64_t stamp_ns = -1;
    double x_px = 0, y_px = 0;  // target centre, mean of both eyes, from the image centre
    double disparity_px = 0;
    double half_size_px = 0;  // half the target's side in the left image
    double left_x_px = 0, left_y_px = 0;
  };
  enum MetricIndex {
    kFrames,
    kOffsetFirst,
    kOffsetLast,
    kDisparityFirst,
    kDisparityLast,
    kOnTarget,
    kMasks,
    kCentroidX,
    kCentroidY,
    kTrueX,
    kTrueY,
    kCentroids,
    kPan,
    kTilt,
    kFixPan,
    kFixTilt
  };

  void drain_commands() {
    while (auto c = command_in_.take()) {
      hal::plugins::apply_command(head_->motors(), *c, frame_ns_, counts_);
      if (c->hdr().stamp_ns() == frame_ns_) ++answers_;
    }
  }

  Truth truth_at(std::int64_t t_ns) const {
    Truth t;
    t.stamp_ns = t_ns;
    const auto g = head_->ground_truth(t_ns);
    const auto s = head_->motors().state();
    hal::PerJoint<double> joints{};
    for (hal::Joint j : hal::kAllJoints)
      joints[hal::index(j)] = s.joints[hal::index(j)].position_deg;
    double x[2], y[2], z[2];
    for (int eye = 0; eye < 2; ++eye) {
      const Eigen::Vector3d p =
          head_->kinematics().camera_pose(joints, eye == 0).inverse() * g.target_m;
      x[eye] = focal_px_ * p.x() / p.z() + cx_px_;
      y[eye] = focal_px_ * p.y() / p.z() + cy_px_;
      z[eye] = p.z();
    }
    t.x_px = (x[0] + x[1]) / 2 - cx_px_;
    t.y_px = (y[0] + y[1]) / 2 - cy_px_;
    t.disparity_px = x[0] - x[1];
    t.left_x_px = x[0];
    t.left_y_px = y[0];
    t.half_size_px = focal_px_ * head_->scenario().target.plane.width_m / 2 / z[0];
    return t;
  }

  void render(std::int64_t t_ns) {
    if (duration_ns_ > 0 && t_ns > duration_ns_) {
      finished_ = true;
      ctx_->request_shutdown("scenario over");
      return;
    }
    frame_ns_ = t_ns;
    answers_ = 0;
    ticks_waiting_ = 0;
    head_->motors().update(t_ns);
    msg::ClockTick tick;
    tick.now_ns(t_ns);
    tick.tick(frames_);
    clock_out_.publish(tick);

    msg::JointState state;
    hal::plugins::fill_joint_state(head_->motors().state(), state);
    state.hdr().stamp_ns(t_ns);
    state_out_.publish(state);

    const Truth truth = truth_at(t_ns);
    truths_[frames_ % truths_.size()] = truth;
    if (head_->camera().grab(t_ns, frame_)) {
      if (auto image = image_out_.loan()) {
        components::fill_geometry(*retina_, image->geometry());
        image->encoding(mono_ ? msg::ENCODING_MONO8 : msg::ENCODING_BGR8);
        const int type = mono_ ? CV_32FC1 : CV_32FC3;
        cv::Mat left(retina_->map_size(), type, image->left().data());
        cv::Mat right(retina_->map_size(), type, image->right().data());
        if (mono_) {
          cv::cvtColor(frame_.left, grey_left_, cv::COLOR_BGR2GRAY);
          cv::cvtColor(frame_.right, grey_right_, cv::COLOR_BGR2GRAY);
          retina_->map(grey_left_, left);
          retina_->map(grey_right_, right);
        } else {
          retina_->map(frame_.left, left);
          retina_->map(frame_.right, right);
        }
        image->hdr().stamp_ns(t_ns);
        hal::plugins::set_frame_id(image->hdr(), "head");
        image.publish();
      }
    }
    msg::Disparity d;
    d.hdr().stamp_ns(t_ns);
    d.method(msg::METHOD_NCC);
    d.disparity_px(static_cast<float>(truth.disparity_px));
    d.normalized(static_cast<float>(truth.disparity_px / width_px_));
    d.confidence(1.0f);
    d.channel_count(0);
    disparity_out_.publish(d);

    if (frames_ == 0) {
      metrics_[kOffsetFirst].set(std::hypot(truth.x_px, truth.y_px));
      metrics_[kDisparityFirst].set(truth.disparity_px);
    }
    metrics_[kOffsetLast].set(std::hypot(truth.x_px, truth.y_px));
    metrics_[kDisparityLast].set(truth.disparity_px);
    const auto joints = head_->motors().state().joints;
    const auto fixation = head_->ground_truth(t_ns).fixation.joints_deg;
    metrics_[kPan].set(joints[hal::index(hal::Joint::pan)].position_deg);
    metrics_[kTilt].set(joints[hal::index(hal::Joint::tilt)].position_deg);
    metrics_[kFixPan].set(fixation[hal::index(hal::Joint::pan)]);
    metrics_[kFixTilt].set(fixation[hal::index(hal::Joint::tilt)]);
    if (trace_) {
      char line[160];
      std::snprintf(line, sizeof line,
                    "t %.3f pan %.2f tilt %.2f target (%.1f, %.1f) px disparity %.1f px",
                    static_cast<double>(t_ns) / 1e9, joints[0].position_deg, joints[1].position_deg,
                    truth.x_px, truth.y_px, truth.disparity_px);
      ctx_->log(line);
    }
    metrics_[kFrames].set(static_cast<double>(++frames_));
  }

  const Truth* truth_of(std::int64_t stamp_ns) const {
    for (const Truth& t : truths_) {
      if (t.stamp_ns == stamp_ns) return &t;
    }
    return nullptr;
  }

  void score() {
    while (auto m = mask_in_.take()) {
      const Truth* t = truth_of(m->hdr().stamp_ns());
      // Scored while fixated: the target within 10 px of the centre and 2 px of zero disparity.
      if (t == nullptr || std::hypot(t->x_px, t->y_px) > 10 || std::abs(t->disparity_px) > 2)
        continue;
      double marked = 0, on = 0;
      for (int cell = 0; cell < retina_->cells(); ++cell) {
        if (m->cells()[cell] == 0 || retina_->is_open(cell)) continue;
        const cv::Point2d p = retina_->cell_centre_px(cell);
        const double area = retina_->pixel_count(cell);
        marked += area;
        if (std::abs(p.x - t->left_x_px) <= t->half_size_px &&
            std::abs(p.y - t->left_y_px) <= t->half_size_px) {
          on += area;
        }
      }
      if (marked <= 0) continue;
      on_target_sum_ += on / marked;
      metrics_[kOnTarget].set(on_target_sum_ / static_cast<double>(++masks_scored_));
      metrics_[kMasks].set(static_cast<double>(masks_scored_));
    }
    while (auto c = target_in_.take()) {
      const Truth* t = truth_of(c->hdr().stamp_ns());
      if (t == nullptr || !c->valid()) continue;
      centroid_sum_[0] += c->centroid_x_px();
      centroid_sum_[1] += c->centroid_y_px();
      centroid_sum_[2] += t->x_px;
      centroid_sum_[3] += t->y_px;
      const double n = static_cast<double>(++centroids_scored_);
      for (int i = 0; i < 4; ++i) metrics_[kCentroidX + i].set(centroid_sum_[i] / n);
      metrics_[kCentroids].set(n);
    }
  }

  Context* ctx_ = nullptr;
  Input<msg::JointCommand> command_in_;
  Input<msg::LogPolarMask> mask_in_;
  Input<msg::TargetEstimate> target_in_;
  Output<msg::LogPolarStereoImage> image_out_;
  Output<msg::JointState> state_out_;
  Output<msg::Disparity> disparity_out_;
  Output<msg::ClockTick> clock_out_;
  std::unique_ptr<hal::sim::SimHead> head_;
  std::unique_ptr<logpolar::Retina> retina_;
  hal::StereoFrame frame_;
  cv::Mat grey_left_, grey_right_;
  hal::plugins::CommandCounts counts_;
  std::array<Truth, 64> truths_{};
  bool finished_ = false, mono_ = false, trace_ = false;
  double focal_px_ = 534, cx_px_ = 319.5, cy_px_ = 239.5, width_px_ = 640;
  std::int64_t period_ns_ = 0, duration_ns_ = 0, frame_ns_ = 0;
  int answers_needed_ = 1, answers_ = 0, timeout_ticks_ = 0, ticks_waiting_ = 0;
  std::uint64_t frames_ = 0, masks_scored_ = 0, centroids_scored_ = 0;
  double on_target_sum_ = 0, centroid_sum_[4] = {0, 0, 0, 0};
  std::array<Metric, 16> metrics_;
  std::size_t metric_count_ = 0;
};

}  // namespace fovea::test

FOVEA_COMPONENT(fovea::test::LogPolarHead, "test_logpolar_head")
