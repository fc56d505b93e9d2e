// sim_head: the simulated stereo head as a component. It renders both eyes from its motors' joint
// angles, runs the motors on the commands it receives, and publishes ground truth for evaluation.
//
// Two clocks (hal/README.md): "realtime" renders at fps on the wall clock; "lockstep" publishes
// graph time itself (ClockTick on `clock`) and renders frame k+1 only when `answers` commands
// stamped with frame k's stamp have arrived (or after answer_timeout_s), as fast as the machine
// allows, and identically on every run with the same seed.
#include <algorithm>
#include <cmath>

#include "hal/plugins/head_io.hpp"
#include "hal/sim/sim_head.hpp"

namespace fovea::hal::plugins {

class SimHeadComponent : public Component {
 public:
  static void declare(Declaration& d) {
    d.doc("Simulated Baltazar-like stereo head: rendered eyes, servo motors, ground truth");
    d.input<msg::JointCommand>("command", "joint commands; hdr.stamp_ns = the stamp of the frame answered");
    d.output<msg::StereoImage>("stereo", "the two eyes, BGR8");
    d.output<msg::JointState>("joint_state", "joint angles and velocities at each frame");
    d.output<msg::HeadGroundTruth>("ground_truth", "target and fixation angles: for evaluation only");
    d.output<msg::ClockTick>("clock", "graph time (lockstep)");
    d.param<std::string>("scenario").doc("target motion script, XML (hal/README.md)");
    d.param<double>("fps").default_value(30).unit("Hz").range(1, 1000).doc("frame rate in graph time");
    d.param<std::string>("clock").default_value("realtime").choices({"realtime", "lockstep"})
        .doc("realtime: wall-clock pacing; lockstep: frame k+1 after the answers to frame k");
    d.param<int>("answers").default_value(1).range(0, 16)
        .doc("commands that answer each frame (lockstep: wait for them; realtime: warm-up)");
    d.param<int>("warmup_frames").default_value(3).range(0, 1000)
        .doc("realtime: the scenario stands at t = 0 until this many frames were answered "
             "(0: at once; at most answer_timeout_s)");
    d.param<double>("answer_timeout_s").default_value(2).unit("s").range(0.05, 600)
        .doc("lockstep: wall time to wait for the answers before going on (counted)");
    d.param<double>("baseline_m").default_value(0.2).unit("m").range(0.02, 1).doc("between the eye axes");
    d.param<double>("focal_px").default_value(534).unit("px").range(50, 5000).doc("focal length of both eyes");
    d.param<int>("width").default_value(640).unit("px").range(16, 640).doc("image width");
    d.param<int>("height").default_value(480).unit("px").range(16, 480).doc("image height");
    d.param<double>("noise_sigma").default_value(0).unit("grey").range(0, 50).doc("Gaussian image noise");
    d.param<double>("blur_sigma_px").default_value(0).unit("px").range(0, 10).doc("Gaussian blur");
    d.param<double>("distortion_k1").default_value(0).range(-1, 1)
        .doc("radial lens distortion k1 of both eyes (the report's section 5 head had it)");
    d.param<double>("distortion_k2").default_value(0).range(-1, 1).doc("radial lens distortion k2");
    d.param<double>("servo_latency_ms").default_value(10).unit("ms").range(0, 500).doc("command to motion onset");
    d.param<int>("seed").default_value(1).range(0, 1e9).doc("image noise seed");
    d.param<bool>("start_fixated").default_value(false)
        .doc("start with the joints at the angles that fixate the target at t = 0 (else all at 0)");
    d.periodic("fps", Declaration::Pacing::kWallClock);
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
    period_ns_ = static_cast<std::int64_t>(std::llround(1e9 / ctx.param<double>("fps")));
    answers_needed_ = ctx.param<int>("answers");
    warmup_frames_ = ctx.param<int>("warmup_frames");
    timeout_ticks_ = static_cast<int>(std::ceil(ctx.param<double>("answer_timeout_s") * ctx.param<double>("fps")));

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
    c.camera.seed = static_cast<std::uint64_t>(ctx.param<int>("seed"));
    c.camera.start_ns = 0;
    sim::Scenario scenario = sim::load_scenario(c.scenario_path, c.scenario_options);  // ScenarioError "FILE:LINE: ..."
    if (ctx.param<bool>("start_fixated")) {
      const sim::GroundTruth g = sim::ground_truth(scenario, sim::HeadKinematics(c.geometry), 0);
      if (!g.fixation.reachable) throw std::invalid_argument("start_fixated: the target at t = 0 cannot be fixated");
      c.servo.initial_position_deg = g.fixation.joints_deg;
    }
    head_ = std::make_unique<sim::SimHead>(c, std::move(scenario));
    check_fits(head_->camera().info());
    duration_ns_ = static_cast<std::int64_t>(head_->scenario().duration_s * 1e9);

    frames_metric_ = ctx.metric("sim_frames");
    time_metric_ = ctx.metric("sim_time_s");
    timeouts_metric_ = ctx.metric("lockstep_timeouts");
    rejected_metric_ = ctx.metric("rejected_commands");
    clamped_metric_ = ctx.metric("clamped_commands");
  }

