// sim_head: the simulated stereo head as a component. It renders both eyes from its motors' joint
// angles, runs the motors on the commands it receives, and publishes ground truth for evaluation.
//
// Its camera behaves like a real one (hal/README.md, "Camera timing"): frame k is exposed at t_k
// (rendered, and the joint state and ground truth of t_k published at once, as a driver reads the
// encoders then), and its image is delivered later, at t_k + latency + jitter_k, or never
// (dropped); every stamp is the exposure time. Two clocks: "realtime" wakes at tick_hz on the
// wall clock and exposes and delivers when each time has come; "lockstep" publishes graph time
// itself (ClockTick on `clock`), jumping from event (exposure, delivery) to event, and after
// delivering frame k waits for `answers` commands stamped with frame k's stamp (or
// answer_timeout_s), as fast as the machine allows, and identically on every run with the same
// seed. On the system clock the frames are rendered on a thread of their own (sim::RenderWorker),
// with the joints read at the exposure, as a camera reads out while its driver goes on: the step
// thread applies commands, publishes joint states and delivers frames on time meanwhile.
#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "hal/plugins/head_io.hpp"
#include "hal/sim/camera_timing.hpp"
#include "hal/sim/render_worker.hpp"
#include "hal/sim/sim_head.hpp"

namespace fovea::hal::plugins {

class SimHeadComponent : public Component {
 public:
  static void declare(Declaration& d) {
    d.doc("Simulated Baltazar-like stereo head: rendered eyes, servo motors, ground truth");
    d.input<msg::JointCommand>("command",
                               "joint commands; hdr.stamp_ns = the stamp of the frame answered");
    d.output<msg::StereoImage>("stereo", "the two eyes, BGR8");
    d.output<msg::JointState>("joint_state", "joint angles and velocities at each exposure");
    d.output<msg::HeadGroundTruth>("ground_truth",
                                   "target and fixation angles: for evaluation only");
    d.output<msg::ClockTick>("clock", "graph time (lockstep)");
    d.param<std::string>("scenario").doc("target motion script, XML (hal/README.md)");
    d.param<double>("fps").default_value(30).unit("Hz").range(1, 1000).doc(
        "frame rate in graph time");
    d.param<std::string>("clock")
        .default_value("realtime")
        .choices({"realtime", "lockstep"})
        .doc("realtime: wall-clock pacing; lockstep: frame k+1 after the answers to frame k");
    d.param<int>("answers").default_value(1).range(0, 16).doc(
        "commands that answer each frame (lockstep: wait for them; realtime: warm-up)");
    d.param<int>("warmup_frames")
        .default_value(3)
        .range(0, 1000)
        .doc(
            "realtime: the scenario stands at t = 0 until this many frames were answered "
            "(0: at once; at most answer_timeout_s)");
    d.param<double>("answer_timeout_s")
        .default_value(2)
        .unit("s")
        .range(0.05, 600)
        .doc("lockstep: wall time to wait for the answers before going on (counted)");
    d.param<double>("tick_hz").default_value(1000).unit("Hz").range(1, 10000).doc(
        "wake-up rate on the wall clock (at least fps): frames are exposed and delivered on "
        "the first tick at or after their time");
    d.param<double>("camera_latency_ms")
        .default_value(40)
        .unit("ms")
        .range(0, 500)
        .doc("mean delay from a frame's exposure to its delivery");
    d.param<double>("camera_jitter_ms")
        .default_value(5)
        .unit("ms")
        .range(0, 100)
        .doc("std-dev of that delay (clamped to [-latency, +3 jitter], deliveries in order)");
    d.param<double>("camera_drop_rate")
        .default_value(0.01)
        .range(0, 0.5)
        .doc("fraction of frames never delivered (their joint state and ground truth still are)");
    d.param<double>("baseline_m")
        .default_value(0.2)
        .unit("m")
        .range(0.02, 1)
        .doc("between the eye axes");
    d.param<double>("focal_px")
        .default_value(534)
        .unit("px")
        .range(50, 5000)
        .doc("focal length of both eyes");
    d.param<int>("width").default_value(640).unit("px").range(16, 640).doc("image width");
    d.param<int>("height").default_value(480).unit("px").range(16, 480).doc("image height");
    d.param<double>("noise_sigma")
        .default_value(0)
        .unit("grey")
        .range(0, 50)
        .doc("Gaussian image noise");
    d.param<double>("blur_sigma_px").default_value(0).unit("px").range(0, 10).doc("Gaussian blur");
    d.param<double>("distortion_k1")
        .default_value(0)
        .range(-1, 1)
        .doc("radial lens distortion k1 of both eyes (the report's section 5 head had it)");
    d.param<double>("distortion_k2").default_value(0).range(-1, 1).doc("radial lens distortion k2");
    d.param<double>("servo_latency_ms")
        .default_value(10)
        .unit("ms")
        .range(0, 500)
        .doc("command to motion onset");
    d.param<int>("seed").default_value(1).range(0, 1e9).doc("image noise and camera timing seed");
    d.param<bool>("start_fixated")
        .default_value(false)
        .doc(
            "start with the joints at the angles that fixate the target at t = 0 (else at the "
            "scenario's <head> pose, all 0 without one)");
    d.periodic("tick_hz", Declaration::Pacing::kWallClock);
  }

