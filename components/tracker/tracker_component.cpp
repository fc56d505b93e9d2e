// tracker: pan/tilt tracking (tracker.hpp) on ports. Each TargetEstimate is answered with one
// pan/tilt command stamped with the target's stamp (= its image's stamp), so in lockstep it
// answers that frame (hal/README.md) even when there is nothing to track: idle (no target yet, or
// lost) is answered with velocity 0, which keeps pan and tilt where they are. Saccades go out as
// MODE_POSITION (the landing point), pursuit as MODE_VELOCITY (or, with pursuit_command =
// position, as the aim point, for position servos).
//
// The image's result is combined with the joints at the image's stamp (the Kalman filter works in
// world angles: gaze at the image + centroid offset) and with the image velocity of the same
// stamp. optical_flow runs beside the zdf -> centroid -> lowpass chain, so either may come first:
// both inputs trigger, a target waits (in a small queue) until the velocity and the joint state of
// its stamp are in, and is answered then. Otherwise the command of frame k would use frame k's or
// frame k-1's velocity by thread timing, and lockstep runs would not repeat. A target stops waiting
// when a newer stamp shows that its velocity (or joint state) will not come — a newer velocity, a
// newer joint state, or a newer target — and then uses the newest one before it (counted in
// <name>_unpaired_targets). That holds on the system clock too: answering with what had arrived let
// frame k's target meet frame k-1's gaze or flow, and the Kalman loop oscillated (issue 5). The
// wait is at most a hop for the joint state, which the head publishes with the frame, and the flow
// step for the velocity (the default graph has none). The flow is relative to the eyes and is
// the mean over [since_ns, stamp]: the gaze velocity it is combined with is the joints' mean
// velocity over that same interval (their position difference), not the velocity at the image
// (tracker README: retinal slip + gaze velocity = target rate; a mismatch feeds the head's own
// acceleration back as target motion).
#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <string>

#include "common/joint_history.hpp"
#include "common/stamped_ring.hpp"
#include "fovea/component.hpp"
#include "tracker/tracker.hpp"

