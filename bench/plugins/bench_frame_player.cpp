// Benchmark head: plays stereo pairs rendered once at configure time (rendering is not what is
// measured) with the joint state they were rendered at, and times the JointCommands that answer
// each pair. Every sample of one pair is stamped with the graph clock just before the image is
// published; the controllers stamp their commands with the stamp of the pair they answer, so
// now - stamp at arrival is the end-to-end latency from that StereoImage to that JointCommand.
//
// pacing=rate publishes at rate_hz whatever happens downstream (latency at a frame rate);
// pacing=answers publishes the next pair as soon as `answers` commands answered the last one
// (throughput: pairs per second of the whole graph).
#include <algorithm>
#include <cstring>
#include <string>
#include <vector>

#include "fovea/component.hpp"
#include "hal/plugins/head_io.hpp"
#include "hal/sim/head_kinematics.hpp"
#include "hal/sim/sim_head.hpp"

namespace fovea::bench {

class FramePlayer : public Component {
 public:
  static void declare(Declaration& d) {
    d.doc(
        "Benchmark head: pre-rendered stereo pairs out, end-to-end latency of the answering "
        "commands");
    d.input<msg::JointCommand>("command",
                               "commands; hdr.stamp_ns = the stamp of the pair answered");
    d.output<msg::StereoImage>("stereo", "pre-rendered 640x480 BGR8 pairs");
    d.output<msg::JointState>("joint_state", "the joint angles each pair was rendered at");
    d.param<std::string>("scenario").doc("scenario the pairs are rendered from (hal/README.md)");
    d.param<int>("renders").default_value(32).range(2, 600).doc(
        "distinct pairs rendered, played in a loop");
    d.param<double>("pan_deg_s")
        .default_value(4)
        .unit("deg/s")
        .range(-100, 100)
        .doc("the head pans while the pairs are rendered, so the optical flow sees motion");
    d.param<std::string>("pacing")
        .default_value("rate")
        .choices({"rate", "answers"})
        .doc("rate: at rate_hz; answers: the next pair once `answers` commands answered the last");
    d.param<double>("rate_hz").default_value(30).unit("Hz").range(1, 1000).doc(
        "publish rate (pacing=rate); how often an unanswered pair is checked (pacing=answers)");
    d.param<int>("answers").default_value(2).range(1, 16).doc("commands that answer each pair");
    d.param<int>("frames")
        .default_value(300)
        .range(1, 1000000)
        .doc("pairs to play, then the run ends");
    d.param<int>("warmup")
        .default_value(30)
        .range(0, 1000000)
        .doc("first pairs left out of the figures");
    d.periodic("rate_hz", Declaration::Pacing::kWallClock);
  }

  void configure(Context& ctx) override {
    ctx_ = &ctx;
    command_in_ = ctx.input<msg::JointCommand>("command");
    stereo_out_ = ctx.output<msg::StereoImage>("stereo");
    state_out_ = ctx.output<msg::JointState>("joint_state");
    by_answers_ = ctx.param<std::string>("pacing") == "answers";
    answers_needed_ = ctx.param<int>("answers");
    frames_ = ctx.param<int>("frames");
    warmup_ = ctx.param<int>("warmup");
    if (warmup_ >= frames_) {
      throw std::invalid_argument("warmup (" + std::to_string(warmup_) +
                                  ") must be less than frames (" + std::to_string(frames_) + ")");
    }
    render(ctx.param<std::string>("scenario"), ctx.param<int>("renders"),
           ctx.param<double>("pan_deg_s"));
    for (auto* v : {&vergence_us_, &pan_tilt_us_, &answered_us_})
      v->reserve(static_cast<std::size_t>(frames_));
    for (const char* name : {"frames", "pairs_per_s", "timeouts"})
      metrics_.push_back(ctx.metric(std::string("bench_") + name));
    for (const char* what : {"vergence", "pan_tilt", "answered"}) {
      for (const char* q : {"median_us", "p99_us", "n"}) {
        metrics_.push_back(ctx.metric(std::string("bench_latency_") + what + "_" + q));
      }
    }
  }

  void step(const Trigger& trigger) override {
    const std::int64_t now = ctx_->clock().now_ns();
    while (auto c = command_in_.take()) on_command(*c, now);
    if (done_) return;
    if (!by_answers_) {
      if (trigger.kind == Trigger::Kind::kPeriod) publish_next();
      return;
    }
    if (sent_ == 0) {
      publish_next();
      return;
    }
    if (answers_ >= answers_needed_) {
      publish_next();
    } else if (trigger.kind == Trigger::Kind::kPeriod && now - stamp_ns_ > 1'000'000'000) {
      ++timeouts_;  // an unanswered pair for a second: go on, and say so
      publish_next();
    }
  }