  void configure(Context& ctx) override {
    ctx_ = &ctx;
    command_in_ = ctx.input<msg::JointCommand>("command");
    stereo_out_ = ctx.output<msg::StereoImage>("stereo");
    state_out_ = ctx.output<msg::JointState>("joint_state");
    truth_out_ = ctx.output<msg::HeadGroundTruth>("ground_truth");
    clock_out_ = ctx.output<msg::ClockTick>("clock");
    lockstep_ = ctx.param<std::string>("clock") == "lockstep";
    if (lockstep_ && !ctx.clock().simulated()) {
      throw std::invalid_argument(
          "clock = lockstep needs the graph clock from this component: add <clock source=\"topic\" "
          "topic=\"...\"/> to the graph and bind output 'clock' to that topic");
    }
    const double fps = ctx.param<double>("fps");
    const double tick_hz = ctx.param<double>("tick_hz");
    if (tick_hz < fps) {
      throw std::invalid_argument("parameter 'tick_hz' = " + std::to_string(tick_hz) +
                                  " is below 'fps' = " + std::to_string(fps) +
                                  ": frames would be exposed late; use tick_hz >= fps");
    }
    period_ns_ = static_cast<std::int64_t>(std::llround(1e9 / fps));
    answers_needed_ = ctx.param<int>("answers");
    warmup_frames_ = ctx.param<int>("warmup_frames");
    // Lockstep counts the wall-clock ticks spent waiting; realtime's warm-up counts exposures.
    timeout_ticks_ = static_cast<int>(std::ceil(ctx.param<double>("answer_timeout_s") * tick_hz));
    timeout_frames_ = static_cast<int>(std::ceil(ctx.param<double>("answer_timeout_s") * fps));

    sim::SimHeadConfig c;
    c.scenario_path = ctx.param<std::string>("scenario");
    c.geometry.baseline_m = ctx.param<double>("baseline_m");
    c.servo.latency_ns = static_cast<std::int64_t>(ctx.param<double>("servo_latency_ms") * 1e6);
    for (CameraIntrinsics* k : {&c.camera.left, &c.camera.right}) {
      k->width_px = ctx.param<int>("width");
      k->height_px = ctx.param<int>("height");
      k->fx_px = k->fy_px = ctx.param<double>("focal_px");
      k->cx_px = (k->width_px - 1) / 2.0;
      k->cy_px = (k->height_px - 1) / 2.0;
      k->distortion[0] = ctx.param<double>("distortion_k1");
      k->distortion[1] = ctx.param<double>("distortion_k2");
    }
    c.camera.effects.noise_sigma = ctx.param<double>("noise_sigma");
    c.camera.effects.blur_sigma_px = ctx.param<double>("blur_sigma_px");
    const auto seed = static_cast<std::uint64_t>(ctx.param<int>("seed"));
    c.camera.seed = seed;
    c.camera.start_ns = 0;
    sim::Scenario scenario =
        sim::load_scenario(c.scenario_path, c.scenario_options);  // ScenarioError "FILE:LINE: ..."
    if (ctx.param<bool>("start_fixated")) {
      const sim::GroundTruth g = sim::ground_truth(scenario, sim::HeadKinematics(c.geometry), 0,
                                                   scenario.start_joints_deg);
      if (!g.fixation.reachable)
        throw std::invalid_argument("start_fixated: the target at t = 0 cannot be fixated");
      c.servo.initial_position_deg = g.fixation.joints_deg;
    } else {
      c.start_at_scenario_pose = true;
    }
    head_ = std::make_unique<sim::SimHead>(c, std::move(scenario));
    check_fits(head_->camera().info());
    duration_ns_ = static_cast<std::int64_t>(head_->scenario().duration_s * 1e9);

    sim::CameraTimingConfig timing;
    timing.latency_ns =
        static_cast<std::int64_t>(std::llround(ctx.param<double>("camera_latency_ms") * 1e6));
    timing.jitter_ns =
        static_cast<std::int64_t>(std::llround(ctx.param<double>("camera_jitter_ms") * 1e6));
    timing.drop_rate = ctx.param<double>("camera_drop_rate");
    timing.seed = seed ^ 0x9e3779b97f4a7c15ull;  // not the noise's stream
    timing_ = std::make_unique<sim::CameraTiming>(timing);
    // Deliveries are in order and at most max_delay after their exposure, so no more frames than
    // this are ever held at once in lockstep; realtime drops a frame if a late tick overfills it.
    // On the system clock a frame is held while it renders too, and the machine may fall behind.
    held_.resize(static_cast<std::size_t>(timing_->max_delay_ns() / period_ns_) +
                 (lockstep_ ? 2 : 4));
    for (HeldFrame& h : held_) h.frame.allocate(head_->camera().info());
    if (!lockstep_) renderer_ = std::make_unique<sim::RenderWorker>(head_->camera(), held_.size());
    latency_histogram_.assign(kLatencyBins, 0);

    frames_metric_ = ctx.metric("sim_frames");
    delivered_metric_ = ctx.metric("sim_frames_delivered");
    dropped_metric_ = ctx.metric("sim_frames_dropped");
    latency_metric_ = ctx.metric("sim_delivery_latency_ms_median");
    time_metric_ = ctx.metric("sim_time_s");
    timeouts_metric_ = ctx.metric("lockstep_timeouts");
    rejected_metric_ = ctx.metric("rejected_commands");
    clamped_metric_ = ctx.metric("clamped_commands");
    watchdog_metric_ = ctx.metric("watchdog_stops");
  }