namespace fovea::tracker {

class TrackerComponent : public Component {
 public:
  static void declare(Declaration& d) {
    const Config c;
    d.doc(
        "Pan/tilt tracking of the fixated target (report section 4.2): Kalman prediction, "
        "saccades, pursuit");
    d.input<msg::TargetEstimate>(
        "target", "the ZDF centroid (optionally low-passed); one command per sample");
    d.input<msg::ImageVelocity>(
        "velocity", "the target's image velocity (optical_flow), paired with the target by stamp");
    d.input<msg::JointState>("joint_state", "the head's joints, paired with the target by stamp");
    d.output<msg::JointCommand>(
        "command",
        "joints = JOINT_PAN | JOINT_TILT; saccade MODE_POSITION, pursuit and idle "
        "MODE_VELOCITY; stamped with the target's stamp");
    d.param<std::string>("mode")
        .default_value("predictive")
        .choices({"predictive", "reactive"})
        .doc(
            "predictive: Kalman filter extrapolated across the latency; reactive: the report's "
            "scheme");
    d.param<std::string>("model")
        .default_value("constant_acceleration")
        .choices({"constant_velocity", "constant_acceleration"})
        .doc("Kalman motion model per axis");
    d.param<double>("focal_length_px")
        .default_value(c.focal_length_px)
        .unit("px")
        .range(1, 100000)
        .doc("centroid and flow (px, px/s) to angles");
    d.param<double>("camera_offset_m")
        .default_value(c.camera_offset_m)
        .unit("m")
        .range(0, 1)
        .doc("the cameras' optical centres in front of the pan and tilt axes: image offsets are "
             "divided by 1 + offset / distance (distance from the vergence), the rotation that "
             "centres a near target (0: off)");
    d.param<double>("baseline_m")
        .default_value(c.baseline_m)
        .unit("m")
        .range(0.001, 10)
        .doc("between the eyes' vergence axes: the fixation distance from the vergence");
    d.param<double>("position_gain_per_s")
        .default_value(c.position_gain_per_s)
        .unit("1/s")
        .range(0, 1000)
        .doc("pursuit: velocity = target rate + gain * (target - gaze)");
    d.param<double>("max_velocity_deg_s")
        .default_value(c.max_velocity_deg_s)
        .unit("deg/s")
        .range(0.001, 10000)
        .doc("pursuit velocity limit");
    d.param<double>("actuation_latency_s")
        .default_value(c.actuation_latency_s)
        .unit("s")
        .range(0, 1)
        .doc("command-to-motion latency of the motors (predictive aims this far ahead)");
    d.param<double>("process_noise_deg2_s3")
        .default_value(c.process_noise_deg2_s3)
        .unit("deg^2/s^3")
        .range(1e-6, 1e8)
        .doc("constant velocity: white-acceleration spectral density");
    d.param<double>("jerk_noise_deg2_s5")
        .default_value(c.jerk_noise_deg2_s5)
        .unit("deg^2/s^5")
        .range(1e-6, 1e12)
        .doc("constant acceleration: white-jerk spectral density");
    d.param<double>("centroid_noise_deg")
        .default_value(c.centroid_noise_deg)
        .unit("deg")
        .range(1e-6, 90)
        .doc("standard deviation of a centroid direction");
    d.param<double>("flow_noise_deg_s")
        .default_value(c.flow_noise_deg_s)
        .unit("deg/s")
        .range(1e-6, 10000)
        .doc("standard deviation of a flow-derived target rate");
    d.param<double>("flow_after_saccade_s")
        .default_value(c.flow_after_saccade_s)
        .unit("s")
        .range(0, 10)
        .doc("the flow of images from a saccade's start to this long after its end is ignored");
    d.param<double>("flow_max_slip_deg_s")
        .default_value(c.flow_max_slip_deg_s)
        .unit("deg/s")
        .range(0, 100000)
        .doc("a flow faster than this (retinal slip) is ignored: beyond what the flow measures");
    d.param<bool>("saccadic_suppression")
        .default_value(c.saccadic_suppression)
        .doc("images taken during a saccade are not measured; the first after it restarts");

    d.param<double>("initial_rate_sigma_deg_s")
        .default_value(c.initial_rate_sigma_deg_s)
        .unit("deg/s")
        .range(1e-6, 10000)
        .doc("initial rate uncertainty without flow");
    d.param<double>("centroid_time_constant_s")
        .default_value(c.centroid_time_constant_s)
        .unit("s")
        .range(0, 100)
        .doc("reactive: low-pass time constant on the centroid direction (0 = none)");
    d.param<bool>("flow_feedforward")
        .default_value(c.flow_feedforward)
        .doc("reactive: add the flow-measured target rate as velocity feed-forward");
    d.param<double>("saccade_threshold_deg")
        .default_value(c.saccade_threshold_deg)
        .unit("deg")
        .range(0, 180)
        .doc("saccade when the target is further than this from the gaze (0 = never)");
    d.param<int>("jump_confirm_frames")
        .default_value(c.jump_confirm_frames)
        .range(1, 100)
        .doc("frames in a row a far-off target must be seen before the filter restarts there");
    d.param<double>("jump_gate_sigma")
        .default_value(c.jump_gate_sigma)
        .range(0, 1000)
        .doc("predictive: a target this many predicted standard deviations off has jumped: the "
             "filter restarts there, keeping its rate (0 = only saccade_threshold_deg)");
    d.param<double>("saccade_inhibition_s")
        .default_value(c.saccade_inhibition_s)
        .unit("s")
        .range(0, 10)
        .doc("no new saccade this long after one started");
    d.param<double>("saccade_velocity_deg_s")
        .default_value(c.saccade_velocity_deg_s)
        .unit("deg/s")
        .range(0.001, 100000)
        .doc("joint speed a saccade's duration is planned with");
    d.param<double>("saccade_acceleration_deg_s2")
        .default_value(c.saccade_acceleration_deg_s2)
        .unit("deg/s^2")
        .range(0.001, 1e6)
        .doc("joint acceleration a saccade's duration is planned with");
    d.param<double>("lost_timeout_s")
        .default_value(c.lost_timeout_s)
        .unit("s")
        .range(0.001, 1000)
        .doc("the target is dropped after this long without a valid centroid");
    d.param<double>("pan_min_deg")
        .default_value(c.pan_min_deg)
        .unit("deg")
        .range(-180, 180)
        .doc("pan command limit");
    d.param<double>("pan_max_deg")
        .default_value(c.pan_max_deg)
        .unit("deg")
        .range(-180, 180)
        .doc("pan command limit");
    d.param<double>("tilt_min_deg")
        .default_value(c.tilt_min_deg)
        .unit("deg")
        .range(-90, 90)
        .doc("tilt command limit");
    d.param<double>("tilt_max_deg")
        .default_value(c.tilt_max_deg)
        .unit("deg")
        .range(-90, 90)
        .doc("tilt command limit");
    d.param<std::string>("pursuit_command")
        .default_value("velocity")
        .choices({"velocity", "position"})
        .doc("pursuit as MODE_VELOCITY (velocity servos) or as the aim point, MODE_POSITION");
  }