 private:
  // The scenario's first `renders` frames at 30 Hz, the head fixating the target's start and
  // panning at pan_deg_s.
  void render(const std::string& scenario, int renders, double pan_deg_s) {
    hal::sim::SimHeadConfig c;
    c.scenario_path = scenario;
    hal::sim::Scenario loaded = hal::sim::load_scenario(c.scenario_path, c.scenario_options);
    const auto start = hal::sim::ground_truth(loaded, hal::sim::HeadKinematics(c.geometry), 0, {});
    c.servo.initial_position_deg = start.fixation.joints_deg;
    hal::sim::SimHead head(c, std::move(loaded));
    hal::StereoFrame frame;
    constexpr std::int64_t kPeriodNs = 33'333'333;
    for (int k = 0; k < renders; ++k) {
      const std::int64_t t = k * kPeriodNs;
      head.motors().update(t);
      head.motors().command_velocity(hal::Joint::pan, pan_deg_s, t);  // keeps the watchdog fed
      if (!head.camera().grab(t, frame))
        throw std::runtime_error("the simulated camera rendered nothing");
      Pair p;
      p.left = frame.left.clone();
      p.right = frame.right.clone();
      p.state = head.motors().state();
      pairs_.push_back(std::move(p));
    }
  }

  void publish_next() {
    if (sent_ >= frames_) return finish();
    const Pair& p = pairs_[static_cast<std::size_t>(sent_) % pairs_.size()];
    auto image = stereo_out_.loan();
    if (!image) return;
    const std::size_t bytes = p.left.total() * p.left.elemSize();
    std::memcpy(image->left().data(), p.left.data, bytes);
    std::memcpy(image->right().data(), p.right.data, bytes);
    image->width(static_cast<std::uint32_t>(p.left.cols));
    image->height(static_cast<std::uint32_t>(p.left.rows));
    image->encoding(msg::ENCODING_BGR8);
    image->hdr().seq(static_cast<std::uint64_t>(sent_));
    msg::JointState state;
    hal::plugins::fill_joint_state(p.state, state);
    // The stamp is taken last: the copy into the loan is the camera's work, not the graph's.
    stamp_ns_ = ctx_->clock().now_ns();
    state.hdr().stamp_ns(stamp_ns_);
    state_out_.publish(state);
    image->hdr().stamp_ns(stamp_ns_);
    image.publish();
    if (sent_ == warmup_) measured_from_ns_ = stamp_ns_;
    ++sent_;
    answers_ = 0;
    metrics_[0].set(sent_);
  }

  void on_command(const msg::JointCommand& c, std::int64_t now) {
    if (c.hdr().stamp_ns() != stamp_ns_) return;  // answers an earlier pair (pacing=rate)
    const double us = static_cast<double>(now - c.hdr().stamp_ns()) / 1e3;
    const bool measured = sent_ > warmup_;
    if (measured) {
      (c.joints() & (msg::JOINT_LEFT_VERGENCE | msg::JOINT_RIGHT_VERGENCE) ? vergence_us_
                                                                           : pan_tilt_us_)
          .push_back(us);
    }
    if (++answers_ == answers_needed_) {
      if (measured) answered_us_.push_back(us);
      last_answer_ns_ = now;
    }
  }

  void finish() {
    done_ = true;
    const double measured_s = static_cast<double>(last_answer_ns_ - measured_from_ns_) / 1e9;
    metrics_[1].set(measured_s > 0 ? static_cast<double>(answered_us_.size()) / measured_s : 0);
    metrics_[2].set(timeouts_);
    std::size_t m = 3;
    for (auto* v : {&vergence_us_, &pan_tilt_us_, &answered_us_}) {
      std::sort(v->begin(), v->end());
      const std::size_t n = v->size();
      metrics_[m++].set(n ? (*v)[n / 2] : 0);
      metrics_[m++].set(n ? (*v)[std::min(n - 1, n * 99 / 100)] : 0);
      metrics_[m++].set(static_cast<double>(n));
    }
    ctx_->request_shutdown("played " + std::to_string(sent_) + " pairs");
  }

  struct Pair {
    cv::Mat left, right;
    hal::HeadState state;
  };

  Context* ctx_ = nullptr;
  Input<msg::JointCommand> command_in_;
  Output<msg::StereoImage> stereo_out_;
  Output<msg::JointState> state_out_;
  std::vector<Pair> pairs_;
  bool by_answers_ = false, done_ = false;
  int answers_needed_ = 2, frames_ = 0, warmup_ = 0, sent_ = 0, answers_ = 0, timeouts_ = 0;
  std::int64_t stamp_ns_ = -1, measured_from_ns_ = 0, last_answer_ns_ = 0;
  std::vector<double> vergence_us_, pan_tilt_us_, answered_us_;
  std::vector<Metric> metrics_;
};

}  // namespace fovea::bench

FOVEA_COMPONENT(fovea::bench::FramePlayer, "bench_frame_player")