  void step(const Trigger& trigger) override {
    if (finished_) {
      drain_commands();
      return;
    }
    if (lockstep_) {
      step_lockstep(trigger);
    } else {
      step_realtime(trigger);
    }
  }

 private:
  // A frame exposed and rendered, waiting for its delivery time.
  struct HeldFrame {
    StereoFrame frame;
    std::int64_t stamp_ns = 0;     // exposure, graph time
    std::int64_t delivery_ns = 0;  // graph time
    std::uint64_t render = 0;      // its RenderWorker number (0: rendered at the exposure)
  };

  // Lockstep graph time of scenario time 0. Not 0 itself: the runtime stamps a sample stamped 0
  // with its clock's time when published, and frame 0 is published at its delivery, later.
  static constexpr std::int64_t kLockstepEpochNs = 1'000'000'000;
  static constexpr std::size_t kLatencyBins = 10'001;  // 0.1 ms each, the last for >= 1 s
  static constexpr std::int64_t kLatencyBinNs = 100'000;

  void step_lockstep(const Trigger& trigger) {
    drain_commands();
    if (waiting_) {
      if (trigger.kind == Trigger::Kind::kPeriod) ++ticks_waiting_;
      const bool answered = answers_ >= answers_needed_;
      if (!answered && ticks_waiting_ <= timeout_ticks_) return;
      if (!answered) timeouts_metric_.set(static_cast<double>(++timeouts_));
      waiting_ = false;
    }
    // Graph time jumps from event to event; exposures and dropped frames are not waited for. One
    // delivery per step at most, so that without answers (answers = 0) the ticks pace the run.
    const std::uint64_t delivered_before = delivered_;
    while (!finished_ && !waiting_ && delivered_ == delivered_before) {
      const bool exposure_left = duration_ns_ <= 0 || next_exposure_t_ns_ <= duration_ns_;
      const bool holding = held_count_ > 0;
      if (!exposure_left && !holding) {
        finish();
        return;
      }
      const std::int64_t exposure_ns = kLockstepEpochNs + next_exposure_t_ns_;
      // At equal times the older frame goes first: it was waiting.
      if (holding && (!exposure_left || front().delivery_ns <= exposure_ns)) {
        advance_to(front().delivery_ns);
        deliver(front().delivery_ns);
      } else {
        advance_to(exposure_ns);
        expose(next_exposure_t_ns_, exposure_ns);
        next_exposure_t_ns_ += period_ns_;
      }
    }
  }