  void configure(Context& ctx) override {
    target_in_ = ctx.input<msg::TargetEstimate>("target");
    velocity_in_ = ctx.input<msg::ImageVelocity>("velocity");
    joints_in_ = ctx.input<msg::JointState>("joint_state");
    simulated_ = ctx.clock().simulated();
    command_out_ = ctx.output<msg::JointCommand>("command");
    Config c;
    c.mode = ctx.param<std::string>("mode") == "reactive" ? Mode::reactive : Mode::predictive;
    c.model = ctx.param<std::string>("model") == "constant_velocity" ? Model::constant_velocity
                                                                     : Model::constant_acceleration;
    c.focal_length_px = ctx.param<double>("focal_length_px");
    c.camera_offset_m = ctx.param<double>("camera_offset_m");
    c.baseline_m = ctx.param<double>("baseline_m");
    c.position_gain_per_s = ctx.param<double>("position_gain_per_s");
    c.max_velocity_deg_s = ctx.param<double>("max_velocity_deg_s");
    c.actuation_latency_s = ctx.param<double>("actuation_latency_s");
    c.process_noise_deg2_s3 = ctx.param<double>("process_noise_deg2_s3");
    c.jerk_noise_deg2_s5 = ctx.param<double>("jerk_noise_deg2_s5");
    c.centroid_noise_deg = ctx.param<double>("centroid_noise_deg");
    c.flow_noise_deg_s = ctx.param<double>("flow_noise_deg_s");
    c.initial_rate_sigma_deg_s = ctx.param<double>("initial_rate_sigma_deg_s");
    c.flow_after_saccade_s = ctx.param<double>("flow_after_saccade_s");
    c.flow_max_slip_deg_s = ctx.param<double>("flow_max_slip_deg_s");
    c.saccadic_suppression = ctx.param<bool>("saccadic_suppression");

    c.centroid_time_constant_s = ctx.param<double>("centroid_time_constant_s");
    c.flow_feedforward = ctx.param<bool>("flow_feedforward");
    c.saccade_threshold_deg = ctx.param<double>("saccade_threshold_deg");
    c.jump_confirm_frames = ctx.param<int>("jump_confirm_frames");
    c.jump_gate_sigma = ctx.param<double>("jump_gate_sigma");
    c.saccade_inhibition_s = ctx.param<double>("saccade_inhibition_s");
    c.saccade_velocity_deg_s = ctx.param<double>("saccade_velocity_deg_s");
    c.saccade_acceleration_deg_s2 = ctx.param<double>("saccade_acceleration_deg_s2");
    c.lost_timeout_s = ctx.param<double>("lost_timeout_s");
    c.pan_min_deg = ctx.param<double>("pan_min_deg");
    c.pan_max_deg = ctx.param<double>("pan_max_deg");
    c.tilt_min_deg = ctx.param<double>("tilt_min_deg");
    c.tilt_max_deg = ctx.param<double>("tilt_max_deg");
    pursuit_as_position_ = ctx.param<std::string>("pursuit_command") == "position";
    tracker_ = std::make_unique<Tracker>(c);  // throws naming a bad parameter
    const std::string prefix(ctx.name());
    saccades_metric_ = ctx.metric(prefix + "_saccades");
    error_metric_ = ctx.metric(prefix + "_error_deg");
    commands_metric_ = ctx.metric(prefix + "_commands");
    flow_metric_ = ctx.metric(prefix + "_flow_observations");
    unpaired_metric_ = ctx.metric(prefix + "_unpaired_targets");
  }