  void step(const Trigger& trigger) override {
    if (finished_) {
      drain_commands();
      return;
    }
    if (!lockstep_) {
      drain_commands();
      // Realtime: scenario time is graph (system) time since the scenario started. It starts once
      // the controllers have answered warmup_frames frames of t = 0: their first frames build
      // tables (tens of ms), and a target already moving then is far off before the first command.
      if (trigger.kind != Trigger::Kind::kPeriod) return;
      const std::int64_t now = ctx_->clock().now_ns();
      if (origin_ns_ < 0) {
        if (frames_ > 0 && answers_ >= answers_needed_) ++warm_frames_;
        // answer_timeout_s of frames without enough answers (no controllers): start anyway.
        const bool warm = warm_frames_ >= warmup_frames_ ||
                          frames_ >= static_cast<std::uint64_t>(timeout_ticks_);
        if (!warm) {
          render(0, now);
          return;
        }
        origin_ns_ = now;
      }
      render(now - origin_ns_, now);
      return;
    }
    drain_commands();
    if (frames_ == 0) {
      render(0, 0);  // the first frame starts the loop
      return;
    }
    if (trigger.kind == Trigger::Kind::kPeriod) ++ticks_waiting_;
    const bool answered = answers_ >= answers_needed_;
    const bool timed_out = ticks_waiting_ > timeout_ticks_;
    if (!answered && !timed_out) return;
    if (!answered) timeouts_metric_.set(static_cast<double>(++timeouts_));
    render(frame_ns_ + period_ns_, frame_ns_ + period_ns_);
  }

 private:
  void drain_commands() {
    // Lockstep: commands act at the frame they answer. Realtime: now, in scenario time.
    const std::int64_t at_ns =
        lockstep_ || origin_ns_ < 0 ? frame_ns_ : std::max(frame_ns_, ctx_->clock().now_ns() - origin_ns_);
    while (auto c = command_in_.take()) {
      apply_command(head_->motors(), *c, at_ns, counts_);
      if (c->hdr().stamp_ns() == stamp_ns_) ++answers_;
    }
    rejected_metric_.set(static_cast<double>(counts_.rejected));
    clamped_metric_.set(static_cast<double>(counts_.clamped));
  }

  // Advances the motors to scenario time t and publishes the clock, the frame, the joint state
  // and the ground truth, all stamped with the graph time of t: t itself in lockstep (the graph's
  // clock is this ClockTick), the system clock in realtime, so that the controllers pair stamps
  // with their own clock. Warm-up frames (realtime, before the scenario starts) carry no ground
  // truth: the evaluator scores the scenario from its start.
  void render(std::int64_t t_ns, std::int64_t stamp_ns) {
    if (duration_ns_ > 0 && t_ns > duration_ns_) {
      finished_ = true;
      ctx_->request_shutdown("scenario '" + head_->scenario().name + "' finished at " +
                             std::to_string(head_->scenario().duration_s) + " s");
      return;
    }
    frame_ns_ = t_ns;
    stamp_ns_ = stamp_ns;
    answers_ = 0;
    ticks_waiting_ = 0;
    head_->motors().update(t_ns);
    if (lockstep_) {
      msg::ClockTick tick;
      tick.now_ns(t_ns);
      tick.tick(frames_);
      clock_out_.publish(tick);
    }
    if (auto image = stereo_out_.loan()) {
      wrap_loan(*image, head_->camera().info(), frame_);
      image->hdr().stamp_ns(stamp_ns);
      set_frame_id(image->hdr(), "head");
      if (head_->camera().grab(t_ns, frame_)) image.publish();
    }
    msg::JointState state;
    fill_joint_state(head_->motors().state(), state);
    state.hdr().stamp_ns(stamp_ns);
    state_out_.publish(state);
    if (lockstep_ || origin_ns_ >= 0) publish_truth(t_ns, stamp_ns);
    ++frames_;
    frames_metric_.set(static_cast<double>(frames_));
    time_metric_.set(static_cast<double>(t_ns) / 1e9);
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
    truth_out_.publish(out);
  }

  Context* ctx_ = nullptr;
  Input<msg::JointCommand> command_in_;
  Output<msg::StereoImage> stereo_out_;
  Output<msg::JointState> state_out_;
  Output<msg::HeadGroundTruth> truth_out_;
  Output<msg::ClockTick> clock_out_;
  std::unique_ptr<sim::SimHead> head_;
  StereoFrame frame_;
  CommandCounts counts_;
  bool lockstep_ = false, finished_ = false;
  std::int64_t period_ns_ = 0, duration_ns_ = 0, frame_ns_ = 0, origin_ns_ = -1;
  std::int64_t stamp_ns_ = -1;  // the graph time of the last frame
  int answers_needed_ = 1, answers_ = 0, timeout_ticks_ = 0, ticks_waiting_ = 0;
  int warmup_frames_ = 3, warm_frames_ = 0;
  std::uint64_t frames_ = 0, timeouts_ = 0;
  Metric frames_metric_, time_metric_, timeouts_metric_, rejected_metric_, clamped_metric_;
};

}  // namespace fovea::hal::plugins

FOVEA_COMPONENT(fovea::hal::plugins::SimHeadComponent, "sim_head")