  void step_realtime(const Trigger& trigger) {
    drain_commands();
    deliver_due();
    if (trigger.kind != Trigger::Kind::kPeriod) return;
    const std::int64_t now = ctx_->clock().now_ns();
    if (next_exposure_ns_ < 0) next_exposure_ns_ = now;
    if (now >= next_exposure_ns_) {
      // Scenario time is graph (system) time since the scenario started. It starts once the
      // controllers have answered warmup_frames frames of t = 0: their first frames build tables
      // (tens of ms), and a target already moving then is far off before the first command.
      if (origin_ns_ < 0) {
        // answer_timeout_s of frames without enough answers (no controllers): start anyway.
        const bool warm = warm_frames_ >= warmup_frames_ ||
                          frames_ >= static_cast<std::uint64_t>(timeout_frames_);
        if (warm) origin_ns_ = now;
      }
      const std::int64_t t = origin_ns_ < 0 ? 0 : now - origin_ns_;
      if (duration_ns_ > 0 && t > duration_ns_) {
        finish();
        return;
      }
      head_->motors().update(t);
      motors_t_ns_ = t;
      expose(t, now);
      // On the schedule, unless the ticks fell a whole period behind (a stalled machine).
      next_exposure_ns_ += period_ns_;
      if (next_exposure_ns_ <= now) next_exposure_ns_ = now + period_ns_;
    }
    deliver_due();
  }

  // Realtime: delivers the held frames whose time has come and whose render is done, each at the
  // time it goes out. A render that takes longer than the latency delays its frame, as a slow
  // readout would.
  void deliver_due() {
    while (held_count_ > 0 && renderer_->completed() >= front().render) {
      const std::int64_t now = ctx_->clock().now_ns();
      if (front().delivery_ns > now) return;
      deliver(now);
    }
  }

  // Lockstep: graph time moves to `graph_ns` (a ClockTick) and the motors with it.
  void advance_to(std::int64_t graph_ns) {
    msg::ClockTick tick;
    tick.now_ns(graph_ns);
    tick.tick(ticks_++);
    clock_out_.publish(tick);
    motors_t_ns_ = graph_ns - kLockstepEpochNs;
    head_->motors().update(motors_t_ns_);
  }

  // Lockstep: commands act at the graph time they arrive. Realtime: now, in scenario time.
  void drain_commands() {
    std::int64_t at_ns = motors_t_ns_;
    if (!lockstep_ && origin_ns_ >= 0)
      at_ns = std::max(motors_t_ns_, ctx_->clock().now_ns() - origin_ns_);
    while (auto c = command_in_.take()) {
      apply_command(head_->motors(), *c, at_ns, counts_);
      if (c->hdr().stamp_ns() == delivered_stamp_ns_) ++answers_;
    }
    rejected_metric_.set(static_cast<double>(counts_.rejected));
    clamped_metric_.set(static_cast<double>(counts_.clamped));
  }