  void step(const Trigger& trigger) override {
    joints_.drain(joints_in_);
    while (auto v = velocity_in_.take()) {
      velocities_.add(v->hdr().stamp_ns(), Velocity{v->hdr().stamp_ns(), v->since_ns(), v->valid(),
                                                    v->velocity_x_px_s(), v->velocity_y_px_s()});
    }
    while (auto t = target_in_.take()) {
      if (queued_ == pending_.size()) {  // full: the oldest cannot wait any longer
        answer(pending_[first_++ % pending_.size()], trigger);
        --queued_;
      }
      Target& slot = pending_[(first_ + queued_++) % pending_.size()];
      slot.stamp_ns = t->hdr().stamp_ns();
      slot.delivered_ns = t->hdr().delivered_ns();
      slot.valid = t->valid();
      slot.x_px = t->centroid_x_px();
      slot.y_px = t->centroid_y_px();
    }
    // In stamp order: a target is answered once its inputs are in, or a newer target is queued.
    while (queued_ > 0) {
      const Target& front = pending_[first_ % pending_.size()];
      if (queued_ == 1 && !inputs_in(front)) break;  // wait for its velocity and joints
      answer(front, trigger);
      ++first_;
      --queued_;
    }
  }

 private:
  struct Target {
    std::int64_t stamp_ns = 0;
    std::int64_t delivered_ns = 0;  // when its image was delivered (0: not known)

    bool valid = false;
    double x_px = 0.0, y_px = 0.0;
  };
  struct Velocity {
    std::int64_t stamp_ns = -1;
    std::int64_t since_ns = -1;
    bool valid = false;
    double x_px_s = 0.0, y_px_s = 0.0;
  };

  // Whether the velocity and the joint state of `stamp_ns` have arrived, or a newer stamp shows
  // that they will not. On every clock: the gaze, or the flow, of another frame turns the head's
  // own motion into target motion (under the system clock, answering with whatever had arrived,
  // the Kalman loop oscillated and lost the target in both tracking graphs).
  //
  // On a simulated clock the joints must also be in up to the target's delivery, when its command
  // acts (sim_head publishes them then, before the image): the command is computed with the joints
  // of that time, whichever sample reached the tracker first. On the system clock the newest
  // joints are the ones of now, and waiting for more would add latency.
  bool inputs_in(const Target& t) const noexcept {
    const std::int64_t stamp_ns = t.stamp_ns;
    const std::int64_t joints_ns = simulated_ ? std::max(stamp_ns, t.delivered_ns) : stamp_ns;
    const bool velocity = !velocity_in_.connected() || velocities_.newest_ns() >= stamp_ns;
    const bool joints = !joints_in_.connected() ||
                        (!joints_.empty() && joints_.latest().hdr().stamp_ns() >= joints_ns);
    return velocity && joints;
  }