  // Exposes frame k at scenario time t (graph time stamp_ns; the motors are there already):
  // renders it into a held buffer and publishes the joint state and ground truth of that time at
  // once. Warm-up frames (realtime, before the scenario starts) carry no ground truth: the
  // evaluator scores the scenario from its start.
  void expose(std::int64_t t_ns, std::int64_t stamp_ns) {
    const sim::FrameTiming fate = timing_->next(stamp_ns);
    // When all are held, the next slot is the oldest held frame's: left alone.
    HeldFrame* h =
        held_count_ < held_.size() ? &held_[(held_first_ + held_count_) % held_.size()] : nullptr;
    std::uint64_t render = 0;
    // A render queue is never fuller than the held frames (each held frame renders at most once).
    if (!fate.dropped && h != nullptr && renderer_)
      render = renderer_->submit(t_ns, positions_deg(head_->motors().state()), h->frame);
    if (fate.dropped || h == nullptr || (renderer_ && render == 0)) {
      dropped_metric_.set(static_cast<double>(++dropped_));
    } else {
      if (!renderer_) head_->camera().grab(t_ns, h->frame);
      h->render = render;
      h->stamp_ns = stamp_ns;
      h->delivery_ns = fate.delivery_ns;
      ++held_count_;
    }
    publish_state(stamp_ns);
    if (lockstep_ || origin_ns_ >= 0) publish_truth(t_ns, stamp_ns);
    ++frames_;
    frames_metric_.set(static_cast<double>(frames_));
    time_metric_.set(static_cast<double>(t_ns) / 1e9);
  }

  // The joints as the motors have them now, stamped with graph time stamp_ns: the encoders are
  // read and published at once.
  void publish_state(std::int64_t stamp_ns) {
    msg::JointState state;
    const HeadState now = head_->motors().state();
    fill_joint_state(now, state);
    // Commands stopped for longer than the safety guard's watchdog (a vision process gone, the
    // network down): the motors stopped; counted so that a run's report shows it.
    watchdog_metric_.set(static_cast<double>(now.safety.watchdog_stops));
    state.hdr().stamp_ns(stamp_ns);
    state.hdr().delivered_ns(stamp_ns);
    state_out_.publish(state);
  }

  HeldFrame& front() noexcept { return held_[held_first_]; }

  // Publishes the oldest held frame, stamped with its exposure, at graph time now_ns; lockstep
  // then waits for its answers.
  //
  // The joints are published at the delivery too, before the image: a controller answering it
  // acts at the delivery's time with the joints of that time (in lockstep it waits for them, so
  // that the answer does not depend on which sample reached it first).
  void deliver(std::int64_t now_ns) {
    HeldFrame& h = front();
    if (!lockstep_) {
      motors_t_ns_ = std::max(motors_t_ns_, origin_ns_ < 0 ? 0 : now_ns - origin_ns_);
      head_->motors().update(motors_t_ns_);
    }
    publish_state(now_ns);

    if (auto image = stereo_out_.loan()) {
      wrap_loan(*image, head_->camera().info(), loan_frame_);
      h.frame.left.copyTo(loan_frame_.left);
      h.frame.right.copyTo(loan_frame_.right);
      image->hdr().stamp_ns(h.stamp_ns);
      image->hdr().delivered_ns(now_ns);
      set_frame_id(image->hdr(), "head");
      image.publish();
    }
    // Realtime warm-up: the frame before was answered.
    if (delivered_ > 0 && answers_ >= answers_needed_) ++warm_frames_;
    delivered_stamp_ns_ = h.stamp_ns;
    answers_ = 0;
    ticks_waiting_ = 0;
    waiting_ = lockstep_;
    record_latency(now_ns - h.stamp_ns);
    held_first_ = (held_first_ + 1) % held_.size();
    --held_count_;
    delivered_metric_.set(static_cast<double>(++delivered_));
  }

  void record_latency(std::int64_t latency_ns) noexcept {
    const auto bin = std::min<std::size_t>(
        static_cast<std::size_t>(std::max<std::int64_t>(latency_ns, 0) / kLatencyBinNs),
        kLatencyBins - 1);
    ++latency_histogram_[bin];
    // The median from the histogram: no per-frame allocation, 0.1 ms resolution.
    std::uint64_t below = 0;
    for (std::size_t i = 0; i < kLatencyBins; ++i) {
      below += latency_histogram_[i];
      if (2 * below >= delivered_ + 1) {
        latency_metric_.set((static_cast<double>(i) + 0.5) * kLatencyBinNs / 1e6);
        break;
      }
    }
  }

  void finish() {
    finished_ = true;
    ctx_->request_shutdown("scenario '" + head_->scenario().name + "' finished at " +
                           std::to_string(head_->scenario().duration_s) + " s");
  }

  void publish_truth(std::int64_t t_ns, std::int64_t stamp_ns) {
    const sim::GroundTruth g = head_->ground_truth(t_ns);
    msg::HeadGroundTruth out;
    out.hdr().stamp_ns(stamp_ns);
    out.target_azimuth_deg(g.target.azimuth_deg);
    out.target_elevation_deg(g.target.elevation_deg);
    out.target_range_m(g.target.range_m);
    out.target_x_m(g.target_m.x());
    out.target_y_m(g.target_m.y());
    out.target_z_m(g.target_m.z());
    out.reachable(g.fixation.reachable);
    out.fixation_pan_deg(g.fixation.joints_deg[index(Joint::pan)]);
    out.fixation_tilt_deg(g.fixation.joints_deg[index(Joint::tilt)]);
    out.fixation_left_vergence_deg(g.fixation.joints_deg[index(Joint::left_eye)]);
    out.fixation_right_vergence_deg(g.fixation.joints_deg[index(Joint::right_eye)]);
    out.fixation_vergence_deg(g.fixation.vergence_deg);
    out.target_jumps(g.target_jumps);
    out.target_occluded(g.target_occluded);
    truth_out_.publish(out);
  }

  Context* ctx_ = nullptr;
  Input<msg::JointCommand> command_in_;
  Output<msg::StereoImage> stereo_out_;
  Output<msg::JointState> state_out_;
  Output<msg::HeadGroundTruth> truth_out_;
  Output<msg::ClockTick> clock_out_;
  std::unique_ptr<sim::SimHead> head_;
  std::unique_ptr<sim::CameraTiming> timing_;
  std::vector<HeldFrame> held_;  // a ring, oldest at held_first_
  std::size_t held_first_ = 0, held_count_ = 0;
  StereoFrame loan_frame_;
  std::vector<std::uint64_t> latency_histogram_;
  CommandCounts counts_;
  bool lockstep_ = false, finished_ = false, waiting_ = false;
  std::int64_t period_ns_ = 0, duration_ns_ = 0, origin_ns_ = -1;
  std::int64_t next_exposure_t_ns_ = 0;  // lockstep: scenario time of the next exposure
  std::int64_t next_exposure_ns_ = -1;   // realtime: system time of the next exposure
  std::int64_t motors_t_ns_ = 0;
  std::int64_t delivered_stamp_ns_ = -1;  // the stamp of the last frame delivered
  int answers_needed_ = 1, answers_ = 0, timeout_ticks_ = 0, timeout_frames_ = 0,
      ticks_waiting_ = 0;
  int warmup_frames_ = 3, warm_frames_ = 0;
  std::uint64_t frames_ = 0, delivered_ = 0, dropped_ = 0, timeouts_ = 0, ticks_ = 0;
  Metric frames_metric_, delivered_metric_, dropped_metric_, latency_metric_, time_metric_,
      timeouts_metric_, rejected_metric_, clamped_metric_, watchdog_metric_;
  // Realtime only. Last: it renders into held_ and with head_'s camera, so it stops first.
  std::unique_ptr<sim::RenderWorker> renderer_;
};

}  // namespace fovea::hal::plugins

FOVEA_COMPONENT(fovea::hal::plugins::SimHeadComponent, "sim_head")