  // Observes one target with the velocity and joints of its stamp and publishes the command.
  void answer(const Target& t, const Trigger& trigger) noexcept {
    const std::int64_t stamp_ns = t.stamp_ns;
    Observation o;
    o.image_stamp_ns = stamp_ns;
    msg::JointState joints;
    if (joints_.at_time(stamp_ns, joints) != components::JointHistory::Match::none)
      o.gaze = gaze_of(&joints);
    o.target_valid = t.valid;
    o.centroid_x_px = t.x_px;
    o.centroid_y_px = t.y_px;
    const Velocity* v = velocities_.at(stamp_ns);  // else the newest before it
    if (velocity_in_.connected() && (v == nullptr || v->stamp_ns != stamp_ns)) {
      unpaired_metric_.set(static_cast<double>(++unpaired_));
    }
    if (v != nullptr) {
      o.flow_valid = v->valid;
      o.flow_x_px_s = v->x_px_s;
      o.flow_y_px_s = v->y_px_s;
      mean_gaze_velocity(v->since_ns, v->stamp_ns, o.gaze);
      if (v->valid) flow_metric_.set(static_cast<double>(++flow_observations_));
    }
    tracker_->observe(o);
    // The command is for now; in lockstep graph time stands at the frame's stamp until the
    // answers are in, so this is the frame's time too.
    const std::int64_t now_ns = std::max({trigger.now_ns, stamp_ns, t.delivered_ns});
    const Gaze now = joints_.empty() ? o.gaze : gaze_of(&joints_.latest());
    const Command cmd = tracker_->command(now, now_ns);

    msg::JointCommand out;
    out.hdr().stamp_ns(stamp_ns);
    out.joints(msg::JOINT_PAN | msg::JOINT_TILT);
    if (cmd.phase == Phase::saccade || (cmd.phase == Phase::pursuit && pursuit_as_position_)) {
      out.mode(msg::MODE_POSITION);
      out.pan(cmd.pan_deg);
      out.tilt(cmd.tilt_deg);
    } else {
      // Pursuit velocities; idle is velocity 0, which holds the joints.
      out.mode(msg::MODE_VELOCITY);
      out.pan(cmd.pan_velocity_deg_s);
      out.tilt(cmd.tilt_velocity_deg_s);
    }
    out.left_vergence(0.0);
    out.right_vergence(0.0);
    command_out_.publish(out);
    if (cmd.saccade_started) saccades_metric_.set(static_cast<double>(++saccades_));
    error_metric_.set(cmd.error_deg);
    commands_metric_.set(static_cast<double>(++commands_));
  }

  static Gaze gaze_of(const msg::JointState* j) noexcept {
    Gaze g;
    if (j == nullptr) return g;  // no joint state yet: the head's start position, 0
    g.pan_deg = j->pan_deg();
    g.tilt_deg = j->tilt_deg();
    g.version_deg = (j->left_vergence_deg() + j->right_vergence_deg()) / 2.0;
    g.vergence_deg = j->left_vergence_deg() - j->right_vergence_deg();
    g.pan_velocity_deg_s = j->pan_deg_s();
    g.tilt_velocity_deg_s = j->tilt_deg_s();
    g.version_velocity_deg_s = (j->left_vergence_deg_s() + j->right_vergence_deg_s()) / 2.0;
    return g;
  }

  // Sets g's velocities to the joints' mean velocity over [since_ns, until_ns], when the joint
  // states of both ends are kept; otherwise g keeps the velocities measured at the image.
  void mean_gaze_velocity(std::int64_t since_ns, std::int64_t until_ns, Gaze& g) const noexcept {
    using Match = components::JointHistory::Match;
    msg::JointState a, b;
    if (until_ns <= since_ns || joints_.at_time(since_ns, a) != Match::exact ||
        joints_.at_time(until_ns, b) != Match::exact) {
      return;
    }
    const double dt_s = static_cast<double>(until_ns - since_ns) * 1e-9;
    g.pan_velocity_deg_s = (b.pan_deg() - a.pan_deg()) / dt_s;
    g.tilt_velocity_deg_s = (b.tilt_deg() - a.tilt_deg()) / dt_s;
    const double version_a = (a.left_vergence_deg() + a.right_vergence_deg()) / 2.0;
    const double version_b = (b.left_vergence_deg() + b.right_vergence_deg()) / 2.0;
    g.version_velocity_deg_s = (version_b - version_a) / dt_s;
  }

  Input<msg::TargetEstimate> target_in_;
  Input<msg::ImageVelocity> velocity_in_;
  Input<msg::JointState> joints_in_;
  Output<msg::JointCommand> command_out_;
  std::unique_ptr<Tracker> tracker_;
  components::JointHistory joints_;
  components::StampedRing<Velocity, 8> velocities_;  // the flow of each frame, by its stamp
  std::array<Target, 8> pending_{};  // targets waiting for their velocity and joints, FIFO
  std::size_t first_ = 0, queued_ = 0;
  bool pursuit_as_position_ = false;
  bool simulated_ = false;

  std::uint64_t saccades_ = 0, commands_ = 0, flow_observations_ = 0, unpaired_ = 0;
  Metric saccades_metric_, error_metric_, commands_metric_, flow_metric_, unpaired_metric_;
};

}  // namespace fovea::tracker

FOVEA_COMPONENT(fovea::tracker::TrackerComponent, "tracker")
